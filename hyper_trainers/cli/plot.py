"""``hyper-train plot DIR…``: runs' convergence, or one run's population, as PNG/PDF/SVG."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from hyper_trainers.cli.parser import Parser, UsageError, fail
from hyper_trainers.core import untrusted
from hyper_trainers.runs.plots import X_AXES, PlotError, plot_convergence, plot_population

PROG = "hyper-train plot"


def target_of(folder: Path) -> float | None:
    """The target the run was trained to, for the plot's target line (None if it had none)."""
    try:
        saved = untrusted.load_path(Path(folder) / "config.json")
        return saved["config"].get("target")
    except (OSError, ValueError, KeyError, AttributeError):
        return None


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
        "--target", type=float, metavar="F", help="draw a target line (default: the run's)"
    )
    parser.add_argument(
        "--population", action="store_true", help="one run's population heatmap instead"
    )
    parser.add_argument("--labels", nargs="+", metavar="NAME", help="legend names, one per DIR")
    parser.add_argument(
        "--metric",
        default="best_so_far",
        metavar="COLUMN",
        help="the metrics.csv column to draw (best_so_far; e.g. mean_fitness)",
    )
    parser.add_argument(
        "--no-median", action="store_true", help="no median line (runs of different kinds)"
    )
    parser.add_argument("--title", help="the figure's title")
    return parser


def main(argv: Sequence[str]) -> int:
    try:
        args = build_parser().parse_args(list(argv))
        folders = [Path(f) for f in args.folders]
        if args.labels and len(args.labels) != len(folders):
            raise PlotError(f"--labels: {len(args.labels)} names for {len(folders)} folders")
        if args.out and Path(args.out).suffix.lower() not in (".png", ".pdf", ".svg"):
            raise PlotError(f"--out must end in .png, .pdf or .svg, got '{args.out}'")
        if args.population:
            if len(folders) != 1:
                raise PlotError("--population draws one run; give one DIR")
            out = Path(args.out) if args.out else folders[0] / "population.png"
            path = plot_population(folders[0], out, args.title)
        else:
            default = folders[0] / "convergence.png" if len(folders) == 1 else "convergence.png"
            out = Path(args.out) if args.out else Path(default)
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
