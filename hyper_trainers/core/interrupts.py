"""Ctrl-C and SIGTERM alike: a run stopped by either stops cleanly (its checkpoint intact) and
says which it was, in the CLI, in a study's worker processes and from Python."""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable, Iterator
from typing import Any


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
