"""The typed surface: mypy passes over both packages with pyproject.toml's ``[tool.mypy]`` (strict
where users call in), so CI, which runs this suite, type-checks every change."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("mypy") is None, reason="mypy is not installed")
def test_mypy_passes() -> None:
    # files and options from pyproject.toml; cold (no .mypy_cache) 1-2 min on 2 cores, warm 2 s
    result = subprocess.run(
        [sys.executable, "-m", "mypy"], cwd=ROOT, capture_output=True, text=True, check=False
    )
    assert result.returncode == 0, result.stdout + result.stderr
