import json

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
    to_json,
    walk,
)
from hyper_trainers.gp.tree import replace, subtree

#: The paper's eq. (5): f_o = sin x1 (x3 + sin x4).
EQ5 = Call("mul", (Call("sin", (Var(0),)), Call("add", (Var(2), Call("sin", (Var(3),))))))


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


def test_walk_subtree_replace():
    paths = [p for p, _ in walk(EQ5)]
    assert paths == [(), (0,), (0, 0), (1,), (1, 0), (1, 1), (1, 1, 0)]
    assert subtree(EQ5, (1, 1)) == Call("sin", (Var(3),))
    new = replace(EQ5, (1, 1), Const(2.0))
    assert new == Call("mul", (EQ5.args[0], Call("add", (Var(2), Const(2.0)))))
    assert new.args[0] is EQ5.args[0]  # shared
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
