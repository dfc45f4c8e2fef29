"""The code blocks of README.md and docs/*.md run as a reader would copy them, so that a page
cannot drift from the code.

One test per page, run with [Sybil](https://sybil.readthedocs.io) in a temp folder that the
page's blocks share, in order (runs.md trains a run, then replays, plots and shows it):

* ```` ```python ```` blocks run as they are, in one namespace per page (a block may use what an
  earlier block of the page defined). Sybil's invisible block, an HTML comment
  ``<!-- invisible-code-block: python`` … ``-->``, sets up what a snippet takes as given (a
  substrate, a cheap evaluator) without showing it to the reader.
* ```` ```bash ```` blocks run command by command, in this process (no interpreter start and
  imports to pay for each): ``hyper-train …`` through ``hyper_trainers.cli.main``, what the
  console script calls, and ``python SCRIPT …`` (or ``-m MODULE``) as ``__main__`` with its
  ``sys.argv``; each must exit 0. ``pip install …`` is not run (the test runs in the environment it
  would set up). ``\\`` continuations, ``&&``, ``# comments``, quotes and globs work as in bash;
  any other command fails the test, so a block the test cannot run has to be marked.
* ```` ```yaml ```` blocks must parse.
* ``<!-- invisible-code-block: bash`` … ``-->`` runs commands as a bash block does, unseen: the
  runs a page takes as given (ppo.md plots PPO beside the HyperGP runs of runs.md).

Markers are HTML comments on the line before a block (invisible on GitHub and on the site):

* ``<!-- skip: next "reason" -->`` (Sybil's): the next block is not run. A reason is required.
* ``<!-- docs-test: budget FLAGS; SCOPE: FLAGS … -->``: the next bash block runs with FLAGS
  appended to its training commands (new evolution runs: argparse keeps a flag's last value and a
  later ``--set`` wins), and each ``SCOPE: FLAGS`` appended to its commands of that scope: an
  algorithm (``hypergp``: new runs of ``--algo hypergp``; ``ppo``), ``resume``
  (``hyper-train --resume``), ``replay``, ``plot``, ``show``, ``study``, ``python`` (a
  ``python SCRIPT`` line). ``drop: FLAG …`` first takes each FLAG and its value out of the
  block's commands: with ``drop: --workers`` and ``--evaluator serial``, a process-evaluator
  example runs serially, since starting worker processes costs 10–20 s on a loaded machine
  (tests/hyper_trainers/core/test_evaluators.py runs that evaluator). A command run with a budget is
  still run: what it checks is that the command works as written, not its numbers.
* ``<!-- docs-test: output [of PREFIX] -->``: the next block (any language) is the output of the
  page's last command, or of its last command that starts with PREFIX. Each of its lines must be
  a line of that command's stdout and stderr, in order (other lines may come between; ``…``
  matches any text). That command must have run as written, without a budget.
* ``<!-- docs-test: output full [of PREFIX] -->``: the same, for the output of a command the
  suite runs only with a budget; compared when ``DOCS_TEST_FULL=1``.
* ``<!-- docs-test: file PATH -->``: the next block is written to PATH in the page's folder, for
  a later command to read, instead of being run.

``DOCS_TEST_FULL=1`` runs every command as written (no budgets) and compares the ``output full``
blocks too: many minutes, not for CI, but how to check (or regenerate) the numbers a page quotes
from its long runs. ``HYPER_TRAIN_CORES=1`` is set for the pages, so that ``--evaluator auto``
picks the serial evaluator without its probe of about a second a run: the evaluator never
changes a run's numbers. The budgets keep all pages at about a minute on 2 cores.
"""

from __future__ import annotations

import contextlib
import glob
import importlib
import io
import os
import re
import runpy
import shlex
import sys
import time
import unittest
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import yaml
from sybil import Document, Example, Region
from sybil.evaluators.skip import Skipper
from sybil.parsers.markdown import PythonCodeBlockParser, SkipParser
from sybil.parsers.markdown.lexers import DirectiveInHTMLCommentLexer, RawFencedCodeBlockLexer

