"""Checkpoints: a run's whole state between two generations, as JSON plus ``.npz``.

A checkpoint is two files in the run folder:

* ``checkpoint-<generation>.npz``: the named arrays (population fitness, the algorithm's arrays),
  loadable with ``numpy.load(..., allow_pickle=False)``;
* ``checkpoint.json``: the format name and version, the package version, the seed, the next
  generation, the counters, every metrics row so far, the algorithm's JSON state (RNG states
  included) and the name and SHA-256 of its ``.npz``.

Both are written atomically (temp file, fsync, rename) and in that order, and the previous
``.npz`` is only deleted after the new ``checkpoint.json`` is in place. So whenever the process
dies, even by SIGKILL in the middle of a write, ``checkpoint.json`` names a complete ``.npz`` it
matches: the run resumes from the last finished checkpoint. Nothing is ever unpickled.
"""

from __future__ import annotations

import hashlib
import io
import math
from pathlib import Path
from typing import Any

import numpy as np

from hyper_trainers.core import untrusted
from hyper_trainers.core.trainer import METRIC_COLUMNS
from hyper_trainers.runs.atomic import atomic_write_bytes, atomic_write_json
from hyper_trainers.version import PACKAGE, __version__

FORMAT = "vivae-hyper-checkpoint"
FORMAT_VERSION = 1
CHECKPOINT_JSON = "checkpoint.json"


class CheckpointError(Exception):
    """A checkpoint that cannot be used; the message names the file and the problem."""


def _npz_name(generation: int) -> str:
    return f"checkpoint-{generation:06d}.npz"


def write_checkpoint(folder: Path, data: dict[str, Any], arrays: dict[str, np.ndarray]) -> Path:
    """Write ``data`` (JSON-able, with a ``generation``) and ``arrays`` as the folder's checkpoint.

    Returns the path of ``checkpoint.json``.
    """
    folder = Path(folder)
    buffer = io.BytesIO()
    named: dict[str, Any] = {k: np.asarray(v) for k, v in arrays.items()}  # not savez's flags
    np.savez(buffer, **named)
    payload = buffer.getvalue()
    npz = _npz_name(int(data["generation"]))
    atomic_write_bytes(folder / npz, payload)
    atomic_write_json(
        folder / CHECKPOINT_JSON,
        {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "package": PACKAGE,
            "version": __version__,
            **data,
            "arrays": {
                "file": npz,
                "sha256": hashlib.sha256(payload).hexdigest(),
                "keys": sorted(arrays),
            },
        },
    )
    for old in folder.glob("checkpoint-*.npz"):
        if old.name != npz:
            old.unlink(missing_ok=True)
    return folder / CHECKPOINT_JSON


def has_checkpoint(folder: Path) -> bool:
    return (Path(folder) / CHECKPOINT_JSON).exists()


