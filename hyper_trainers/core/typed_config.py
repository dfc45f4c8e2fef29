"""Typed, frozen dataclass configs built from plain dicts (JSON/YAML) and turned back into them.

Every config in the package goes through :func:`from_dict`, so an unknown key or a value of the
wrong type fails the same way everywhere: a :class:`ConfigError` whose one-line message names the
key and what is allowed. The CLI turns that message into exit status 2.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal, TypeVar, Union

from hyper_trainers.core import untrusted

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration value or key is invalid; the message is one line and names the key."""


def from_dict(cls: type[T], data: Mapping[str, Any] | None, *, where: str = "") -> T:
    """Build dataclass ``cls`` from ``data``, checking keys and value types.

    Args:
        cls: a dataclass type whose fields carry type hints.
        data: the values; missing keys take the field defaults.
        where: dotted prefix used in error messages (``"env."``).
    """
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where.rstrip('.') or 'config'}: expected a mapping, got {data!r}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}  # type: ignore[arg-type]
    unknown = [k for k in data if k not in fields]
    if unknown:
        raise ConfigError(
            f"unknown key '{where}{unknown[0]}'; allowed keys: {', '.join(sorted(fields))}"
        )
    hints = typing.get_type_hints(cls)
    values = {name: coerce(hints[name], value, f"{where}{name}") for name, value in data.items()}
    try:
        return cls(**values)
    except ConfigError:
        raise
    except (TypeError, ValueError) as error:
        raise ConfigError(f"{where.rstrip('.') or cls.__name__}: {error}") from None


def coerce(hint: Any, value: Any, key: str) -> Any:
    """Check ``value`` against type ``hint`` (converting lists to tuples, ints to floats)."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if hint is Any:
        return value
    if origin in (Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return coerce(arg, value, key)
            except ConfigError as error:
                errors.append(str(error))
        raise ConfigError(errors[0] if len(errors) == 1 else f"{key}: invalid value {value!r}")
    if origin is Literal:
        if value not in args:
            raise ConfigError(
                f"{key}: invalid value {value!r}; choose one of {', '.join(map(str, args))}"
            )
        return value
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):  # a class, not an instance
        if isinstance(value, hint):
            return value
        return from_dict(hint, value, where=f"{key}.")
    if origin in (dict, Mapping) or hint is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(f"{key}: expected a mapping, got {value!r}")
        if len(args) == 2 and args[1] is not Any:  # typed values: each checked, named by key
            return {
                coerce(args[0], k, key): coerce(args[1], v, f"{key}.{k}") for k, v in value.items()
            }
        return dict(value)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(coerce(args[0], v, key) for v in value)
        if len(args) != len(value):
            raise ConfigError(f"{key}: expected {len(args)} values, got {len(value)}")
        return tuple(coerce(a, v, key) for a, v in zip(args, value, strict=True))
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: expected true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key}: expected an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key}: expected a number, got {value!r}")
        try:
            number = float(value)
        except OverflowError:  # an int beyond float's range
            number = math.inf if value > 0 else -math.inf
        if not math.isfinite(number):  # every float option is a finite quantity
            raise ConfigError(f"{key}: expected a finite number, got {value!r}")
        return number
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key}: expected a string, got {value!r}")
        return value
    return value


def to_dict(config: Any) -> dict[str, Any]:
    """The JSON-able dict of a dataclass config (tuples become lists)."""

    def plain(value: Any) -> Any:
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
        if isinstance(value, (list, tuple)):
            return [plain(v) for v in value]
        if isinstance(value, Mapping):
            return {str(k): plain(v) for k, v in value.items()}
        return value

    return plain(config)


def load_untrusted(path: str | Path, kind: str = "config file") -> Any:
    """A YAML (``.yaml``/``.yml``) or JSON file's data, of any shape, within the bounds of
    :mod:`hyper_trainers.core.untrusted` (size, depth, aliases expanded, no duplicate keys);
    a file that cannot be read or parsed is a ConfigError naming the ``kind`` of file."""
    path = Path(path)
    try:
        return untrusted.load_path(path, what=f"{kind} '{path}'")
    except OSError as error:
        raise ConfigError(f"cannot read {kind} '{path}': {error.strerror}") from None
    except untrusted.UntrustedInputError as error:
        raise ConfigError(str(error)) from None


def load_file(path: str | Path) -> dict[str, Any]:
    """Read a YAML or JSON config file (:func:`load_untrusted`) into a dict."""
    data = load_untrusted(path)
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"config file '{path}' must hold a mapping at the top level")
    return data


def parse_override(text: str) -> tuple[list[str], Any]:
    """Split ``"a.b=value"`` into its key path and a YAML-parsed value."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key or any(not part for part in key.split(".")):
        raise ConfigError(f"--set expects KEY=VALUE (e.g. evaluator.workers=2), got '{text}'")
    value: Any = ""
    if raw.strip():
        try:
            value = untrusted.loads_yaml(
                raw, what=f"--set {key}", max_bytes=untrusted.MAX_VALUE_BYTES
            )
        except untrusted.UnparsableError:
            value = raw  # not YAML: the text itself (a string key's value)
        except untrusted.UntrustedInputError as error:
            raise ConfigError(str(error)) from None
    return key.split("."), value


def merge(base: dict[str, Any], update: Mapping[str, Any]) -> dict[str, Any]:
    """Recursively merge ``update`` into a copy of ``base`` (later values win)."""
    merged = dict(base)
    for key, value in update.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = merge(dict(merged[key]), value)
        else:
            merged[key] = value
    return merged


def nest(path: list[str], value: Any) -> dict[str, Any]:
    """``nest(["a", "b"], 1) == {"a": {"b": 1}}``."""
    out: Any = value
    for part in reversed(path):
        out = {part: out}
    return out
