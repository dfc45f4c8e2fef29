"""Reading YAML and JSON that someone else wrote: config files, study files, ``--set`` values,
run folders' JSON and checkpoints.

Parsing is bounded before it starts and while it runs, so a hostile file costs time and memory
proportional to its size, never to what it would expand to:

* **size**: at most ``max_bytes`` are read (one byte more tells that a file is too large);
* **aliases**: YAML anchors and aliases are refused outright, in the composer, before any node
  is shared: a "billion laughs" file of a few hundred bytes that would expand to 10⁹ nodes fails
  at its first anchor (configs never need them, and ``<<`` merge keys need an alias too);
* **depth**: nesting deeper than ``max_depth`` is refused, for YAML while composing (before the
  composer's recursion gets that deep), for JSON by one linear scan of the brackets outside
  strings before ``json.loads`` (whose C scanner recurses once per level);
* anything else the parsers reject (bad syntax, integers beyond Python's digit limit) becomes the
  same one-line :class:`UntrustedInputError`.

NaN and infinity in JSON values are parsed (``best.json`` may hold a NaN fitness); the typed
config loader refuses them where a number must be finite.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

import yaml

#: config and study files, run folders' config.json: far above any real one (a paper study is
#: ~3 KiB, a config.json with a 1000-input substrate ~100 KiB)
MAX_CONFIG_BYTES = 8 * 2**20
#: checkpoint.json holds whole populations (NEAT genomes, GP trees) as JSON
MAX_CHECKPOINT_BYTES = 256 * 2**20
#: a ``--set`` value
MAX_VALUE_BYTES = 64 * 2**10
#: nesting levels of mappings and lists; a config is about 4 deep, a checkpoint about 8
MAX_DEPTH = 64


class UntrustedInputError(ValueError):
    """A file or value is too large, too deep, uses YAML aliases or does not parse (one line).

    A ValueError, so each reader can turn it into its own error (``ConfigError``,
    ``CheckpointError``, ``ReplayError``) with the message unchanged."""


class UnparsableError(UntrustedInputError):
    """The text is not valid YAML/JSON (as opposed to valid but over a bound)."""


class _BoundedLoader(yaml.SafeLoader):
    """PyYAML's safe loader refusing anchors and aliases and nesting beyond ``max_depth``."""

    max_depth = MAX_DEPTH

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
            raise UntrustedInputError(
                f"YAML anchors and aliases are not allowed ('{event.anchor}' at line "
                f"{event.start_mark.line + 1})"
            )
        self._depth += 1
        if self._depth > self.max_depth:
            raise UntrustedInputError(
                f"nesting deeper than {self.max_depth} levels (at line {event.start_mark.line + 1})"
            )
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return " ".join(text.split("\n")[:1]) if text else type(error).__name__


def _size(nbytes: int) -> str:
    for unit in ("bytes", "KiB", "MiB", "GiB"):
        if nbytes < 1024 or unit == "GiB":
            return f"{nbytes:.0f} {unit}" if unit == "bytes" else f"{nbytes:.1f} {unit}"
        nbytes /= 1024  # type: ignore[assignment]
    raise AssertionError  # pragma: no cover


def _check_size(text: str, max_bytes: int, what: str) -> None:
    if len(text) > max_bytes:  # characters ≥ bytes / 4: a cheap pre-check for strings
        raise UntrustedInputError(f"{what} is larger than the limit of {_size(max_bytes)}")


#: a JSON string (skipped) or a bracket (counted)
_JSON_TOKEN = re.compile(r'"(?:[^"\\]|\\.)*"|[\[\]{}]')


def json_depth(text: str) -> int:
    """The deepest nesting of ``[``/``{`` in JSON ``text`` (brackets inside strings ignored);
    linear in the text, no recursion, visiting only strings and brackets."""
    depth = deepest = 0
    for match in _JSON_TOKEN.finditer(text):
        char = match.group()
        if char in "[{":
            depth += 1
            if depth > deepest:
                deepest = depth
        elif char in "]}":
            depth -= 1
    return deepest


def loads_yaml(
    text: str, *, what: str = "YAML", max_bytes: int = MAX_CONFIG_BYTES, max_depth: int = MAX_DEPTH
) -> Any:
    """Parse YAML ``text`` (a JSON document is YAML too) within the bounds above."""
    _check_size(text, max_bytes, what)
    loader = _BoundedLoader(text)
    loader.max_depth = max_depth
    try:
        return loader.get_single_data()
    except UntrustedInputError as error:
        raise UntrustedInputError(f"{what}: {error}") from None
    except (yaml.YAMLError, ValueError, RecursionError) as error:
        raise UnparsableError(f"cannot parse {what}: {_first_line(error)}") from None
    finally:
        loader.dispose()


def loads_json(
    text: str, *, what: str = "JSON", max_bytes: int = MAX_CONFIG_BYTES, max_depth: int = MAX_DEPTH
) -> Any:
    """Parse JSON ``text`` within the bounds above."""
    _check_size(text, max_bytes, what)
    depth = json_depth(text)
    if depth > max_depth:
        raise UntrustedInputError(f"{what}: nesting deeper than {max_depth} levels ({depth})")
    try:
        return json.loads(text)
    except (ValueError, RecursionError) as error:  # JSONDecodeError is a ValueError
        raise UnparsableError(f"cannot parse {what}: {_first_line(error)}") from None


def read_text(path: str | Path, *, max_bytes: int = MAX_CONFIG_BYTES, what: str = "") -> str:
    """A file's UTF-8 text, reading at most ``max_bytes + 1`` bytes.

    Raises:
        OSError: the file cannot be read (callers word their own message).
        UntrustedInputError: it is larger than ``max_bytes`` or not UTF-8.
    """
    what = what or f"'{path}'"
    with open(path, "rb") as handle:
        # a regular file's size is known: ask for no more (read(n) allocates n bytes up front)
        size = os.fstat(handle.fileno()).st_size
        data = handle.read(min(size, max_bytes) + 1 if size else max_bytes + 1)
    if len(data) > max_bytes:
        raise UntrustedInputError(f"{what} is larger than the limit of {_size(max_bytes)}")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise UnparsableError(f"{what} is not UTF-8 text: {error.reason}") from None


def load_path(
    path: str | Path,
    *,
    what: str = "",
    max_bytes: int = MAX_CONFIG_BYTES,
    max_depth: int = MAX_DEPTH,
) -> Any:
    """Read and parse a file: JSON for ``.json``, YAML otherwise (OSError passes through)."""
    what = what or f"'{path}'"
    text = read_text(path, max_bytes=max_bytes, what=what)
    parse = loads_json if Path(path).suffix.lower() == ".json" else loads_yaml
    return parse(text, what=what, max_bytes=max_bytes, max_depth=max_depth)
