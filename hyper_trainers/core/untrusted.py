"""Reading YAML and JSON that someone else wrote: config files, study files, ``--set`` values,
run folders' JSON and checkpoints.

Parsing is bounded before it starts and while it runs, so a hostile file costs time and memory
proportional to its size, never to what it would expand to:

* **size**: at most ``max_bytes`` are read (one byte more tells that a file is too large);
* **aliases**: YAML aliases are counted at the size of what they stand for, in the composer,
  and a document whose expansion exceeds ``max_nodes`` nodes is refused there, before anything
  downstream (the typed config, ``json.dumps``) walks the shared structure and expands it: a
  "billion laughs" file of 500 bytes that would expand to 10⁹ nodes fails at the alias that
  crosses the limit, with one small tree composed. Aliases within that bound stay allowed
  (``yaml.safe_dump`` writes them for shared objects; ``<<`` merge keys use them); an alias of
  the node that contains it (a cycle, infinite once walked) is refused;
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

from hyper_trainers.core.limits import format_bytes

#: config and study files, run folders' config.json: far above any real one (a paper study is
#: ~3 KiB, a config.json with a 1000-input substrate ~100 KiB)
MAX_CONFIG_BYTES = 8 * 2**20
#: checkpoint.json holds whole populations (NEAT genomes, GP trees) as JSON
MAX_CHECKPOINT_BYTES = 256 * 2**20
#: a ``--set`` value
MAX_VALUE_BYTES = 64 * 2**10
#: nesting levels of mappings and lists; a config is about 4 deep, a checkpoint about 8
MAX_DEPTH = 64
#: YAML nodes once aliases are expanded; the paper's study has about 500
MAX_NODES = 1_000_000


class UntrustedInputError(ValueError):
    """A file or value is too large, too deep, expands YAML aliases too far or does not parse.

    A ValueError, so each reader can turn it into its own error (``ConfigError``,
    ``CheckpointError``, ``ReplayError``) with the message unchanged."""


class UnparsableError(UntrustedInputError):
    """The text is not valid YAML/JSON (as opposed to valid but over a bound)."""


class _BoundedLoader(yaml.SafeLoader):
    """PyYAML's safe loader counting nodes with aliases expanded (at most ``max_nodes``),
    refusing cyclic aliases and nesting beyond ``max_depth``."""

    max_depth = MAX_DEPTH
    max_nodes = MAX_NODES

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0
        self._nodes = 0  # nodes composed so far, each alias counted as its anchor's size
        self._sizes: dict[int, int] = {}  # id(anchored node) → its expanded size, once complete

    def compose_node(self, parent: Any, index: Any) -> Any:
        event = self.peek_event()
        line = event.start_mark.line + 1
        if isinstance(event, yaml.AliasEvent):
            node = super().compose_node(parent, index)  # the anchored node itself, shared
            size = self._sizes.get(id(node))
            if size is None:
                raise UntrustedInputError(f"YAML alias '*{event.anchor}' is cyclic (line {line})")
            self._count(size, line)
            return node
        self._depth += 1
        if self._depth > self.max_depth:
            raise UntrustedInputError(f"nesting deeper than {self.max_depth} levels (line {line})")
        before = self._nodes
        try:
            node = super().compose_node(parent, index)
        finally:
            self._depth -= 1
        self._count(1, line)
        if event.anchor is not None:
            self._sizes[id(node)] = self._nodes - before
        return node

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        """A mapping, refusing a key given twice (YAML would keep the last one silently);
        ``<<`` merge keys may repeat keys, which the mapping's own keys then override."""
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                line = key_node.start_mark.line + 1
                try:
                    first = seen.get(key)
                except TypeError:  # an unhashable key: the constructor words its own error
                    break
                if first is not None:
                    raise UntrustedInputError(
                        f"duplicate key '{key}' (line {line}; first given at line {first})"
                    )
                seen[key] = line
        return super().construct_mapping(node, deep=deep)

    def construct_yaml_timestamp(self, node: Any) -> str:
        """A date or time as its text: no config takes a date, and a study name or option
        that looks like one (``2024-05-01``) stays the string it was written as."""
        return str(self.construct_scalar(node))

    def _count(self, nodes: int, line: int) -> None:
        self._nodes += nodes
        if self._nodes > self.max_nodes:
            raise UntrustedInputError(
                f"more than {self.max_nodes:,} YAML nodes once aliases are expanded "
                f"(at line {line})".replace(",", " ")
            )


_BoundedLoader.add_constructor(
    "tag:yaml.org,2002:timestamp", _BoundedLoader.construct_yaml_timestamp
)


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return " ".join(text.split("\n")[:1]) if text else type(error).__name__


def _check_size(text: str | bytes, max_bytes: int, what: str) -> None:
    if len(text) > max_bytes:  # for a string, characters ≥ bytes / 4: a cheap pre-check
        raise UntrustedInputError(f"{what} is larger than the limit of {format_bytes(max_bytes)}")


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
    text: str,
    *,
    what: str = "YAML",
    max_bytes: int = MAX_CONFIG_BYTES,
    max_depth: int = MAX_DEPTH,
    max_nodes: int = MAX_NODES,
) -> Any:
    """Parse YAML ``text`` (a JSON document is YAML too) within the bounds above."""
    _check_size(text, max_bytes, what)
    loader = _BoundedLoader(text)
    loader.max_depth, loader.max_nodes = max_depth, max_nodes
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
        return json.loads(text, object_pairs_hook=_unique_pairs)
    except _DuplicateKeyError as error:
        line = _json_duplicate_line(text)
        where = f" (line {line})" if line is not None else ""
        raise UntrustedInputError(f"{what}: duplicate key '{error.key}'{where}") from None
    except (ValueError, RecursionError) as error:  # JSONDecodeError is a ValueError
        raise UnparsableError(f"cannot parse {what}: {_first_line(error)}") from None


class _DuplicateKeyError(Exception):
    def __init__(self, key: str) -> None:
        super().__init__(key)
        self.key = key


def _unique_pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """``json.loads``' object hook: a JSON object, refusing a key given twice."""
    data = dict(pairs)
    if len(data) != len(pairs):
        seen: set[str] = set()
        for key, _ in pairs:
            if key in seen:
                raise _DuplicateKeyError(key)
            seen.add(key)
    return data


#: a JSON string, a bracket, or the colon after a key
_JSON_KEY_TOKEN = re.compile(r'"(?:[^"\\]|\\.)*"\s*:|[\[\]{}]|"(?:[^"\\]|\\.)*"')


def _json_duplicate_line(text: str) -> int | None:
    """The line of the first repeated key of a JSON object in ``text`` (only called once
    ``json.loads`` found one): one linear scan keeping each open object's keys."""
    stack: list[set[str] | None] = []  # None for a list
    for match in _JSON_KEY_TOKEN.finditer(text):
        token = match.group()
        if token in "[{":
            stack.append(set() if token == "{" else None)
        elif token in "]}":
            if stack:
                stack.pop()
        elif token.endswith(":") and stack and stack[-1] is not None:
            key = json.loads(token[:-1].rstrip())
            if key in stack[-1]:
                return text.count("\n", 0, match.start()) + 1
            stack[-1].add(key)
    return None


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
    _check_size(data, max_bytes, what)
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
