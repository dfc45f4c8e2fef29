"""An exclusive claim on a run or study folder, held for the life of the process that writes it.

Two ``hyper-train`` processes pointed at one folder would otherwise both write it and mix their
files. :func:`claim_folder` creates the folder if needed and takes an ``fcntl.flock`` on
``.hyper-train.lock`` inside it, without waiting: a second claim is refused at once with
:class:`FolderBusy`, naming the folder and the holder's PID (or saying the holder is this very
process), and touches nothing of the first.
The kernel drops a flock when its process dies (even by SIGKILL), so a crashed run never leaves
a stale claim; a clean release deletes the lock file again. Linux and macOS (``fcntl``); where
``fcntl`` is missing (Windows) folders are not claimed.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

#: the lock file inside a claimed folder (not part of the run: ``occupied`` ignores it)
LOCK_NAME = ".hyper-train.lock"


class FolderError(Exception):
    """A folder that cannot be claimed (a file, an unwritable parent); the message names it."""


class FolderBusy(FolderError):
    """The folder is claimed by another live process."""


class FolderClaim:
    """A held claim; :meth:`release` (or leaving the ``with`` block) gives it up."""

    def __init__(self, folder: Path, fd: int | None, created: bool) -> None:
        self.folder = folder
        self.created = created  #: the claim made the folder (release removes it if still empty)
        self._fd = fd

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        """Delete the lock file, drop the lock, and remove the folder if this claim created it
        and nothing else was written into it (a run refused before it started)."""
        if self._fd is None:
            return
        with contextlib.suppress(OSError):
            (self.folder / LOCK_NAME).unlink()  # before unlocking: see claim_folder's retry
        os.close(self._fd)
        self._fd = None
        if self.created:
            with contextlib.suppress(OSError):  # not empty: a run's files stay
                self.folder.rmdir()

    def __enter__(self) -> FolderClaim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def _in_use(what: str, folder: Path, lock: Path) -> str:
    """Why a claim is refused: the holder's PID from the lock file; when that is this process,
    it holds the folder itself (a run another thread trains, or one opened and not closed)."""
    try:
        pid = lock.read_text(encoding="ascii").strip()
    except (OSError, UnicodeDecodeError):
        pid = ""
    if pid == str(os.getpid()):
        return (
            f"{what} '{folder}' is in use by this process (PID {pid}: a run in another thread, "
            "or one opened and not closed yet); close that run or choose another folder"
        )
    holder = f"PID {pid}" if pid.isdigit() else "PID unknown"
    return (
        f"{what} '{folder}' is in use by another hyper-train process ({holder}); "
        "wait for it to end or choose another folder"
    )


def claim_folder(folder: Path, what: str = "run folder", create: bool = True) -> FolderClaim:
    """Claim ``folder`` (made with its parents if ``create``) for this process.

    Raises:
        FolderBusy: another live process holds it.
        FolderError: it is a file, or it cannot be made or written (the OS's reason).
        FileNotFoundError: it does not exist and ``create`` is False.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise FolderError(f"{what} '{folder}' is a file, not a folder; choose another")
    if fcntl is None:  # pragma: no cover - Windows: no claim
        return FolderClaim(folder, None, False)
    lock = folder / LOCK_NAME
    for _ in range(20):  # retried only when a holder released (and deleted) the file meanwhile
        created = False
        if create and not folder.is_dir():
            try:
                folder.mkdir(parents=True)
                created = True
            except FileExistsError:
                if not folder.is_dir():
                    raise FolderError(
                        f"{what} '{folder}' is a file, not a folder; choose another"
                    ) from None
            except OSError as error:
                raise FolderError(f"cannot create {what} '{folder}': {error.strerror}") from None
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        except FileNotFoundError:
            if not create:
                raise
            continue  # the folder was removed between mkdir and open
        except OSError as error:
            raise FolderError(f"cannot write in {what} '{folder}': {error.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise FolderBusy(_in_use(what, folder, lock)) from None
        except OSError as error:  # a file system without locks
            os.close(fd)
            raise FolderError(f"cannot lock {what} '{folder}': {error.strerror}") from None
        try:  # the file we locked may have been deleted by a holder releasing it: then retry
            same = os.path.samestat(os.fstat(fd), os.stat(lock))
        except FileNotFoundError:
            same = False
        if not same:
            os.close(fd)
            continue
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode("ascii"))
        return FolderClaim(folder, fd, created)
    raise FolderError(f"cannot claim {what} '{folder}': its lock file keeps changing")
