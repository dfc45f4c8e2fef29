"""HyperGP's trees as sympy expressions: the formulas people read, simplified, as text and LaTeX.

Display only. Fitness comes from :func:`~hyper_trainers.gp.tree.evaluate` (numpy, one call per
node); nothing here is on that path.

Fidelity: :data:`SYMBOLIC` gives, for every registered function, the sympy expression of what its
numpy implementation computes (``sqrt_abs`` is ``sqrt(Abs(x))``, ``gauss`` is ``exp(-x**2)``, …),
constants are clamped to ±LIMIT as evaluation clamps them, and every rewrite below is an
identity over the reals. What a formula leaves out is the clamp of each node's value to
±:data:`~hyper_trainers.gp.functions.LIMIT` (1e6): a formula equals its tree wherever no
subexpression reaches 1e6 in magnitude. Under the default depth bound (3) that never happens for
inputs |x| ≤ 5: a tree has at most 8 atoms, each at most 5 in magnitude (random constants are
drawn from U(-5, 5)), only ``add`` and ``mul`` grow values, so no node exceeds 5**8 ≈ 3.9e5.

Simplification is bounded, because a formula is made whenever a run writes its best or a
generation's best (every generation, next to evaluations of a few hundred milliseconds):

* sympy's automatic canonicalisation as the expression is built: constants fold
  (``sqrt(abs((-1)*(-1)))`` is 1), like terms collect (``x1 + x1`` is ``2*x1``, ``x3 - x3`` is 0),
  exact values stay exact (``atan(1)`` is ``pi/4``, ``abs(cos(-1))`` is ``cos(1)``), ``Abs`` of
  what cannot be negative goes;
* a number that involves a float constant becomes one float (``exp(-(-2.849)**2)`` is
  ``0.0002985``);
* :func:`sympy.signsimp`: ``exp(-(-x3 - 1)**2)`` reads ``exp(-(x3 + 1)**2)``.

That is about 5 ms for a tree of the default depth bound. :func:`sympy.simplify` is not used: on
evolved trees it takes 20-800 ms each (seconds at depth 5) and adds little beyond the above (the
same sign flips, now and then a longer form). Trees of more than :data:`MAX_SIMPLIFY_SIZE` nodes
are printed node for node, unsimplified, through the same printers.
"""

# sympy annotates .args, .func(...), .evalf() and signsimp as Basic, not the Expr they are for
# an Expr (mypy reads sympy as untyped): these two rules only flag that
# pyright: reportArgumentType=false, reportReturnType=false

from __future__ import annotations

import operator
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import sympy
from sympy.printing.latex import LatexPrinter
from sympy.printing.precedence import PRECEDENCE

from hyper_trainers.gp.functions import LIMIT
from hyper_trainers.gp.tree import Call, Const, Tree, Var

#: Trees with more nodes than this are printed as they stand: building a canonical sympy
#: expression costs about 1-2 ms per node. The default depth bound (3) allows 15 nodes at most.
MAX_SIMPLIFY_SIZE = 100


def _sqrt_abs(x: sympy.Expr) -> sympy.Expr:
    return sympy.sqrt(sympy.Abs(x))


def _gauss(x: sympy.Expr) -> sympy.Expr:
    return sympy.exp(-(x**2))


def _gauss2(x: sympy.Expr, y: sympy.Expr) -> sympy.Expr:
    return sympy.exp(-((x - y) ** 2))


#: What each function of :data:`~hyper_trainers.gp.functions.FUNCTIONS` computes, on sympy
#: expressions. A function missing here prints as an undefined function of its name, ``f(x1)``.
SYMBOLIC: dict[str, Callable[..., sympy.Expr]] = {
    "add": operator.add,
    "mul": operator.mul,
    "sin": sympy.sin,
    "cos": sympy.cos,
    "atan": sympy.atan,
    "sqrt_abs": _sqrt_abs,
    "abs": sympy.Abs,
    "gauss": _gauss,
    "gauss2": _gauss2,
}


def variable(index: int) -> sympy.Symbol:
    """The CPPF input ``x{index + 1}``, real (which also makes sympy's canonicalisation faster)."""
    return sympy.Symbol(f"x{index + 1}", real=True)


def constant(value: float) -> sympy.Number:
    """A tree constant as evaluation uses it (clamped to ±LIMIT), an Integer if it is whole."""
    value = min(max(float(value), -LIMIT), LIMIT)
    return sympy.Integer(int(value)) if value.is_integer() else sympy.Float(value)


