"""The memory budget that sizes are checked against before anything is allocated.

Each part that allocates in proportion to a config value estimates its own bytes next to its
code (:func:`hyper_trainers.core.substrate.substrate_bytes`,
:meth:`hyper_trainers.core.network.NetworkParams.nbytes_for`, CMA-ES's covariance) and hands the
estimate to :func:`check_memory`, so that a sensor grid of 2000 × 2000 or a population of 10⁹
fails in one line naming the value, the memory it would take and the limit, instead of in a
``MemoryError`` traceback (or after numpy has tried to allocate 74 GiB).

The budget is half the machine's physical memory (what is left for the envs, Python and the
rest of the system), or 4 GiB where the platform does not tell; less if the process may not
allocate that much: the address space left under its ``RLIMIT_AS`` (``ulimit -v``, ``prlimit
--as``; past it allocations fail, and C extensions that do not check them crash), or the memory
the system has available (``MemAvailable``).
"""

from __future__ import annotations

import os
import sys

#: the share of physical memory one run's checked allocations may take
MEMORY_FRACTION = 0.5
#: the budget where physical memory is unknown
FALLBACK_BUDGET = 4 * 2**30


class MemoryLimitError(ValueError):
    """A config value would need more memory than the budget; the message (one line) says how
    much. A ValueError like ``ConfigError``, so the CLI reports it the same way."""


def physical_memory() -> int | None:
    """Bytes of physical memory, or None where ``os.sysconf`` does not report them."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return None


def _proc_bytes(path: str, key: str) -> int | None:
    """The ``key:  <n> kB`` entry of a Linux /proc file in bytes, or None."""
    try:
        with open(path, encoding="ascii") as text:
            found = [line.split()[1] for line in text if line.startswith(key + ":")]
        return int(found[0]) * 1024 if found else None
    except (OSError, ValueError, IndexError):
        return None


def process_bounds() -> list[tuple[int, str]]:
    """What bounds this process's allocations beyond the machine: the address space left under
    ``RLIMIT_AS``, the memory available; each with its reason (empty where neither is known)."""
    bounds = []
    if sys.platform != "win32":
        import resource

        soft = resource.getrlimit(resource.RLIMIT_AS)[0]
        if soft != resource.RLIM_INFINITY:
            left = max(soft - (_proc_bytes("/proc/self/status", "VmSize") or 0), 0)
            why = f"what is left of the process's RLIMIT_AS of {format_bytes(soft)}"
            bounds.append((left, why))
    available = _proc_bytes("/proc/meminfo", "MemAvailable")
    if available:
        bounds.append((available, "the memory available"))
    return bounds


def memory_budget() -> tuple[int, str]:
    """The budget in bytes and how it was derived (for the error message)."""
    total = physical_memory()
    if not total:
        machine = FALLBACK_BUDGET, "the fallback when physical memory is unknown"
    else:
        machine = (
            int(total * MEMORY_FRACTION),
            f"half of the {format_bytes(total)} of physical memory",
        )
    return min([machine, *process_bounds()])


def format_bytes(nbytes: float) -> str:
    """``3.2e12`` → ``"2.9 TiB"``."""
    value = float(nbytes)
    for unit in ("bytes", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if value < 1024 or unit == "PiB":
            return f"{value:.0f} {unit}" if unit == "bytes" else f"{value:.1f} {unit}"
        value /= 1024
    raise AssertionError  # pragma: no cover


def check_memory(
    subject: str, nbytes: float, *, hint: str = "", budget: tuple[int, str] | None = None
) -> None:
    """Raise :class:`MemoryLimitError` if ``nbytes`` exceed the budget.

    Args:
        subject: what needs the memory, worded to continue with "would need …", e.g.
            ``"a substrate of 4 000 000 inputs and 9 neurons: its weights for a population of
            100"``.
        nbytes: the estimate (a float: products of config values may exceed any int64).
        hint: what to change instead, appended after a semicolon.
        budget: (bytes, how derived); default :func:`memory_budget`.
    """
    limit, why = budget or memory_budget()
    if nbytes > limit:
        advice = f"; {hint}" if hint else ""
        raise MemoryLimitError(
            f"{subject} would need {format_bytes(nbytes)} "
            f"(limit {format_bytes(limit)}, {why}){advice}"
        )


def count(n: int) -> str:
    """``4000000`` → ``"4 000 000"`` (thin groups, as in the messages)."""
    return f"{n:,}".replace(",", " ")
