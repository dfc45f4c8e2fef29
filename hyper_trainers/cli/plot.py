"""``hyper-train plot DIR…``: runs' convergence, or one run's population, as PNG/PDF/SVG."""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path

from hyper_trainers.cli.parser import Parser, UsageError, check_output, fail, number, text
from hyper_trainers.core import untrusted
from hyper_trainers.runs.plots import X_AXES, PlotError, plot_convergence, plot_population

PROG = "hyper-train plot"
#: the largest |--target| (beyond it matplotlib's axis limits overflow)
MAX_TARGET = 1e300
#: the longest --title and --labels name (characters)
MAX_TITLE = 1000


def target_of(folder: Path) -> float | None:
    """The target the run was trained to, for the plot's target line (None if it had none, or
    if the folder has no readable ``config.json``: plot needs only ``metrics.csv``); a target
    that is not a finite number is refused naming the file."""
    path = Path(folder) / "config.json"
    try:
        saved = untrusted.load_path(path)
        target = saved["config"].get("target")
    except (OSError, ValueError, KeyError, AttributeError, TypeError):
        return None
    if target is not None and not (
        isinstance(target, (int, float)) and not isinstance(target, bool) and math.isfinite(target)
    ):
        raise PlotError(f"'{path}': field 'config.target' must be a finite number, got {target!r}")
    return target


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog=PROG, description="Plot runs' convergence or a run's population.")
    parser.add_argument("folders", nargs="+", metavar="DIR", help="hyper-train run folders")
    parser.add_argument(
        "--out",
        metavar="FILE.png",
        help="where to save (default: DIR/convergence.png or DIR/population.png for one run, "
        "convergence.png for several)",
    )
    parser.add_argument(
        "--x", choices=list(X_AXES), default="generation", help="x-axis (generation)"
    )
    parser.add_argument(
        "--target",
        type=number(-MAX_TARGET, MAX_TARGET),
        metavar="F",
        help="draw a target line (default: the run's)",
    )
    parser.add_argument(
        "--population", action="store_true", help="one run's population heatmap instead"
    )
    parser.add_argument(
        "--labels",
        nargs="+",
        type=text(MAX_TITLE),
        metavar="NAME",
        help="legend names, one per DIR",
    )
    parser.add_argument(
        "--metric",
        default="best_so_far",
        metavar="COLUMN",
        help="the metrics.csv column to draw (best_so_far; e.g. mean_fitness)",
    )
    parser.add_argument(
        "--no-median", action="store_true", help="no median line (runs of different kinds)"
    )
    parser.add_argument("--title", type=text(MAX_TITLE), help="the figure's title")
    return parser


def main(argv: Sequence[str]) -> int:
    try:
        args = build_parser().parse_args(list(argv))
        folders = [Path(f) for f in args.folders]
        if args.labels and len(args.labels) != len(folders):
            raise PlotError(f"--labels: {len(args.labels)} names for {len(folders)} folders")
        if args.out and Path(args.out).suffix.lower() not in (".png", ".pdf", ".svg"):
            raise PlotError(f"--out must end in .png, .pdf or .svg, got '{args.out}'")
        if args.population and len(folders) != 1:
            raise PlotError("--population draws one run; give one DIR")
        wanted = "population.npz" if args.population else "metrics.csv"
        for folder in folders:  # run folders, before the picture's folder is looked at
            if not (folder / wanted).is_file():
                raise PlotError(
                    f"'{folder / wanted}' does not exist (is this a hyper-train run folder?"
                    + (" PPO runs have no population)" if args.population else ")")
                )
        if args.population:
            out = Path(args.out) if args.out else folders[0] / "population.png"
            check_output(out)
            path = plot_population(folders[0], out, args.title)
        else:
            default = folders[0] / "convergence.png" if len(folders) == 1 else "convergence.png"
            out = Path(args.out) if args.out else Path(default)
            check_output(out)
            target = args.target if args.target is not None else target_of(folders[0])
            path = plot_convergence(
                folders,
                out,
                args.x,
                target,
                args.labels,
                args.title,
                args.metric,
                not args.no_median,
            )
    except (PlotError, UsageError) as error:
        return fail(str(error), 2)
    except OSError as error:
        return fail(f"cannot write the plot: {error}", 2)
    print(f"plot {path}")
    return 0