from hyper_trainers import ALGORITHMS, cli
from hyper_trainers.study.config import bundled_studies, load_study

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FULL = os.environ.get("DOCS_TEST_FULL") == "1"
#: The languages a page's fenced blocks may have: run (python, bash), parsed (yaml), or shown.
LANGUAGES = {"python", "bash", "yaml", "text", ""}
#: Where a budget's flags go (``drop``: flags taken out of the block's commands, with values).
SCOPES = {
    "train",
    "resume",
    *ALGORITHMS,
    "ppo",
    "replay",
    "plot",
    "show",
    "study",
    "python",
    "drop",
}
STATE = "__docs_test__"  # the page's PageState in the Sybil namespace


@dataclass
class Command:
    text: str  # as the page writes it
    output: str
    budgeted: bool
    seconds: float


@dataclass
class PageState:
    folder: Path
    budgets: dict[int, dict[str, list[str]]] = field(default_factory=dict)  # block start → budget
    commands: list[Command] = field(default_factory=list)


def _state(example: Example) -> PageState:
    return example.namespace[STATE]


def _where(example: Example) -> str:
    return f"{Path(example.path).relative_to(ROOT)}:{example.line}"


# ---- parsing -------------------------------------------------------------------------------

FENCES = RawFencedCodeBlockLexer(info_pattern=re.compile(r"(?P<language>[^\s`]*)[^\n]*\n"))
DIRECTIVES = DirectiveInHTMLCommentLexer(directive="docs-test", arguments=".+?")
INVISIBLE_BASH = DirectiveInHTMLCommentLexer(directive="invisible-code-block", arguments="bash")


def parse_budget(text: str) -> dict[str, list[str]]:
    """``FLAGS; SCOPE: FLAGS`` → scope → flags."""
    budget: dict[str, list[str]] = {}
    for part in filter(None, (p.strip() for p in text.split(";"))):
        scope, colon, flags = part.partition(":")
        if not colon or scope.strip().startswith("-"):
            scope, flags = "train", part
        if scope.strip() not in SCOPES:
            raise ValueError(f"budget scope {scope.strip()!r}: choose one of {sorted(SCOPES)}")
        budget.setdefault(scope.strip(), []).extend(shlex.split(flags))
    return budget


def docs_test_parser(document: Document):
    """Regions for the bash and yaml blocks and the ``docs-test`` markers of one page."""
    blocks = list(FENCES(document))
    claimed = set()
    for directive in DIRECTIVES(document):
        action, _, rest = directive.lexemes["arguments"].strip().partition(" ")
        block = next((b for b in blocks if b.start >= directive.end), None)
        if block is None:
            raise ValueError(f"{document.path}: 'docs-test: {action}' before no block")
        language = block.lexemes["language"]
        if action == "budget":
            if language != "bash":
                raise ValueError(f"{document.path}: a budget before a {language!r} block")
            yield Region(directive.start, directive.end, (block.start, parse_budget(rest)), _budget)
        elif action in ("output", "file"):
            if language == "python":
                raise ValueError(f"{document.path}: 'docs-test: {action}' before a python block")
            claimed.add(block.start)
            parsed = (action, rest.strip(), str(block.lexemes["source"]))
            yield Region(directive.start, block.end, parsed, _output_or_file)
        else:
            raise ValueError(f"{document.path}: unknown marker 'docs-test: {action}'")
    for hidden in INVISIBLE_BASH(document):
        yield Region(hidden.start, hidden.end, str(hidden.lexemes["source"]), _run_bash)
    for block in blocks:
        language = block.lexemes["language"]
        if block.start in claimed or language not in ("bash", "yaml"):
            continue
        evaluator = _run_bash if language == "bash" else _parse_yaml
        yield Region(block.start, block.end, str(block.lexemes["source"]), evaluator)


def parse(page: Path) -> Document:
    return Document.parse(str(page), PythonCodeBlockParser(), SkipParser(), docs_test_parser)


# ---- evaluators ----------------------------------------------------------------------------


def _budget(example: Example) -> None:
    start, budget = example.parsed
    _state(example).budgets[start] = {} if FULL else budget


def _parse_yaml(example: Example) -> None:
    yaml.safe_load(example.parsed)


