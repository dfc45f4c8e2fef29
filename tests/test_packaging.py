"""What a clone and an install meet: the pre-commit hooks work offline, and pyproject.toml
says what the package is and needs."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
tomllib = pytest.importorskip("tomllib")


def pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def requirement_names(requirements: list[str]) -> set[str]:
    return {re.split(r"[<>=!~\[; ]", req, maxsplit=1)[0].lower() for req in requirements}


def test_the_pre_commit_hooks_fetch_nothing():
    """pre-commit clones every repo a hook names; local hooks of the dev environment's tools
    (the dev extra installs them) run offline."""
    config = yaml.safe_load((ROOT / ".pre-commit-config.yaml").read_text())
    hooks = [hook for repo in config["repos"] for hook in repo["hooks"]]
    assert [repo["repo"] for repo in config["repos"]] == ["local"]
    assert {hook["id"] for hook in hooks} == {"ruff-check", "ruff-format", "mypy"}
    assert all(hook["language"] == "system" for hook in hooks)
    dev = requirement_names(pyproject()["project"]["optional-dependencies"]["dev"])
    for hook in hooks:
        tool = hook["entry"].removeprefix("python -m ").split()[0]
        assert tool in dev, f"{hook['id']} runs {tool}, which the dev extra lacks"


def test_pyproject_says_what_the_package_is():
    project = pyproject()["project"]
    classifiers = set(project["classifiers"])
    assert "Typing :: Typed" in classifiers  # hyper_trainers and vivae_gym ship py.typed
    assert any(c.startswith("Development Status :: ") for c in classifiers)
    low = project["requires-python"].removeprefix(">=3.")
    versions = {c.rsplit(" ", 1)[-1] for c in classifiers if re.fullmatch(r".*Python :: 3\.\d+", c)}
    assert f"3.{low}" in versions and all(int(v.split(".")[1]) >= int(low) for v in versions)


def test_installation_lists_every_core_dependency():
    page = (ROOT / "docs" / "installation.md").read_text()
    names = requirement_names(pyproject()["project"]["dependencies"])
    missing = [name for name in sorted(names) if name not in page]
    assert not missing, f"docs/installation.md does not name {missing}"


def test_the_video_extra_has_what_record_video_needs():
    """Gymnasium's RecordVideo writes with moviepy; replay --video's MP4s with imageio."""
    video = requirement_names(pyproject()["project"]["optional-dependencies"]["video"])
    assert {"imageio", "moviepy"} <= video
