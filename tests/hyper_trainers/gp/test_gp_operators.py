import numpy as np
import pytest
from gp_strategies import coords, primitive_sets, seeds
from hypothesis import given, settings
from hypothesis import strategies as st

from hyper_trainers.gp import (
    FUNCTIONS,
    Call,
    Const,
    PrimitiveSet,
    Var,
    evaluate,
    mutate,
    random_tree,
    recombine,
    walk,
)

PAPER = PrimitiveSet()


def grown(pset: PrimitiveSet, rng: np.random.Generator, generations: int = 8):
    """A tree after a few rounds of mutation and recombination: what evolution sees."""
    tree = random_tree(pset, rng)
    for _ in range(generations):
        tree = mutate(tree, pset, rng)
        tree = recombine(tree, random_tree(pset, rng), pset, rng)
    return tree


def test_paper_defaults():
    assert PAPER.max_depth == 3 and PAPER.n_variables == 4
    assert PAPER.constants == (-1.0,) and PAPER.random_constant == (-5.0, 5.0)
    assert PAPER.functions == tuple(FUNCTIONS) and PAPER.n_atoms == 6


@settings(max_examples=200, deadline=None)
@given(pset=primitive_sets, seed=seeds)
def test_generator_roots_a_function_and_keeps_the_bound(pset, seed):
    tree = random_tree(pset, np.random.default_rng(seed))
    assert isinstance(tree, Call) and 1 <= tree.depth <= pset.max_depth
    assert all(t.function in pset.functions for _, t in walk(tree) if isinstance(t, Call))


@settings(max_examples=200, deadline=None)
@given(pset=primitive_sets, seed=seeds)
def test_mutation_and_recombination_keep_the_bound_and_evaluate_finitely(pset, seed):
    rng = np.random.default_rng(seed)
    a, b = grown(pset, rng, 3), grown(pset, rng, 3)
    for child in (mutate(a, pset, rng), recombine(a, b, pset, rng), recombine(b, a, pset, rng)):
        assert child.depth <= pset.max_depth
        assert np.all(np.isfinite(evaluate(child, coords(9, 3.0, seed % 97))))


@settings(max_examples=100, deadline=None)
@given(seed=seeds)
def test_random_constants_in_range(seed):
    tree = grown(PAPER, np.random.default_rng(seed))
    assert all(-5.0 <= t.value <= 5.0 for _, t in walk(tree) if isinstance(t, Const))
    assert all(0 <= t.index < 4 for _, t in walk(tree) if isinstance(t, Var))


@settings(max_examples=100, deadline=None)
@given(seed=seeds)
def test_mutation_replaces_exactly_one_subexpression(seed):
    rng = np.random.default_rng(seed)
    parent = grown(PAPER, rng, 2)
    child = mutate(parent, PAPER, rng)
    # Outside one subexpression the two trees agree: find the first differing path.
    differing = [p for p, t in walk(parent) if _at(child, p) != t]
    if differing:
        top = differing[0]
        assert all(p[: len(top)] == top for p in differing)


def _at(tree, path):
    for i in path:
        if not isinstance(tree, Call) or i >= len(tree.args):
            return None
        tree = tree.args[i]
    return tree


@settings(max_examples=100, deadline=None)
@given(seed=seeds)
def test_recombination_inserts_a_subexpression_of_the_second_parent(seed):
    rng = np.random.default_rng(seed)
    first, second = grown(PAPER, rng, 2), grown(PAPER, rng, 2)
    child = recombine(first, second, PAPER, rng)
    donors = {t for _, t in walk(second)}
    # Some position of the child holds a donor, and outside it the child is the first parent.
    assert any(t in donors and _replaced(first, p, t) == child for p, t in walk(child))


def _replaced(tree, path, new):
    from hyper_trainers.gp.tree import replace

    return replace(tree, path, new) if _at(tree, path) is not None else None


def test_recombination_respects_the_level_of_the_cut():
    rng = np.random.default_rng(0)
    deep = Call("sin", (Call("sin", (Call("sin", (Var(0),)),)),))  # depth 3 everywhere
    for _ in range(200):
        assert recombine(deep, deep, PAPER, rng).depth <= 3


def test_mutation_at_full_depth_gives_an_atom():
    rng = np.random.default_rng(1)
    pset = PrimitiveSet(max_depth=1)
    for _ in range(100):
        child = mutate(Call("sin", (Var(0),)), pset, rng)
        assert child.depth <= 1


@given(seed=seeds)
def test_seeded_determinism(seed):
    a = grown(PAPER, np.random.default_rng(seed))
    b = grown(PAPER, np.random.default_rng(seed))
    assert a == b


def test_generator_uses_every_primitive():
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(400):
        for _, t in walk(random_tree(PAPER, rng)):
            seen.add(t.function if isinstance(t, Call) else type(t).__name__)
    assert seen >= set(FUNCTIONS) | {"Var", "Const"}


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"functions": ()}, "must not be empty"),
        ({"functions": ("sin", "tan")}, "unknown GP function 'tan'"),
        ({"functions": ("sin", "sin")}, "listed twice"),
        ({"max_depth": 0}, "max_depth"),
        ({"random_constant": (5.0, -5.0)}, "random_constant"),
        ({"n_variables": 0, "constants": (), "random_constant": None}, "no atoms"),
    ],
)
def test_primitive_set_validation(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PrimitiveSet(**kwargs)


@given(depth=st.integers(0, 5), seed=seeds)
def test_generator_depth_argument(depth, seed):
    tree = random_tree(PrimitiveSet(max_depth=5), np.random.default_rng(seed), depth)
    assert tree.depth <= depth and (depth == 0) == (tree.depth == 0)
