"""Convergence of runs and one run's whole population, as pictures (behind ``hyper-train plot``).

* :func:`plot_convergence`: each run's best fitness so far (thin lines), their median (thick),
  an optional target line and reference curves (dashed), against generations or env steps (so
  evolution and PPO compare on equal budgets), like the paper's Fig. 3a/4a/6.
* :func:`plot_population`: one run's population fitness per generation, sorted best to worst,
  as a heatmap (Fig. 3b/4b); read from ``population.npz``.

matplotlib with the Agg backend: works without a display.
"""

from __future__ import annotations

import csv
import warnings
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hyper_trainers.core.limits import (  # noqa: E402
    MemoryLimitError,
    check_memory,
    format_bytes,
)
from hyper_trainers.runs.atomic import atomic_save_figure  # noqa: E402

X_AXES = {"generation": "generation", "env_steps": "env steps"}


class PlotError(Exception):
    """Bad input to plot, reported in one line with exit status 2."""


#: the columns every run's metrics.csv has, read as finite numbers
REQUIRED_COLUMNS = ("generation", "best_so_far", "env_steps")
#: bytes of Python rows per byte of CSV read (strings in a dict per row), for the memory check
ROW_BYTES_PER_BYTE = 16


def read_metrics(folder: Path, columns: Sequence[str] = ()) -> dict[str, np.ndarray]:
    """``metrics.csv`` as float columns; the required columns must be numbers in every row
    (``generation`` and ``env_steps`` finite), and so must ``columns`` where the file has them;
    other columns that are not are left out. A file
    too large for the memory budget, or that is not a run's CSV, raises PlotError naming it."""
    path = Path(folder) / "metrics.csv"
    try:
        size = path.stat().st_size
        check_memory(f"'{path}' ({format_bytes(size)}) read into rows", ROW_BYTES_PER_BYTE * size)
        with open(path, newline="", encoding="utf-8") as handle:
            rows = list(csv.DictReader(handle))
    except FileNotFoundError:
        raise PlotError(f"'{path}' does not exist (is this a hyper-train run folder?)") from None
    except MemoryLimitError as error:
        raise PlotError(str(error)) from None
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise PlotError(f"cannot read '{path}': {error}") from None
    if not rows:
        raise PlotError(f"'{path}' has no rows yet (no generation finished)")
    for key in REQUIRED_COLUMNS:
        if key not in rows[0]:
            raise PlotError(f"'{path}' has no '{key}' column (is this a hyper-train run?)")
    out: dict[str, np.ndarray] = {}
    for key in rows[0]:
        if key is None:
            continue
        try:
            out[key] = np.array([float(r[key]) for r in rows])
        except (TypeError, ValueError):
            if key in REQUIRED_COLUMNS or key in columns:
                line, value = next(
                    (i + 2, r[key]) for i, r in enumerate(rows) if not _is_float(r[key])
                )
                raise PlotError(
                    f"'{path}' line {line}: column '{key}' must be a number, got {value!r}"
                ) from None
    for key in ("generation", "env_steps"):
        if not np.all(np.isfinite(out[key])):
            raise PlotError(f"'{path}': column '{key}' must be finite")
    return out


def _is_float(value: Any) -> bool:
    try:
        float(value)
    except (TypeError, ValueError):
        return False
    return True


def _label(folder: Path) -> str:
    return Path(folder).resolve().name


def median_curve(xs: Sequence[np.ndarray], ys: Sequence[np.ndarray], steps: bool) -> Any:
    """The median over runs of their best-so-far curves, where at least half the runs have data.

    By generation the curves are aligned by index; by env steps each (a step function) is read
    at a common grid of env-step counts.
    """
    grid, values = _aligned(xs, ys, steps)
    with np.errstate(all="ignore"):
        return grid, np.nanmedian(values, axis=0)


def quantile_curves(
    xs: Sequence[np.ndarray], ys: Sequence[np.ndarray], steps: bool, qs: Sequence[float]
) -> tuple[np.ndarray, np.ndarray]:
    """The ``qs`` quantiles over runs of their curves, aligned as by :func:`median_curve`:
    (x, an array of one row per quantile)."""
    grid, values = _aligned(xs, ys, steps)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a column of NaN: no data there
        return grid, np.nanquantile(values, list(qs), axis=0)


def _aligned(
    xs: Sequence[np.ndarray], ys: Sequence[np.ndarray], steps: bool
) -> tuple[np.ndarray, np.ndarray]:
    """The runs' curves on a common x (NaN where a run has no data), at the x where at least
    half the runs have data."""
    if not steps:
        n = max(len(y) for y in ys)
        values = np.full((len(ys), n), np.nan)
        for i, y in enumerate(ys):
            values[i, : len(y)] = y
        grid = np.arange(n)
    else:
        grid = np.unique(np.concatenate(xs))
        values = np.full((len(ys), grid.size), np.nan)
        for i, (x, y) in enumerate(zip(xs, ys, strict=True)):
            idx = np.searchsorted(x, grid, side="right") - 1
            ok = (idx >= 0) & (grid <= x[-1])
            values[i, ok] = y[idx[ok]]
    keep = np.sum(~np.isnan(values), axis=0) * 2 >= len(ys)
    return grid[keep], values[:, keep]


#: colours of the reference curves, thick and dashed apart from the runs' thin lines, the black
#: median and the crimson target
REFERENCE_COLOURS = ("darkorange", "darkviolet", "teal", "saddlebrown")


