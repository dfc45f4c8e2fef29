"""Expression trees (the paper's CPPFs): immutable nodes, vectorised evaluation, JSON.

A tree is a :class:`Call` of a registered function on subtrees, a :class:`Var` (the CPPF inputs
x1…x4 = the substrate's (x1, y1, x2, y2)) or a :class:`Const`. Nodes are frozen, so operators
share unchanged subtrees between parent and child instead of copying them.

Depth counts function levels: an atom has depth 0, ``sin(x1)`` depth 1, and the paper's
``sin(x1)*(x3 + sin(x4))`` (eq. 5) depth 3.

JSON form: a call is ``[name, arg, ...]``, a variable ``"x1"``, a constant a number, e.g.
``["mul", ["sin", "x1"], ["add", "x3", ["sin", "x4"]]]``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hyper_trainers.gp.functions import LIMIT, get_function, sanitize


@dataclass(frozen=True, slots=True)
class Var:
    """The CPPF input ``x{index + 1}``: column ``index`` of the coordinate array."""

    index: int
    size: int = field(default=1, init=False, compare=False, repr=False)
    depth: int = field(default=0, init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.index < 0:
            raise ValueError(f"variable index must be >= 0, got {self.index}")


@dataclass(frozen=True, slots=True)
class Const:
    """A constant (the paper's −1, or a RandomReal(−5, 5) drawn when the atom was created)."""

    value: float
    size: int = field(default=1, init=False, compare=False, repr=False)
    depth: int = field(default=0, init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        if not math.isfinite(self.value):
            raise ValueError(f"constants must be finite, got {self.value}")


@dataclass(frozen=True, slots=True)
class Call:
    """A registered function applied to subtrees; ``size`` and ``depth`` are computed once."""

    function: str
    args: tuple[Tree, ...]
    size: int = field(default=0, init=False, compare=False, repr=False)
    depth: int = field(default=0, init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        arity = get_function(self.function).arity
        if len(self.args) != arity:
            raise ValueError(f"'{self.function}' takes {arity} arguments, got {len(self.args)}")
        object.__setattr__(self, "size", 1 + sum(a.size for a in self.args))
        object.__setattr__(self, "depth", 1 + max(a.depth for a in self.args))


Tree = Call | Var | Const

#: A subexpression's position: the argument indices from the root (``()`` is the root).
Path = tuple[int, ...]


# -- evaluation ---------------------------------------------------------------------------------


def evaluate(tree: Tree, coords: np.ndarray) -> np.ndarray:
    """The tree's value at every row of ``coords`` (n, k), as an (n,) array, always finite.

    One numpy call per node over all n points: no Python loop over points. Inputs are sanitised
    too, so even non-finite coordinates cannot produce NaN.
    """
    coords = np.asarray(coords, dtype=np.float64)
    if coords.ndim != 2:
        raise ValueError(f"coords must have shape (n, k), got {coords.shape}")
    columns = sanitize(coords.T.copy())
    return _evaluate(tree, columns, coords.shape[0])


def _evaluate(tree: Tree, columns: np.ndarray, n: int) -> np.ndarray:
    if isinstance(tree, Call):
        return get_function(tree.function)(*(_evaluate(a, columns, n) for a in tree.args))
    if isinstance(tree, Var):
        if tree.index >= len(columns):
            raise ValueError(f"x{tree.index + 1} needs {tree.index + 1} coordinates per point")
        return columns[tree.index].copy()
    return np.full(n, float(np.clip(tree.value, -LIMIT, LIMIT)))


# -- structure ----------------------------------------------------------------------------------


def walk(tree: Tree, path: Path = ()) -> Iterator[tuple[Path, Tree]]:
    """Every subexpression with its path, root first (pre-order); ``len(path)`` is its level."""
    yield path, tree
    if isinstance(tree, Call):
        for i, arg in enumerate(tree.args):
            yield from walk(arg, (*path, i))


def subtree(tree: Tree, path: Path) -> Tree:
    for i in path:
        assert isinstance(tree, Call), "path leads below an atom"
        tree = tree.args[i]
    return tree


def replace(tree: Tree, path: Path, new: Tree) -> Tree:
    """A copy of ``tree`` with the subexpression at ``path`` replaced (siblings are shared)."""
    if not path:
        return new
    if not isinstance(tree, Call):
        raise ValueError("path leads below an atom")
    head, rest = path[0], path[1:]
    args = list(tree.args)
    args[head] = replace(args[head], rest, new)
    return Call(tree.function, tuple(args))


# -- JSON ---------------------------------------------------------------------------------------


def to_json(tree: Tree) -> Any:
    """Nested lists, strings and numbers; :func:`from_json` inverts it exactly."""
    if isinstance(tree, Call):
        return [tree.function, *(to_json(a) for a in tree.args)]
    if isinstance(tree, Var):
        return f"x{tree.index + 1}"
    return float(tree.value)


def from_json(data: Any) -> Tree:
    """Parse :func:`to_json` output; raises ValueError naming what is wrong."""
    if isinstance(data, bool):
        raise ValueError(f"not a GP tree node: {data!r}")
    if isinstance(data, (int, float)):
        return Const(float(data))
    if isinstance(data, str):
        if data[:1] == "x" and data[1:].isdigit() and int(data[1:]) >= 1:
            return Var(int(data[1:]) - 1)
        raise ValueError(f"unknown GP variable '{data}' (expected x1, x2, …)")
    if isinstance(data, list) and data and isinstance(data[0], str):
        return Call(data[0], tuple(from_json(a) for a in data[1:]))
    raise ValueError(f"not a GP tree node: {data!r}")
