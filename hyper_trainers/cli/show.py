"""``hyper-train show DIR``: pictures of a run's best genotype and of the network it encodes
(:func:`hyper_trainers.runs.show.show_run`)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from hyper_trainers.cli.parser import Parser, UsageError, fail
from hyper_trainers.runs.replay import ReplayError
from hyper_trainers.runs.show import show_run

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
    parser.add_argument("--generation", type=int, metavar="G", help="generation G's best instead")
    return parser


def main(argv: Sequence[str]) -> int:
    try:
        args = build_parser().parse_args(list(argv))
        lines = show_run(Path(args.folder), Path(args.out) if args.out else None, args.generation)
    except (ReplayError, UsageError, KeyError) as error:
        return fail(str(error), 2)
    for line in lines:
        print(line)
    return 0