def plot_convergence(
    folders: Sequence[Path],
    out: Path,
    x: str = "generation",
    target: float | None = None,
    labels: Sequence[str] | None = None,
    title: str | None = None,
    metric: str = "best_so_far",
    median: bool = True,
    references: Sequence[tuple[str, np.ndarray, np.ndarray]] = (),
) -> Path:
    """Best fitness so far (or another ``metric`` column) per run, their median and the target,
    saved as a PNG. ``references``: (label, x, y) curves drawn dashed over the runs, each in its
    own colour, for what the runs are measured against (random search at the same evaluations).
    """
    if x not in X_AXES:
        raise PlotError(f"--x must be one of {', '.join(X_AXES)}, got '{x}'")
    curves = [read_metrics(f, (metric,)) for f in folders]
    labels = list(labels) if labels else [_label(f) for f in folders]
    missing = [str(f) for f, c in zip(folders, curves, strict=True) if metric not in c]
    if missing:
        raise PlotError(f"--metric: no column '{metric}' in {missing[0]}/metrics.csv")
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    xs = [c[x] for c in curves]
    ys = [c[metric] for c in curves]
    many = len(curves) > 1
    drawstyle = "steps-post" if x == "env_steps" else "default"
    for xi, yi, label in zip(xs, ys, labels, strict=True):
        ax.plot(
            xi,
            yi,
            drawstyle=drawstyle,
            lw=0.9 if many and median else 1.6,
            alpha=0.45 if many and median else 0.9,
            label=None if len(curves) > 8 else label,
        )
    if many and median:
        mx, my = median_curve(xs, ys, steps=x == "env_steps")
        ax.plot(mx, my, color="black", lw=2.4, label=f"median of {len(curves)} runs")
    for i, (label, rx, ry) in enumerate(references):
        colour = REFERENCE_COLOURS[i % len(REFERENCE_COLOURS)]
        ax.plot(rx, ry, drawstyle=drawstyle, color=colour, ls="--", lw=2.0, label=label)
    if target is not None:
        ax.axhline(target, color="crimson", ls="--", lw=1.2, label=f"target {target:g}")
        low, high = ax.get_ylim()
        ax.set_ylim(low, max(high, target + 0.04 * (high - low)))
    ax.set_xlabel(X_AXES[x])
    ax.set_ylabel("best fitness so far" if metric == "best_so_far" else metric.replace("_", " "))
    ax.set_title(title or ("convergence" if many else f"convergence: {labels[0]}"))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    atomic_save_figure(fig, out)
    plt.close(fig)
    return Path(out)


def read_population(folder: Path) -> list[np.ndarray]:
    """Every generation's population fitness from ``population.npz``; a file that is not one
    (corrupt, a key missing, sizes that do not add up) raises PlotError naming it."""
    path = Path(folder) / "population.npz"
    try:
        with np.load(path, allow_pickle=False) as data:
            for key in ("fitness", "sizes"):
                if key not in data.files:
                    raise PlotError(f"'{path}' has no '{key}' array")
                shape, dtype = _npz_header(data, key)
                if len(shape) != 1 or dtype.kind not in "iuf":
                    raise PlotError(f"'{path}': '{key}' must be a 1-d array of numbers")
                check_memory(f"'{path}' array '{key}'", 2.0 * dtype.itemsize * shape[0])
            fitness, sizes = data["fitness"], data["sizes"]
    except FileNotFoundError:
        raise PlotError(
            f"'{path}' does not exist (PPO runs have no population; evolution runs write it)"
        ) from None
    except MemoryLimitError as error:
        raise PlotError(str(error)) from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as error:
        raise PlotError(f"cannot read '{path}': truncated or corrupt ({error})") from None
    if np.any(sizes < 0) or int(np.sum(sizes)) != fitness.size:
        raise PlotError(f"'{path}': the sizes do not add up to the fitness values")
    return np.split(fitness, np.cumsum(sizes)[:-1].astype(int)) if sizes.size else []


def _npz_header(data: Any, key: str) -> tuple[tuple[int, ...], np.dtype]:
    """An array's shape and dtype from its .npy header in the archive, without reading it."""
    with data.zip.open(f"{key}.npy") as member:
        version = np.lib.format.read_magic(member)
        reader = (
            np.lib.format.read_array_header_1_0
            if version == (1, 0)
            else np.lib.format.read_array_header_2_0
        )
        shape, _, dtype = reader(member)
    return shape, dtype


def plot_population(folder: Path, out: Path, title: str | None = None) -> Path:
    """A heatmap of the population per generation, each column sorted best (top) to worst."""
    populations = read_population(folder)
    if not populations:
        raise PlotError(f"'{Path(folder) / 'population.npz'}' holds no generation yet")
    height = max(len(p) for p in populations)
    image = np.full((height, len(populations)), np.nan)
    for g, p in enumerate(populations):
        p = np.where(np.isfinite(p), p, np.nan)
        image[: len(p), g] = -np.sort(-p)  # NaN (broken episodes) sort last
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    shown = ax.imshow(
        image,
        aspect="auto",
        origin="upper",
        interpolation="nearest",
        cmap="viridis",
        extent=(-0.5, len(populations) - 0.5, height + 0.5, 0.5),
    )
    fig.colorbar(shown, ax=ax, label="fitness")
    ax.set_xlabel("generation")
    ax.set_ylabel("evaluated individual, best first")
    ax.yaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
    ax.set_title(title or f"population: {_label(folder)}")
    fig.tight_layout()
    atomic_save_figure(fig, out)
    plt.close(fig)
    return Path(out)
