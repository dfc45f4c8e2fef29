"""HyperGP's formulas: trees as simplified sympy expressions that compute what the trees do."""

from __future__ import annotations

import numpy as np
import pytest
import sympy
from gp_strategies import coords, trees
from hypothesis import given, settings
from hypothesis import strategies as st

from hyper_trainers.gp import (
    FUNCTIONS,
    LIMIT,
    Call,
    Const,
    Function,
    Individual,
    PrimitiveSet,
    Var,
    evaluate,
    random_tree,
    symbolic,
)
from hyper_trainers.gp.symbolic import (
    MAX_SIMPLIFY_SIZE,
    SYMBOLIC,
    Formula,
    displayed,
    formula,
    rounded,
    to_sympy,
    variable,
)
from hyper_trainers.gp.tree import walk

X = [variable(i) for i in range(4)]


def add(a, b):
    return Call("add", (a, b))


def call(name, *args):
    return Call(name, args)


#: The paper's eq. (5): f_o = sin x1 (x3 + sin x4).
EQ5 = call("mul", call("sin", Var(0)), add(Var(2), call("sin", Var(3))))

small_trees = trees(max_leaves=25, constants=st.floats(-5, 5, allow_nan=False))


def values(expr: sympy.Expr, points: np.ndarray) -> np.ndarray:
    """``expr`` at every row of ``points``, by numpy (sympy.lambdify)."""
    f = sympy.lambdify(X, expr, "numpy")
    with np.errstate(all="ignore"):
        return np.broadcast_to(f(*points.T), (len(points),)).astype(float)


def assert_computes_the_tree(expr: sympy.Expr, tree, points: np.ndarray, rtol=1e-9) -> None:
    """``expr`` equals the tree at every point where no node is clamped to ±LIMIT (what the
    formulas leave out), to ``rtol`` of the largest value any node takes there: the tree's own
    float arithmetic has rounding errors of that order wherever terms cancel."""
    nodes = np.abs([evaluate(sub, points) for _, sub in walk(tree)])
    kept = nodes.max(axis=0) < LIMIT
    scale = 1.0 + nodes.max(axis=0)
    got, expected = values(expr, points), evaluate(tree, points)
    error = np.abs(got - expected)
    assert np.all(error[kept] <= rtol * scale[kept]), (
        f"{expr} != tree {tree}: largest error {error[kept].max()}"
    )


# -- fidelity -----------------------------------------------------------------------------------


def test_every_function_has_the_sympy_form_of_its_numpy_implementation():
    assert set(SYMBOLIC) == set(FUNCTIONS)
    rng = np.random.default_rng(0)
    for name, function in FUNCTIONS.items():
        args = [rng.uniform(-6, 6, 200) for _ in range(function.arity)]
        expr = SYMBOLIC[name](*X[: function.arity])
        f = sympy.lambdify(X[: function.arity], expr, "numpy")
        np.testing.assert_allclose(f(*args), function(*args), rtol=1e-13, atol=1e-15, err_msg=name)


@settings(max_examples=300, deadline=None)
@given(tree=small_trees, seed=st.integers(0, 100), scale=st.sampled_from([1.0, np.pi]))
def test_the_simplified_formula_computes_the_tree(tree, seed, scale):
    # the expression formulas print, before their constants are rounded for display
    assert_computes_the_tree(displayed(tree), tree, coords(16, scale, seed))


@settings(max_examples=150, deadline=None)
@given(tree=small_trees, seed=st.integers(0, 100))
def test_the_printed_text_computes_the_tree(tree, seed):
    # what a person copies: the text, read back by sympy; with digits=None it shows a double's
    # 15 significant digits, so it computes the tree up to that rounding
    text = formula(tree, digits=None).text
    expr = sympy.sympify(text, locals={str(x): x for x in X})
    assert_computes_the_tree(expr, tree, coords(16, 1.0, seed), rtol=1e-9)


