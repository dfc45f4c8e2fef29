"""The typed surface: mypy and pyright pass over both packages with pyproject.toml's
``[tool.mypy]`` (strict where users call in) and ``[tool.pyright]`` (basic), so CI, which runs
this suite, type-checks every change."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", *args], cwd=ROOT, capture_output=True, text=True, check=False
    )


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("mypy") is None, reason="mypy is not installed")
def test_mypy_passes() -> None:
    # files and options from pyproject.toml; cold (no .mypy_cache) 1-2 min on 2 cores, warm 2 s
    result = _run("mypy")
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("pyright") is None, reason="pyright is not installed")
def test_pyright_passes() -> None:
    # pyright's PyPI wheel runs its JS with node: the one on PATH, else one nodeenv downloads
    version = _run("pyright", "--version")
    if version.returncode != 0:
        pytest.skip(f"pyright cannot run (no node?): {(version.stdout + version.stderr)[-300:]}")
    # files and options from pyproject.toml, the imports resolved in this interpreter; ~40 s
    result = _run("pyright", "--pythonpath", sys.executable)
    assert result.returncode == 0, result.stdout + result.stderr
