import json
import math

import numpy as np
import pytest
from gp_strategies import coords, scalar_eval, trees
from hypothesis import given, settings
from hypothesis import strategies as st

from hyper_trainers.gp import (
    Call,
    Const,
    Var,
    evaluate,
    from_json,
    to_infix,
    to_json,
    to_latex,
    walk,
)
from hyper_trainers.gp.tree import replace, subtree

#: The paper's eq. (5): f_o = sin x1 (x3 + sin x4).
EQ5 = Call("mul", (Call("sin", (Var(0),)), Call("add", (Var(2), Call("sin", (Var(3),))))))

#: Names the printed infix uses, mapped to numpy (the infix is Python/sympy syntax).
NAMESPACE = {
    "sin": np.sin,
    "cos": np.cos,
    "atan": np.arctan,
    "sqrt": np.sqrt,
    "abs": np.abs,
    "exp": np.exp,
}

small_trees = trees(max_leaves=12, constants=st.floats(-5, 5, allow_nan=False))


def test_size_and_depth():
    assert (EQ5.size, EQ5.depth) == (7, 3)
    assert (Var(0).size, Var(0).depth, Const(-1.0).depth) == (1, 0, 0)


@settings(max_examples=200, deadline=None)
@given(tree=trees(), seed=st.integers(0, 100), scale=st.sampled_from([1.0, 5.0, 1e8]))
def test_vectorised_equals_per_point_reference(tree, seed, scale):
    points = coords(12, scale, seed)
    got = evaluate(tree, points)
    assert got.shape == (12,) and np.all(np.isfinite(got))
    expected = [scalar_eval(tree, tuple(p)) for p in points]
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(tree=trees(max_leaves=60))
def test_every_tree_evaluates_finitely_even_at_non_finite_coordinates(tree):
    points = np.array([[np.inf, -np.inf, np.nan, 1e308], [0.0, 0.0, 0.0, 0.0]])
    assert np.all(np.isfinite(evaluate(tree, points)))


@settings(max_examples=200, deadline=None)
@given(tree=trees())
def test_json_round_trip(tree):
    text = json.dumps(to_json(tree))
    assert from_json(json.loads(text)) == tree


@settings(max_examples=150, deadline=None)
@given(tree=small_trees)
def test_infix_evaluates_to_the_tree(tree):
    points = coords(8, 1.0, 3)
    env = {**NAMESPACE, **{f"x{i + 1}": points[:, i] for i in range(4)}}
    with np.errstate(all="ignore"):
        value = eval(to_infix(tree, digits=None), env)  # noqa: S307 (our own formula)
    np.testing.assert_allclose(np.broadcast_to(value, (8,)), evaluate(tree, points), atol=1e-9)


def test_printing_matches_the_papers_equation_5():
    assert to_infix(EQ5) == "sin(x1)*(x3 + sin(x4))"
    assert to_latex(EQ5) == (
        r"\sin\left(x_{1}\right) \cdot \left(x_{3} + \sin\left(x_{4}\right)\right)"
    )


def test_printing_parenthesises_where_python_needs_it():
    neg = Const(-1.0)
    assert to_infix(Call("mul", (Var(0), neg))) == "x1*(-1)"
    assert to_infix(Call("gauss", (neg,))) == "exp(-(-1)**2)"
    assert to_infix(Call("gauss", (Call("add", (Var(0), Var(1))),))) == "exp(-(x1 + x2)**2)"
    assert to_infix(Call("gauss2", (Var(0), Call("add", (Var(1), Var(2)))))) == (
        "exp(-(x1 - (x2 + x3))**2)"
    )
    assert to_infix(Const(math.pi)) == "3.142" and to_infix(Const(math.pi), None) == repr(math.pi)
    assert to_latex(Call("sqrt_abs", (Var(1),))) == r"\sqrt{\left|x_{2}\right|}"


def test_walk_subtree_replace():
    paths = [p for p, _ in walk(EQ5)]
    assert paths == [(), (0,), (0, 0), (1,), (1, 0), (1, 1), (1, 1, 0)]
    assert subtree(EQ5, (1, 1)) == Call("sin", (Var(3),))
    new = replace(EQ5, (1, 1), Const(2.0))
    assert to_infix(new) == "sin(x1)*(x3 + 2)" and new.args[0] is EQ5.args[0]  # shared
    assert replace(EQ5, (), Var(1)) == Var(1)


@pytest.mark.parametrize(
    "bad, message",
    [
        (["nope", "x1"], "unknown GP function"),
        (["sin", "x1", "x2"], "takes 1 arguments"),
        ("y1", "unknown GP variable"),
        ("x0", "unknown GP variable"),
        (True, "not a GP tree node"),
        ({"op": "sin"}, "not a GP tree node"),
        (float("inf"), "finite"),
    ],
)
def test_from_json_rejects_bad_input(bad, message):
    with pytest.raises(ValueError, match=message):
        from_json(bad)


def test_evaluate_checks_shapes():
    with pytest.raises(ValueError, match=r"shape \(n, k\)"):
        evaluate(EQ5, np.zeros(4))
    with pytest.raises(ValueError, match=r"x\d needs \d coordinates per point"):
        evaluate(EQ5, np.zeros((3, 2)))


def test_latex_of_nested_exponentials_is_valid_mathtext():
    from matplotlib.mathtext import MathTextParser

    from hyper_trainers.gp.tree import Call, Var, to_latex

    parser = MathTextParser("agg")
    for tree in (Call("gauss", (Var(0),)), Call("gauss", (Call("gauss", (Var(0),)),))):
        parser.parse(f"${to_latex(tree)}$")  # raises on invalid TeX such as e^{..}^{2}
