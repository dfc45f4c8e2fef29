"""What every ``hyper-train`` subcommand shares: the parser that turns argparse's exit into an
exception, the usage error, the one-line failure report on stderr, bounded number types for
flags, and the one check of an output file's path (before any work is done)."""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path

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


def integers(low: int, high: int, most: int) -> Callable[[str], tuple[int, ...]]:
    """An argparse ``type`` for a comma-separated list of at most ``most`` integers, each in
    [low, high] (``--starts 1,2,3``)."""
    each = integer(low, high)

    def parse(text: str) -> tuple[int, ...]:
        parts = text.split(",")
        if len(parts) > most:
            raise argparse.ArgumentTypeError(
                f"{count(len(parts))} values, above the limit of {count(most)}"
            )
        return tuple(each(part.strip()) for part in parts)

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
