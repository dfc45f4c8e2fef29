"""What every ``hyper-train`` subcommand shares: the parser that turns argparse's exit into an
exception, the usage error, the one-line failure report on stderr, bounded number types for
flags, and the one check of an output file's path (before any work is done)."""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from hyper_trainers.core.limits import count

PROG = "hyper-train"


class UsageError(Exception):
    """Bad command-line input; reported in one line with exit status 2."""


class Parser(argparse.ArgumentParser):
    """An ArgumentParser that raises :class:`UsageError` instead of exiting, so that every bad
    input goes through :func:`fail`."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(message)


def fail(message: str, status: int) -> int:
    """Print the message's first line as ``hyper-train: error: ...``; return ``status``."""
    first = str(message).strip().splitlines()[0] if str(message).strip() else "failed"
    print(f"{PROG}: error: {first}", file=sys.stderr)
    return status


class Terminated(KeyboardInterrupt):
    """SIGTERM (a cluster scheduler, ``docker stop``), raised where the process is, as Ctrl-C
    raises KeyboardInterrupt: every ``except KeyboardInterrupt`` stops cleanly on it too."""


#: exit statuses of a run stopped by SIGINT (Ctrl-C) and by SIGTERM: 128 + the signal number
INTERRUPTED = 128 + signal.SIGINT
TERMINATED = 128 + signal.SIGTERM


def interrupted_status(interrupt: BaseException) -> int:
    """130 for Ctrl-C, 143 for SIGTERM."""
    return TERMINATED if isinstance(interrupt, Terminated) else INTERRUPTED


def interrupted_by(interrupt: BaseException) -> str:
    return "terminated (SIGTERM)" if isinstance(interrupt, Terminated) else "interrupted"


@contextlib.contextmanager
def sigterm_interrupts(forward: Callable[[], None] | None = None) -> Iterator[None]:
    """Within the block, SIGTERM raises :class:`Terminated` (once; later ones are ignored while
    the process cleans up, a scheduler's SIGKILL still ends it). ``forward`` is called first
    (a study passes SIGTERM on to its worker processes). Nothing changes outside the main
    thread or where SIGTERM already has a handler (a Ray worker's)."""
    if (
        threading.current_thread() is not threading.main_thread()
        or signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL
    ):
        yield
        return
    raised = False

    def handler(signum: int, frame: Any) -> None:
        nonlocal raised
        if raised:
            return
        raised = True
        if forward is not None:
            forward()
        raise Terminated()

    signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def integer(low: int, high: int) -> Callable[[str], int]:
    """An argparse ``type`` for an integer in [low, high]: a flag that sizes work or memory
    is refused at parse time (``argument --episodes: 1000000000 is above the limit of …``)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got '{text}'") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be at least {low}, got {value}")
        if value > high:
            raise argparse.ArgumentTypeError(f"{value} is above the limit of {count(high)}")
        return value

    return parse


def number(low: float, high: float, *, open_low: bool = False) -> Callable[[str], float]:
    """An argparse ``type`` for a finite float in [low, high] (``(low, high]`` if ``open_low``);
    NaN and ±infinity are refused as the typed config refuses them."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got '{text}'") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"expected a finite number, got {text}")
        if value < low or (open_low and value == low) or value > high:
            bracket = "(" if open_low else "["
            raise argparse.ArgumentTypeError(f"must be in {bracket}{low:g}, {high:g}], got {text}")
        return value

    return parse


def text(most: int) -> Callable[[str], str]:
    """An argparse ``type`` for a string of at most ``most`` characters (a title, a label)."""

    def parse(value: str) -> str:
        if len(value) > most:
            raise argparse.ArgumentTypeError(
                f"{count(len(value))} characters, above the limit of {count(most)}"
            )
        return value

    return parse


def check_output(path: Path) -> None:
    """Refuse an output file that cannot be written (its folder missing or read-only, or the
    path a folder), before any work is done. The one check ``replay --video``, ``show --out``
    and ``plot --out`` (and their defaults) share."""
    path = Path(path)
    parent = path.parent
    if path.is_dir():
        raise UsageError(f"cannot write '{path}': it is a folder")
    if not parent.is_dir():
        raise UsageError(f"cannot write '{path}': folder '{parent}' does not exist")
    if not os.access(parent, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise UsageError(f"cannot write '{path}': permission denied")