def _output_or_file(example: Example) -> str | None:
    action, argument, text = example.parsed
    state = _state(example)
    if action == "file":
        path = state.folder / argument
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        return None
    full = argument.split(" ")[0] == "full"
    rest = argument[len("full") :].strip() if full else argument
    if rest and not rest.startswith("of "):
        return f"{_where(example)}: 'docs-test: output {argument}': expected [full] [of PREFIX]"
    prefix = rest[len("of ") :].strip()
    if full and not FULL:
        raise unittest.SkipTest("the output of a long run: compared with DOCS_TEST_FULL=1")
    ran = [c for c in state.commands if c.text.startswith(prefix)]
    if not ran:
        return f"{_where(example)}: no command {prefix!r} ran before this output"
    command = ran[-1]
    if command.budgeted:
        return f"{_where(example)}: {command.text!r} ran with a budget; mark its output 'full'"
    return compare_output(text, command.output, f"{_where(example)}: {command.text}")


def compare_output(expected: str, actual: str, what: str) -> str | None:
    """None if every line of ``expected`` is a line of ``actual``, in order (``…``: any text)."""
    lines = [line.rstrip() for line in re.split(r"[\r\n]", actual)]
    at = 0
    for want in expected.strip("\n").splitlines():
        if want.strip() == "…":
            continue
        pattern = re.compile(".*".join(re.escape(part) for part in want.rstrip().split("…")))
        while at < len(lines) and not pattern.fullmatch(lines[at]):
            at += 1
        if at == len(lines):
            return f"{what}: this line is not in the output (in order):\n  {want}\n{actual}"
        at += 1
    return None


def commands(source: str):
    """A bash block's commands, each a list of words (``&&`` separates, ``#`` comments)."""
    for line in source.replace("\\\n", " ").splitlines():
        words: list[str] = []
        for word in [*shlex.split(line, comments=True), "&&"]:
            if word != "&&":
                words.append(word)
            elif words:
                yield words
                words = []


def scopes_of(words: list[str]) -> list[str]:
    """The budget scopes a command is in: ``train`` and its algorithm for a new run."""
    if words[0] == "python":
        return ["python"]
    if len(words) > 1 and words[1] in cli.SUBCOMMANDS:
        return [words[1]]
    if "--resume" in words:
        return ["resume"]
    if "--help" in words or "-h" in words:
        return []
    algo = next((b for a, b in zip(words, words[1:], strict=False) if a == "--algo"), "cmaes")
    return [algo] if algo == "ppo" else ["train", algo]


def _drop(words: list[str], flags: list[str]) -> list[str]:
    """``words`` without ``flags`` and the value after each."""
    kept: list[str] = []
    value_next = False
    for word in words:
        if value_next:
            value_next = False
        elif word in flags:
            value_next = True
        else:
            kept.append(word)
    return kept


def _expand(words: list[str], folder: Path) -> list[str]:
    """Globs expanded as bash does (a pattern that matches nothing stays as it is)."""
    out: list[str] = []
    for word in words:
        found = sorted(glob.glob(word, root_dir=folder)) if any(c in word for c in "*?[") else []
        out += found or [word]
    return out


def _run_bash(example: Example) -> str | None:
    state = _state(example)
    budget = state.budgets.pop(example.region.start, {})
    for words in commands(example.parsed):
        if words[0] == "pip":
            continue
        if words[0] not in ("hyper-train", "python"):
            return f"{_where(example)}: cannot run {words[0]!r}; mark the block skip or change it"
        extra = [flag for scope in scopes_of(words) for flag in budget.get(scope, [])]
        kept = _drop(words[1:], budget.get("drop", []))
        argv = _expand(kept + extra, state.folder)
        start = time.perf_counter()
        status, output = (_hyper_train if words[0] == "hyper-train" else _python)(argv)
        text = shlex.join(words)
        if status != 0:
            return f"{_where(example)}: {text} (run as {argv}) exited {status}:\n{output[-3000:]}"
        seconds = time.perf_counter() - start
        state.commands.append(Command(text, output, bool(extra) or kept != words[1:], seconds))
    return None


def _hyper_train(argv: list[str]) -> tuple[int, str]:
    """``hyper-train ARGV`` in this process: its exit status and its stdout and stderr."""
    return _captured(lambda: cli.main(argv))