def read_checkpoint(folder: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Load and verify the folder's checkpoint.

    Raises:
        CheckpointError: missing, truncated or corrupt files, a foreign file, a newer format, or
            arrays that do not match their checksum.
    """
    path = Path(folder) / CHECKPOINT_JSON
    try:
        text = untrusted.read_text(path, max_bytes=untrusted.MAX_CHECKPOINT_BYTES)
    except FileNotFoundError:
        raise CheckpointError(
            f"{path}: no checkpoint (the run stopped before one was written)"
        ) from None
    except (OSError, untrusted.UntrustedInputError) as error:
        raise CheckpointError(f"{path}: unreadable: {error}") from None
    try:
        data = untrusted.loads_json(text, what=str(path), max_bytes=untrusted.MAX_CHECKPOINT_BYTES)
    except untrusted.UntrustedInputError as error:
        raise CheckpointError(f"{path}: truncated or corrupt JSON ({error})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a vivae-hyper checkpoint (no format '{FORMAT}')")
    version = data.get("format_version")
    if not isinstance(version, int) or isinstance(version, bool):
        raise CheckpointError(f"{path}: format_version missing or not an integer")
    if version > FORMAT_VERSION:
        raise CheckpointError(
            f"{path}: checkpoint format {version} is newer than this vivae-hyper "
            f"({data.get('version', '?')} wrote it; {__version__} reads up to {FORMAT_VERSION})"
        )
    meta = data.get("arrays")
    required = ("generation", "seed", "records", "algorithm", "evaluations", "env_steps")
    missing = [k for k in required if k not in data]
    if not isinstance(meta, dict) or missing:
        raise CheckpointError(f"{path}: incomplete checkpoint (missing {missing or ['arrays']})")
    check_fields(data, path)
    if meta.get("file") != _npz_name(data["generation"]):  # a bare name: never another path
        raise _bad(
            path, "arrays.file", f"must be {_npz_name(data['generation'])!r}", meta.get("file")
        )
    npz = Path(folder) / meta["file"]
    try:
        payload = npz.read_bytes()
    except OSError as error:
        raise CheckpointError(f"{npz}: cannot read the checkpoint's arrays: {error}") from None
    if hashlib.sha256(payload).hexdigest() != meta.get("sha256"):
        raise CheckpointError(f"{npz}: truncated or corrupt (checksum does not match {path.name})")
    try:
        with np.load(io.BytesIO(payload), allow_pickle=False) as loaded:
            arrays = {k: loaded[k] for k in loaded.files}
    except Exception as error:  # a valid checksum of a non-npz file: still refuse it
        raise CheckpointError(f"{npz}: not a valid .npz: {error}") from None
    check_arrays(arrays, data, meta, npz)
    return data, arrays


def _bad(path: Path, field: str, expected: str, value: Any) -> CheckpointError:
    shown = repr(value)
    shown = shown if len(shown) <= 60 else shown[:57] + "..."
    return CheckpointError(f"{path}: field '{field}' {expected}, got {shown}")


def _count(data: dict[str, Any], key: str, path: Path, field: str | None = None) -> int:
    """An integer >= 0 (not a bool)."""
    value = data.get(key)
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise _bad(path, field or key, "must be an integer >= 0", value)
    return value


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def check_fields(data: dict[str, Any], path: Path) -> None:
    """Type- and range-check the checkpoint's own fields (the algorithm's state is checked as
    it is restored): a hand-edited or foreign value is refused naming its field."""
    generation = _count(data, "generation", path)
    _count(data, "seed", path)
    evaluations = _count(data, "evaluations", path)
    env_steps = _count(data, "env_steps", path)
    wall = data.get("wall_time_s", 0.0)
    if not _is_number(wall) or not math.isfinite(wall) or wall < 0:
        raise _bad(path, "wall_time_s", "must be a number of seconds >= 0", wall)
    if data.get("run") is not None and not isinstance(data["run"], str):
        raise _bad(path, "run", "must be a string", data["run"])
    records = data["records"]
    if not isinstance(records, list) or len(records) != generation:
        raise _bad(
            path, "records", f"must be a list of {generation} rows (one a generation)", records
        )
    columns = None
    integer = {"generation", "evaluations", "env_steps"}
    for i, row in enumerate(records):
        where = f"records[{i}]"
        if not isinstance(row, dict):
            raise _bad(path, where, "must be a mapping", row)
        if columns is None:
            columns = set(row)
            missing = [c for c in METRIC_COLUMNS if c not in columns]
            if missing:
                raise _bad(path, f"{where}.{missing[0]}", "is missing", None)
        elif set(row) != columns:
            raise _bad(path, where, "must have the columns of records[0]", sorted(row))
        for key, value in row.items():
            if key in integer:
                _count(row, key, path, f"{where}.{key}")
            elif not _is_number(value) or (key == "wall_time_s" and not math.isfinite(value)):
                raise _bad(path, f"{where}.{key}", "must be a number", value)
        if row["generation"] != i:
            raise _bad(path, f"{where}.generation", f"must be {i}", row["generation"])
    if records and (records[-1]["evaluations"], records[-1]["env_steps"]) != (
        evaluations,
        env_steps,
    ):
        raise _bad(path, "evaluations", "must equal the last record's", evaluations)
    state = data["algorithm"]
    if not isinstance(state, dict):
        raise _bad(path, "algorithm", "must be a mapping", state)
    if state.get("generation") != generation:
        raise _bad(path, "algorithm.generation", f"must be {generation}", state.get("generation"))
    best = state.get("best")
    if best is not None:
        if not isinstance(best, dict) or "genotype" not in best:
            raise _bad(path, "algorithm.best", "must be null or a mapping with a genotype", best)
        if not _is_number(best.get("fitness")):
            raise _bad(path, "algorithm.best.fitness", "must be a number", best.get("fitness"))
        best_generation = _count(best, "generation", path, "algorithm.best.generation")
        if best_generation >= max(generation, 1):
            raise _bad(
                path, "algorithm.best.generation", f"must be < {generation}", best_generation
            )
        _count(best, "index", path, "algorithm.best.index")
    if not isinstance(state.get("algorithm"), dict):
        raise _bad(path, "algorithm.algorithm", "must be a mapping", state.get("algorithm"))


def check_arrays(
    arrays: dict[str, np.ndarray], data: dict[str, Any], meta: dict[str, Any], npz: Path
) -> None:
    """The ``.npz``'s arrays: the keys ``checkpoint.json`` lists, numeric, and the population
    arrays' shapes consistent with the records."""
    if sorted(arrays) != meta.get("keys"):
        raise CheckpointError(
            f"{npz}: holds {sorted(arrays)}, checkpoint.json lists {meta.get('keys')}"
        )
    for key, array in arrays.items():
        if array.dtype.kind not in "biuf":
            raise CheckpointError(f"{npz}: array '{key}' must be numeric, got dtype {array.dtype}")
    sizes, fitness = arrays.get("population/sizes"), arrays.get("population/fitness")
    if sizes is None or fitness is None:
        raise CheckpointError(f"{npz}: population/sizes or population/fitness missing")
    generation = data["generation"]
    if sizes.dtype.kind not in "iu" or sizes.shape != (generation,) or (sizes < 0).any():
        raise CheckpointError(
            f"{npz}: array 'population/sizes' must be {generation} integers >= 0, "
            f"got shape {sizes.shape} of {sizes.dtype}"
        )
    if fitness.ndim != 1 or fitness.size != int(sizes.sum()):
        raise CheckpointError(
            f"{npz}: array 'population/fitness' must hold {int(sizes.sum())} values (the sum of "
            f"population/sizes), got shape {fitness.shape}"
        )
