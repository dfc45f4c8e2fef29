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
from pathlib import Path
from typing import Any

import numpy as np

from hyper_trainers.core import untrusted
from hyper_trainers.runs.atomic import atomic_write_bytes, atomic_write_json
from hyper_trainers.version import __version__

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
    np.savez(buffer, **{k: np.asarray(v) for k, v in arrays.items()})
    payload = buffer.getvalue()
    npz = _npz_name(int(data["generation"]))
    atomic_write_bytes(folder / npz, payload)
    atomic_write_json(
        folder / CHECKPOINT_JSON,
        {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "package": "vivae-hyper",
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
    npz = Path(folder) / str(meta.get("file", ""))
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
    return data, arrays
