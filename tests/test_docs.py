"""The documentation: every public name has a docstring, and the site builds strictly."""

from __future__ import annotations

import inspect
import subprocess
import sys
from pathlib import Path

import pytest

import hyper_trainers
import vivae_gym

ROOT = Path(__file__).resolve().parents[1]


def _has_mkdocs() -> bool:
    try:
        import mkdocs  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.mark.parametrize("package", [vivae_gym, hyper_trainers], ids=lambda p: p.__name__)
def test_every_public_name_is_documented(package):
    undocumented = []
    for name in package.__all__:
        obj = getattr(package, name)
        if inspect.isclass(obj) or inspect.isfunction(obj):
            if not (obj.__doc__ or "").strip():
                undocumented.append(name)
            if inspect.isclass(obj):
                for attr, member in vars(obj).items():
                    if attr.startswith("_") or not inspect.isfunction(member):
                        continue
                    if not (member.__doc__ or "").strip() and not _inherits_doc(obj, attr):
                        undocumented.append(f"{name}.{attr}")
    assert undocumented == []


def _inherits_doc(cls: type, attr: str) -> bool:
    """Gymnasium's reset/step/render/close are documented by the base class."""
    return any(
        (getattr(base, attr, None).__doc__ or "").strip()
        for base in cls.__mro__[1:]
        if getattr(base, attr, None) is not None
    )


@pytest.mark.skipif(not _has_mkdocs(), reason="mkdocs is not installed (the dev extra has it)")
def test_docs_site_builds_strictly(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert (tmp_path / "api" / "vivae_gym" / "index.html").exists()
