"""What this process may still allocate: the budget that sizes are checked against before
anything of that size is built (a batch's arenas, a sensor grid's arrays).

Two things bound it: the address space left under the process's ``RLIMIT_AS`` (``ulimit -v``,
``prlimit --as``: past it every allocation fails, and chipmunk, which does not check its
``malloc``, dies with a segfault) and the memory the system has available (``MemAvailable``).
The budget is the smaller of the two; without either (another platform) there is none.
"""

from __future__ import annotations

import os

try:
    import resource
except ImportError:  # pragma: no cover - Windows
    resource = None  # type: ignore[assignment]


def _status_bytes(path: str, key: str) -> int | None:
    """A ``key:  <n> kB`` line of a /proc file, in bytes (None where there is none)."""
    try:
        with open(path, encoding="ascii") as lines:
            for line in lines:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def address_space_left() -> tuple[int, int] | None:
    """(bytes of address space left under ``RLIMIT_AS``, the limit), or None without a limit."""
    if resource is None:  # pragma: no cover - Windows
        return None
    soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    if soft == resource.RLIM_INFINITY:
        return None
    used = _status_bytes("/proc/self/status", "VmSize") or 0
    return max(soft - used, 0), soft


def gib(nbytes: float) -> str:
    """Bytes as GiB with one decimal, for messages."""
    return f"{nbytes / 2**30:.1f} GiB"


def memory_budget() -> tuple[int, str] | None:
    """(bytes this process may still allocate, why), or None where nothing bounds it."""
    bounds = []
    left = address_space_left()
    if left is not None:
        bounds.append(
            (left[0], f"{gib(left[0])} left under the process's RLIMIT_AS of {gib(left[1])}")
        )
    available = _status_bytes("/proc/meminfo", "MemAvailable")
    if available is None and hasattr(os, "sysconf"):
        try:
            available = int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_AVPHYS_PAGES"))
        except (ValueError, OSError):
            available = None
    if available:
        bounds.append((available, f"{gib(available)} of memory available"))
    return min(bounds) if bounds else None


def check_memory(subject: str, nbytes: float, hint: str) -> None:
    """A one-line ValueError if ``nbytes`` exceed :func:`memory_budget`: ``subject`` is worded to
    continue with "would need …", ``hint`` says what to change."""
    budget = memory_budget()
    if budget is not None and nbytes > budget[0]:
        raise ValueError(
            f"{subject} would need about {gib(nbytes)}, more than this process may allocate "
            f"({budget[1]}); {hint}"
        )
