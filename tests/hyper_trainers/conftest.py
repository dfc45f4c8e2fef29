"""Shared fixtures; also puts this folder on sys.path so spawned workers can import ``slow_env``."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)
# Spawned worker processes (process evaluator, Ray) import test envs and test modules by module
# name (a Ray task pickles a test's function by reference): this folder and its subfolders, which
# mirror the package's layout.
FOLDERS = [HERE, *sorted(str(p) for p in Path(HERE).iterdir() if p.is_dir() and p.name[0] != "_")]
for folder in FOLDERS[1:]:  # a test may take a helper from another's module (test_trainer's)
    if folder not in sys.path:
        sys.path.append(folder)
os.environ["PYTHONPATH"] = os.pathsep.join(
    [*FOLDERS, *[p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]]
)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)
