"""Reading a run folder back: every file and field is untrusted, checked as it is read.

The one reader of what :mod:`hyper_trainers.runs.folder` writes; replay, show, resume, the
study's report and transfer, and the PPO baseline read run folders through it. A field that is
missing or not what a run writes fails naming the file and the field.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from hyper_trainers.core import untrusted
from hyper_trainers.version import PACKAGE


class RunFolderError(Exception):
    """A run folder's file that is missing or not what a run writes; the message names it."""


class ReplayError(RunFolderError):
    """Bad input to replay (or show), reported in one line with exit status 2."""


#: a field's value when the field is absent
MISSING: Any = object()


def _shown(value: Any) -> str:
    """A value for an error message, cut short (a field may hold a megabyte)."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def bad_field(path: Path, key: str, expected: str, value: Any) -> RunFolderError:
    """The error for a run folder's JSON field that is missing or not what the run writes."""
    if value is MISSING:
        return RunFolderError(f"'{path}': no field '{key}' (is this a hyper-train run folder?)")
    return RunFolderError(f"'{path}': field '{key}' must be {expected}, got {_shown(value)}")


def is_integer(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def count_field(data: dict[str, Any], path: Path, key: str, default: Any = MISSING) -> int:
    """A non-negative integer field (a generation, an index)."""
    value = data.get(key, default)
    if not is_integer(value) or value < 0:
        raise bad_field(path, key, "a non-negative integer", value)
    return int(value)


def fitness_field(data: dict[str, Any], path: Path) -> float | None:
    """The logged fitness: a number, or null (None; also for NaN and infinity)."""
    value = data.get("fitness", MISSING)
    if value is not None and not is_number(value):
        raise bad_field(path, "fitness", "a number or null", value)
    return None if value is None or not np.isfinite(value) else float(value)


def read_json(path: Path) -> dict[str, Any]:
    try:
        data = untrusted.load_path(path)
    except FileNotFoundError:
        raise RunFolderError(
            f"'{path}' does not exist (is this a hyper-train run folder?)"
        ) from None
    except (OSError, untrusted.UntrustedInputError) as error:
        raise RunFolderError(f"cannot read '{path}': {error}") from None
    if not isinstance(data, dict):
        raise RunFolderError(f"'{path}' does not hold a JSON object")
    return data


def read_config(path: Path) -> dict[str, Any]:
    """A run's ``config.json``: a JSON object of this package holding a ``config`` object."""
    saved = read_json(path)
    if saved.get("package") != PACKAGE or not isinstance(saved.get("config"), dict):
        raise RunFolderError(f"'{path}' is not a hyper-train run's config")
    return saved


def run_config(folder: Path) -> dict[str, Any]:
    """The resolved config of a run (``config.json``'s ``config``), with the fields every
    read-side tool looks at before the config is rebuilt checked: ``algorithm.name`` and
    ``env.id`` (strings), ``env`` and ``algorithm`` (objects)."""
    path = Path(folder) / "config.json"
    config = read_config(path)["config"]
    for section, key in (("algorithm", "name"), ("env", "id")):
        part = config.get(section, MISSING)
        if not isinstance(part, dict):
            raise bad_field(path, f"config.{section}", "an object", part)
        if not isinstance(part.get(key), str):
            raise bad_field(path, f"config.{section}.{key}", "a string", part.get(key, MISSING))
    return config
