"""What every ``hyper-train`` subcommand shares: the parser that turns argparse's exit into an
exception, the usage error, and the one-line failure report on stderr."""

from __future__ import annotations

import argparse
import sys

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