@settings(max_examples=150, deadline=None)
@given(tree=small_trees, seed=st.integers(0, 100))
def test_the_4_digit_text_is_the_formula_with_its_floats_rounded(tree, seed):
    # what a run prints: the expression above, each float rounded to 4 significant digits
    exact = displayed(tree)
    for f in exact.atoms(sympy.Float):
        assert abs(float(sympy.Float(f, 4)) - float(f)) <= 5e-4 * abs(float(f))
    text = formula(tree).text
    points = coords(16, 1.0, seed)
    read = values(sympy.sympify(text, locals={str(x): x for x in X}), points)
    np.testing.assert_allclose(read, values(rounded(exact, 4), points), rtol=1e-12, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_at_the_default_depth_bound_no_node_reaches_the_clamp(seed):
    # so the formulas leave nothing out there: at most 8 atoms of at most 5 (in magnitude), and
    # only add and mul grow values, so no node exceeds 5**8 < LIMIT (here at |x| <= 5)
    rng = np.random.default_rng(seed)
    tree = random_tree(PrimitiveSet(), rng)
    points = coords(16, 5.0, seed % 1000)
    assert max(np.abs(evaluate(sub, points)).max() for _, sub in walk(tree)) <= 5.0**8 < LIMIT
    worst = Const(5.0)
    for _ in range(3):
        worst = call("mul", worst, worst)
    assert evaluate(worst, points)[0] == 5.0**8


def test_constants_are_clamped_as_evaluation_clamps_them():
    assert to_sympy(Const(3e9)) == sympy.Integer(int(LIMIT))
    assert to_sympy(Const(-1.0)) == -1 and to_sympy(Const(2.5)).is_Float


def test_an_unregistered_function_prints_as_a_named_function(monkeypatch):
    monkeypatch.setitem(FUNCTIONS, "div", Function("div", 2, np.divide))
    assert formula(call("div", Var(0), Var(1))).text == "div(x1, x2)"


# -- simplification -----------------------------------------------------------------------------


def test_the_issues_examples_simplify():
    # sqrt(abs((-1)*(-1))) + x3 and atan(exp(-(x3 - x3)**2)) + x4, as the trees stand
    one = add(call("sqrt_abs", call("mul", Const(-1.0), Const(-1.0))), Var(2))
    quarter_pi = add(call("atan", call("gauss2", Var(2), Var(2))), Var(3))
    assert formula(one) == Formula("x3 + 1", "x_{3} + 1")
    assert formula(quarter_pi) == Formula("x4 + pi/4", r"x_{4} + \frac{\pi}{4}")


@pytest.mark.parametrize(
    "tree, text",
    [
        (EQ5, "(x3 + sin(x4))*sin(x1)"),
        (call("mul", Var(0), Const(-1.0)), "-x1"),
        (add(add(Var(0), Var(0)), Var(0)), "3*x1"),
        (call("gauss2", Var(2), Const(-1.0)), "exp(-(x3 + 1)**2)"),  # not (-x3 - 1)**2
        (call("gauss", Const(-2.849)), "0.0002985"),  # a number with a float: one float
        (call("abs", call("cos", Const(-1.0))), "cos(1)"),  # exact numbers stay exact
        (call("abs", call("gauss", Var(0))), "exp(-x1**2)"),  # never negative
        (call("sqrt_abs", call("mul", Var(1), Var(1))), "Abs(x2)"),
        (call("atan", Const(3.14159265)), "1.263"),
        (Const(123456.789), "1.235e+5"),
    ],
)
def test_simplified_text(tree, text):
    assert formula(tree).text == text


def test_latex_is_sympys():
    assert formula(EQ5).latex == (
        r"\left(x_{3} + \sin{\left(x_{4} \right)}\right)\,\sin{\left(x_{1} \right)}"
    )
    assert formula(call("sqrt_abs", Var(1))).latex == r"\sqrt{\left|{x_{2}}\right|}"


@settings(max_examples=150, deadline=None)
@given(tree=small_trees)
def test_latex_is_valid_mathtext(tree):
    from matplotlib.mathtext import MathTextParser

    MathTextParser("path").parse(f"${formula(tree).latex}$")  # raises on what mathtext refuses


def test_individuals_print_their_formulas():
    ind = Individual({"input": EQ5, "bias": call("mul", Var(0), Const(-1.0))})
    assert ind.formulas() == {"input": "(x3 + sin(x4))*sin(x1)", "bias": "-x1"}
    data = ind.to_json()
    assert data["bias"] == {"formula": "-x1", "latex": "- x_{1}", "tree": ["mul", "x1", -1.0]}
    assert Individual.from_json(data) == ind == Individual.from_json(ind.trees_json())


# -- bounded cost -------------------------------------------------------------------------------


def nested_exponentials():
    """An evolved shape that sympy.latex alone took 4.5 s to print (``is_constant()`` of each
    exponent): exp(-exp(-exp(-(cos(-2.632) + abs(atan(x1)) + sin(x3)
    - sqrt(abs(x2 + exp(-sin(x4)**2))))**2)**2)**2)."""
    root = call("sqrt_abs", add(Var(1), call("gauss", call("sin", Var(3)))))
    total = add(call("cos", Const(-2.632)), call("abs", call("atan", Var(0))))
    total = add(add(total, call("sin", Var(2))), call("mul", Const(-1.0), root))
    return call("gauss", call("gauss", call("gauss", total)))


def counting(monkeypatch, owner, name: str) -> list[int]:
    """Count the calls of ``owner.name`` (a work bound: a slower machine does not change it)."""
    calls = [0]
    real = getattr(owner, name)

    def counted(*args, **kwargs):
        calls[0] += 1
        return real(*args, **kwargs)

    monkeypatch.setattr(owner, name, counted)
    return calls


def test_nested_exponentials_print_without_sympys_constant_test(monkeypatch):
    tree = nested_exponentials()
    formula.cache_clear()
    # sympy's own printer asks is_constant() of each exponent, a full simplify each (seconds).
    constant_tests = counting(monkeypatch, sympy.Expr, "is_constant")
    shown = formula(tree)
    assert constant_tests == [0]
    assert shown.latex.startswith(r"e^{- e^{- 2\,e^{- 2\,\left(")


def big_tree(leaves: int):
    """A balanced sum of ``leaves`` x1's, which simplification folds into ``leaves*x1``."""
    if leaves == 1:
        return Var(0)
    return add(big_tree(leaves // 2), big_tree(leaves - leaves // 2))


def test_large_trees_are_printed_unsimplified(monkeypatch):
    small, large = big_tree(8), big_tree(400)
    assert small.size <= MAX_SIMPLIFY_SIZE < large.size
    formula.cache_clear()
    simplified = counting(monkeypatch, symbolic, "simplify")
    constant_tests = counting(monkeypatch, sympy.Expr, "is_constant")
    assert formula(small).text == "8*x1" and simplified == [1]
    shown = formula(large)  # simplifying it would take seconds
    assert simplified == [1] and constant_tests == [0]
    assert "x1 + x1" in shown.text
    assert_computes_the_tree(displayed(large), large, coords(8, 1.0, 0))
    from matplotlib.mathtext import MathTextParser

    MathTextParser("path").parse(f"${formula(big_tree(40)).latex}$")