def _python(argv: list[str]) -> tuple[int, str]:
    """``python SCRIPT ARGS`` (or ``-m MODULE``) in this process, as ``__main__``: no interpreter
    start and imports to pay for each (seconds apiece on a loaded machine)."""

    def run() -> int:
        with _patched(sys, "argv", argv[1:] if argv[0] == "-m" else argv):
            if argv[0] == "-m":
                runpy.run_module(argv[1], run_name="__main__", alter_sys=True)
            else:
                runpy.run_path(argv[0], run_name="__main__")
        return 0

    return _captured(run)


@contextlib.contextmanager
def _patched(owner, name, value):
    old = getattr(owner, name)
    setattr(owner, name, value)
    try:
        yield
    finally:
        setattr(owner, name, old)


def _captured(run) -> tuple[int, str]:
    """The exit status of ``run()`` (or of its SystemExit) and what it printed on stdout/stderr."""
    captured = io.StringIO()
    with contextlib.redirect_stdout(captured), contextlib.redirect_stderr(captured):
        try:
            status = run()
        except SystemExit as stop:  # argparse: --help, a usage error; sys.exit in a script
            status = stop.code if isinstance(stop.code, int) else 0 if stop.code is None else 1
    return status, captured.getvalue()


# ---- the tests -----------------------------------------------------------------------------


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_page_blocks_run(page, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("HYPER_TRAIN_CORES", "1")
    for name in ("examples", "benchmarks"):  # `python examples/x.py` as from the checkout
        (tmp_path / name).symlink_to(ROOT / name)
    document = parse(page)
    state = document.namespace[STATE] = PageState(tmp_path)
    start = time.perf_counter()
    skipped = []
    for example in document:
        try:
            example.evaluate()
        except unittest.SkipTest as reason:
            skipped.append(f"{_where(example)}: {reason}")
    # seen with pytest -s: what the page costs, and where
    print(f"\n{page.name}: {time.perf_counter() - start:.1f} s; skipped: {skipped}")
    for command in sorted(state.commands, key=lambda c: -c.seconds)[:5]:
        print(f"  {command.seconds:5.1f} s  {command.text}")


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_page_markers_are_well_formed(page):
    """Every skip gives its reason, and every block's language is one the test knows."""
    document = parse(page)
    for _, region in document.regions:
        if isinstance(region.evaluator, Skipper):
            action, reason = region.parsed
            line = document.line_column(region.start)
            assert action == "end" or reason, f"{page.name} {line}: a skip without a reason"
    languages = {str(b.lexemes["language"]) for b in FENCES(document)}
    assert languages <= LANGUAGES, f"{page.name}: blocks in {languages - LANGUAGES}"


@pytest.mark.parametrize("command", ["train", "replay", "plot", "show", "study"])
def test_cli_synopsis_names_every_flag(command):
    """docs/cli.md's synopsis at the top lists every flag of every command."""
    text = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    synopsis = text.split("```")[1]
    name = "hyper-train" if command == "train" else f"hyper-train {command}"
    lines = re.findall(rf"^{name} (?:[^\n]|\n {{12}})*", synopsis, re.MULTILINE)
    if command == "train":
        lines = [line for line in lines if line.split()[1] not in cli.SUBCOMMANDS]
    flags = set(re.findall(r"--[a-z][a-z-]*", " ".join(lines)))
    parser = importlib.import_module(f"hyper_trainers.cli.{command}").build_parser()
    options = {o for a in parser._actions for o in a.option_strings if o.startswith("--")}
    assert sorted(options - flags - {"--help", "--version"}) == []


def test_study_help_names_the_quick_seeds():
    """``hyper-train study --help`` says how many seeds ``--quick`` runs of each bundled study,
    and the quick report's header says it too (not the full study's "10 seeds each" alone)."""
    parser = importlib.import_module("hyper_trainers.cli.study").build_parser()
    quick = next(a for a in parser._actions if "--quick" in a.option_strings)
    for name in bundled_studies():
        study = load_study(name).quickened()
        assert f"{name}: {study.quick.seeds}" in quick.help
        header = f"The quick variant (`--quick`): at most {study.seeds} "
        assert study.description.startswith(header)
