"""``hyper-train``: train a controller on any Gymnasium env from the command line.

``hyper-train [flags]`` trains (:mod:`hyper_trainers.cli.train`, which parses the flags into a
run config for :func:`hyper_trainers.train`). The subcommands look at finished or running runs
(``replay``, ``plot``, ``show``) or run many of them (``study``); each is a module of this
package with a ``main(argv) -> int``, imported only when used, so that training never pays for
matplotlib.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

#: subcommand → module of this package with ``main(argv) -> int``
SUBCOMMANDS = {"replay": "replay", "plot": "plot", "show": "show", "study": "study"}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 done, 1 failed while training, 2 bad input)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    name = SUBCOMMANDS.get(argv[0]) if argv else None
    module = importlib.import_module(f"hyper_trainers.cli.{name or 'train'}")
    return module.main(argv[1:] if name else argv)


__all__ = ["SUBCOMMANDS", "main"]
