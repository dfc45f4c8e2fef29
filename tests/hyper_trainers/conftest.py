"""Shared fixtures; also puts this folder on sys.path so spawned workers can import ``slow_env``."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)
# Spawned worker processes (process evaluator, Ray) import test envs by module name.
os.environ["PYTHONPATH"] = os.pathsep.join(
    [HERE, *[p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]]
)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)
