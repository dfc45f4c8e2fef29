"""``hyper-train show DIR``: pictures of a run's best genotype and of the network it encodes
(:func:`hyper_trainers.evolution.show.show_run`)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from hyper_trainers.cli.parser import Parser, UsageError, check_output, fail, integer
from hyper_trainers.evolution.show import show_run
from hyper_trainers.runs.saved import RunFolderError, run_config

PROG = "hyper-train show"


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog=PROG,
        description="Draw a run's best genotype (HyperGP formulas, HyperNEAT CPPN) and network.",
    )
    parser.add_argument("folder", metavar="DIR", help="a hyper-train run folder")
    parser.add_argument(
        "--out",
        metavar="FILE.png",
        help="the network picture (default DIR/network.png); the genotype's picture goes "
        "beside it as FILE-formulas.png or FILE-cppn.png",
    )
    parser.add_argument(
        "--generation",
        type=integer(0, 2**31 - 1),
        metavar="G",
        help="generation G's best instead",
    )
    return parser


def main(argv: Sequence[str]) -> int:
    try:
        args = build_parser().parse_args(list(argv))
        folder = Path(args.folder)
        out = Path(args.out) if args.out else folder / "network.png"
        run_config(folder)  # a run folder, before its pictures' folder is looked at
        check_output(out)
        lines = show_run(folder, out, args.generation)
    except (RunFolderError, UsageError) as error:
        return fail(str(error), 2)
    except OSError as error:  # the folder went away while drawing
        return fail(f"cannot write the picture: {error}", 1)
    for line in lines:
        print(line)
    return 0