def _build(tree: Tree) -> sympy.Expr:
    if isinstance(tree, Var):
        return variable(tree.index)
    if isinstance(tree, Const):
        return constant(tree.value)
    assert isinstance(tree, Call)
    function = SYMBOLIC.get(tree.function) or sympy.Function(tree.function)
    return function(*(_build(a) for a in tree.args))


def to_sympy(tree: Tree, evaluate: bool = True) -> sympy.Expr:
    """The tree as a sympy expression, its constants exact (not rounded).

    Args:
        evaluate: let sympy canonicalise while building (fold constants, collect terms); False
            keeps the tree's shape node for node.
    """
    with sympy.evaluate(evaluate):
        return _build(tree)


def _fold_numbers(expr: sympy.Expr) -> sympy.Expr:
    """Every largest numeric subexpression that involves a float, as one float."""
    if expr.is_Atom:
        return expr
    if expr.is_number and expr.has(sympy.Float):
        value = expr.evalf()
        if value.is_Float and abs(value) < 2**53 and value == int(value):
            return sympy.Integer(int(value))
        return value
    return expr.func(*(_fold_numbers(a) for a in expr.args))


def simplify(expr: sympy.Expr) -> sympy.Expr:
    """The cheap identities of the module docstring on a canonical expression: floats folded,
    signs made canonical. Bounded time, unlike :func:`sympy.simplify`."""
    return sympy.signsimp(_fold_numbers(expr))


def displayed(tree: Tree) -> sympy.Expr:
    """What a formula shows, before rounding: the simplified expression, or for a tree of more
    than :data:`MAX_SIMPLIFY_SIZE` nodes the tree as it stands."""
    if tree.size > MAX_SIMPLIFY_SIZE:
        return to_sympy(tree, evaluate=False)
    return simplify(to_sympy(tree))


def rounded(expr: sympy.Expr, digits: int) -> sympy.Expr:
    """``expr`` with every float shown to ``digits`` significant digits (for display only)."""
    floats = {f: sympy.Float(f, digits) for f in expr.atoms(sympy.Float)}
    with sympy.evaluate(False):  # rounding must not re-canonicalise nor merge terms
        return expr.xreplace(floats)


class _BoundedLatexPrinter(LatexPrinter):
    """sympy's LaTeX printer, except that a product's exponentials of a non-constant exponent are
    printed as plain factors. sympy's own ``_print_Mul`` decides whether ``exp(-E)`` goes below a
    fraction bar with ``E.is_constant()``, which runs a full ``simplify`` of ``E``: seconds on
    the nested exponentials GP breeds, such as ``-exp(-2*exp(-(x1 + sin(x3))**2))``."""

    def _print_Mul(self, expr: sympy.Expr) -> str:
        held = [f for f in expr.args if isinstance(f, sympy.exp) and f.free_symbols]
        if not held:
            return super()._print_Mul(expr)
        separator = self._settings["mul_symbol_latex"]
        factors = separator.join(self._print(f) for f in held)
        rest = sympy.Mul(*(f for f in expr.args if f not in held), evaluate=False)
        sign = ""
        if rest.could_extract_minus_sign():
            sign, rest = "- ", -rest
        if rest == 1:
            return sign + factors
        return sign + self.parenthesize(rest, PRECEDENCE["Mul"], strict=True) + separator + factors


def latex(expr: sympy.Expr, order: str | None = None) -> str:
    r"""``sympy.latex(expr, order=order)`` in bounded time, with thin spaces between factors:
    matplotlib's mathtext sets ``x_{2} \operatorname{atan}`` as "x2atan" without them."""
    return _BoundedLatexPrinter({"order": order, "mul_symbol": r"\,"}).doprint(expr)


@dataclass(frozen=True)
class Formula:
    """A CPPF for people: ``text`` in sympy's (Python) syntax, ``latex`` for mathtext or TeX."""

    text: str
    latex: str


@lru_cache(maxsize=4096)
def formula(tree: Tree, digits: int | None = 4) -> Formula:
    """The tree's formula, simplified (:func:`displayed`), floats to ``digits`` significant digits
    (None: a double's, about 15). Cached by tree, since a run prints its best again and again."""
    expr = displayed(tree)
    if digits is not None:
        expr = rounded(expr, digits)
    order = None if tree.size <= MAX_SIMPLIFY_SIZE else "none"  # "none": as built, and fast
    return Formula(sympy.sstr(expr, order=order, full_prec=False), latex(expr, order))
