"""The documentation: every public name has a docstring, and the site builds strictly."""

from __future__ import annotations

import inspect
import os
import re
import subprocess
import sys
import unicodedata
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
    assert (tmp_path / "quickstart_notebook" / "index.html").exists()
    assert not (tmp_path / "images" / "make_images").exists()  # a script, not a page


#: Where the project's own text lives; none of it may send a reader to the team's reference notes,
#: which users do not have (docs/fidelity.md states what the code relies on instead).
OWN_TEXT = (
    "vivae_gym",
    "hyper_trainers",
    "docs",
    "examples",
    "README.md",
)
#: A citation of a section of the fidelity page, from the docs (relative) or from anywhere else.
FIDELITY_CITATION = re.compile(r"fidelity\.md#([A-Za-z0-9_-]+)")
#: Folders that hold no text of ours (pruned from the walk, not read and then dropped).
NOT_OURS = {".git", ".venv", "venv", "__pycache__", "site", "node_modules", ".hypothesis"}


def _text_files(name: str):
    """(path, text) of every UTF-8 file at ``name`` (a file or a folder) of the repository."""
    top = ROOT / name
    if top.is_file():
        paths = [top]
    else:
        paths = []
        for folder, subfolders, files in os.walk(top):
            subfolders[:] = sorted(d for d in subfolders if d not in NOT_OURS)
            paths += [Path(folder) / f for f in sorted(files)]
    for path in paths:
        try:
            yield path, path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):  # images, compiled caches, dangling links
            continue


def _slug(heading: str) -> str:
    """The anchor Python-Markdown's toc extension (mkdocs) gives a heading."""
    text = unicodedata.normalize("NFKD", heading).encode("ascii", "ignore").decode("ascii")
    text = re.sub(r"[^\w\s-]", "", text).strip().lower()
    return re.sub(r"[-\s]+", "-", text)


def _headings(markdown: str) -> list[str]:
    """The page's headings, outside fenced code."""
    headings, fenced = [], False
    for line in markdown.splitlines():
        if line.lstrip().startswith(("```", "~~~")):
            fenced = not fenced
        elif not fenced and re.match(r"#{1,6} ", line):
            headings.append(line.lstrip("#").strip())
    return headings


@pytest.mark.parametrize("name", OWN_TEXT)
def test_no_file_of_ours_cites_the_reference_notes(name):
    citing = [
        str(path.relative_to(ROOT)) for path, text in _text_files(name) if "SEMANTICS.md" in text
    ]
    assert citing == []


def test_every_cited_fidelity_anchor_is_a_heading_of_the_page():
    headings = _headings((ROOT / "docs" / "fidelity.md").read_text(encoding="utf-8"))
    anchors = [_slug(h) for h in headings]
    assert len(set(anchors)) == len(anchors), "two headings would get the same anchor"
    # Plain words only, so that the site and GitHub's rendering give the same anchor.
    assert [h for h in headings[1:] if not re.fullmatch(r"[A-Za-z0-9 ]+", h)] == []
    cited: dict[str, set[str]] = {}
    for path, text in _text_files("."):
        for anchor in FIDELITY_CITATION.findall(text):
            cited.setdefault(anchor, set()).add(str(path.relative_to(ROOT)))
    assert cited, "nothing cites docs/fidelity.md by section"
    missing = {anchor: sorted(paths) for anchor, paths in cited.items() if anchor not in anchors}
    assert missing == {}
