"""Atomic file writes: a temp file in the same folder, fsync, rename, then fsync the folder.

A crash or Ctrl-C leaves either the previous or the new version of a file, never half of one;
a failed write (a full disk, a missing folder) leaves the previous version and no temp file.
Run folders, checkpoints, studies and their pictures all write through here. A file gets the mode
``open()`` would give it (0666 less the umask: 0644 under the usual 022), not mkstemp's 0600.
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
import threading
from pathlib import Path
from typing import Any

_umask_lock = threading.Lock()


def current_umask() -> int:
    """The process's umask, read without changing it where the OS allows (Linux:
    ``/proc/self/status``); elsewhere by setting and restoring it under a lock."""
    try:
        with open("/proc/self/status", encoding="ascii", errors="replace") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    with _umask_lock:  # os.umask only sets; a thread creating a file meanwhile sees 022
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


def file_mode() -> int:
    """The mode ``open(path, "w")`` gives a new file: 0666 less the umask."""
    return 0o666 & ~current_umask()


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (temp file in the same folder, fsync, rename)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_bytes(path: Path, payload: bytes) -> None:
    """Write ``payload`` to ``path`` atomically (temp file in the same folder, fsync, rename)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            os.fchmod(handle.fileno(), file_mode())  # not mkstemp's 0600: the group may read
            handle.write(payload)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    try:  # make the rename itself durable
        dir_fd = os.open(path.parent, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dir_fd)
    except OSError:
        pass
    finally:
        os.close(dir_fd)


def atomic_write_json(path: Path, data: Any) -> None:
    atomic_write_text(path, json.dumps(data, indent=2, allow_nan=True) + "\n")


def remove_temp_files(folder: Path) -> None:
    """Delete the temp files a killed writer left behind (``.<name>.<random>.tmp``)."""
    for tmp in Path(folder).rglob(".*.tmp"):
        tmp.unlink(missing_ok=True)


def atomic_save_figure(fig: Any, path: Path, **savefig: Any) -> Path:
    """A matplotlib figure's ``savefig`` (format from the suffix, default png), atomically."""
    path = Path(path)
    buffer = io.BytesIO()
    savefig.setdefault("format", path.suffix.lstrip(".").lower() or "png")
    fig.savefig(buffer, **savefig)
    atomic_write_bytes(path, buffer.getvalue())
    return path


def atomic_write_csv(path: Path, rows: Any, columns: Any) -> Path:
    """Rows (dicts) under a header of ``columns`` as a CSV file, atomically."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(columns), lineterminator="\r\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(Path(path), buffer.getvalue())
    return Path(path)
