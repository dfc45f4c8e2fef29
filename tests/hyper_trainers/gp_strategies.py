"""Hypothesis strategies and a scalar reference evaluator shared by the GP tests."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

from hyper_trainers.gp import FUNCTIONS, LIMIT, Call, Const, PrimitiveSet, Tree, Var

#: Per-point reference implementations, written with ``math`` independently of the registry.
SCALAR = {
    "add": lambda a, b: a + b,
    "mul": lambda a, b: a * b,
    "sin": math.sin,
    "cos": math.cos,
    "atan": math.atan,
    "sqrt_abs": lambda a: math.sqrt(abs(a)),
    "abs": abs,
    "gauss": lambda a: math.exp(-a * a),
    "gauss2": lambda a, b: math.exp(-((a - b) ** 2)),
}


def clamp(v: float) -> float:
    return 0.0 if math.isnan(v) else min(max(v, -LIMIT), LIMIT)


def scalar_eval(tree: Tree, point: tuple[float, ...]) -> float:
    """One point at a time, in plain Python: the oracle for the vectorised evaluator."""
    if isinstance(tree, Var):
        return clamp(point[tree.index])
    if isinstance(tree, Const):
        return clamp(tree.value)
    return clamp(SCALAR[tree.function](*(scalar_eval(a, point) for a in tree.args)))


def trees(max_leaves: int = 30, constants: st.SearchStrategy[float] | None = None):
    """Arbitrary trees (any depth) over the whole registry, x1…x4 and finite constants."""
    if constants is None:
        constants = st.floats(-1e9, 1e9, allow_nan=False)
    atoms = st.builds(Var, st.integers(0, 3)) | st.builds(Const, constants)

    def extend(children):
        return st.sampled_from(sorted(FUNCTIONS)).flatmap(
            lambda name: st.tuples(*[children] * FUNCTIONS[name].arity).map(
                lambda args: Call(name, args)
            )
        )

    return st.recursive(atoms, extend, max_leaves=max_leaves)


#: Primitive sets over the registry with depth bounds 1-6 and sometimes odd function subsets.
primitive_sets = st.builds(
    PrimitiveSet,
    functions=st.lists(st.sampled_from(sorted(FUNCTIONS)), min_size=1, unique=True).map(tuple),
    max_depth=st.integers(1, 6),
)

seeds = st.integers(0, 2**32 - 1)


def coords(n: int = 16, scale: float = 1.0, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-scale, scale, size=(n, 4))
