"""The study's figures, each a PNG in the report's ``figures/``: convergence per setting (the
paper's Fig. 3a, 4a, 6), with the median of a compared random setting at the same evaluations;
every setting by env steps; each compared pair; population heatmaps (Fig. 3b, 4b); the best
controller's path on the track (Fig. 1b); and the resolution plot.

Each takes the numbers the report has read and writes one picture; what the page says about
them is :mod:`hyper_trainers.study.report_page`'s.
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hyper_trainers.runs import plots
from hyper_trainers.runs.atomic import atomic_save_figure
from hyper_trainers.study import formats, random_draws
from hyper_trainers.study.config import SettingSpec, StudySpec
from hyper_trainers.study.transfer import inputs_of


def plot_setting(
    study: StudySpec,
    setting: SettingSpec,
    folders: list[Path],
    finals: Sequence[float],
    figures: Path,
    references: list[tuple[str, np.ndarray, np.ndarray]],
) -> list[Path]:
    """The setting's convergence figure, by generation where it counts them (by env steps for
    PPO), with its ``references`` (:func:`random_references`); and for a setting that counts
    generations, the population heatmap of its median run by final best (``finals``)."""
    x = "generation" if setting.kind.counts_generations else "env_steps"
    written = [
        plots.plot_convergence(
            folders,
            figures / f"convergence-{setting.name}.png",
            x=x,
            target=study.target,
            title=f"{setting.label}: best fitness so far, {len(folders)} runs",
            references=references,
        )
    ]
    if setting.kind.counts_generations:
        median_seed = int(np.argsort(finals)[(len(finals) - 1) // 2])
        written.append(
            plots.plot_population(
                folders[median_seed],
                figures / f"population-{setting.name}.png",
                title=f"{setting.label}: population of the median run (seed {median_seed})",
            )
        )
    return written


def random_references(
    study: StudySpec,
    folders_of: dict[str, list[Path]],
    metrics_of: dict[str, list[dict[str, np.ndarray]]],
) -> dict[str, list[tuple[str, np.ndarray, np.ndarray]]]:
    """For each compared pair of a random-search setting and a setting that counts generations,
    the random setting's median best so far at the other's evaluations
    (:func:`random_draws.same_evaluations`), by the other's name: its convergence figure's
    reference curves."""
    found: dict[str, list[tuple[str, np.ndarray, np.ndarray]]] = {}
    for pair in study.pairs():
        a, b = (study.setting(name) for name in pair)
        if random_draws.is_random(a) == random_draws.is_random(b):
            continue
        drawn, other = (a, b) if random_draws.is_random(a) else (b, a)
        if not other.kind.counts_generations:
            continue  # PPO's figure is by env steps, as is every setting's on convergence-env-steps
        for name in (drawn.name, other.name):
            for folder, m in zip(folders_of[name], metrics_of[name], strict=True):
                if "evaluations" not in m:
                    raise plots.PlotError(f"'{folder / 'metrics.csv'}' has no 'evaluations' column")
        x, y = random_draws.same_evaluations(metrics_of[drawn.name], metrics_of[other.name])
        label = f"{drawn.label}, at the same evaluations"
        found.setdefault(other.name, []).append((label, x, y))
    return found


def plot_env_steps(
    study: StudySpec, out: Path, runs: dict[str, list[tuple[np.ndarray, np.ndarray]]]
) -> Path:
    """Every setting's median best-so-far against env steps: the equal-budget comparison;
    random search's settings dashed and thinner, as the references the others are read
    against (settings on another env variant are dashed too)."""

    drawn_settings = [s for s in study.settings if runs[s.name]]
    many = len(drawn_settings) > 8  # the legend beside the axes, a colour each from tab20
    fig, ax, colours = _setting_axes(many)
    for i, setting in enumerate(drawn_settings):
        curves = runs[setting.name]
        xs, ys = _env_step_curves(curves)
        mx, my = plots.median_curve(xs, ys, steps=True)
        drawn = random_draws.is_random(setting)  # a reference: thinner, dashed
        ls = "--" if drawn or setting.env_kwargs else "-"  # or another env, e.g. a finer grid
        ax.plot(
            mx,
            my,
            drawstyle="steps-post",
            lw=1.2 if drawn else 1.8,
            ls=ls,
            color=colours[i % len(colours)],
            label=f"{setting.label} ({len(curves)})",
        )
    ax.axhline(study.target, color="crimson", ls="--", lw=1.1, label=f"target {study.target:g}")
    ax.set_xscale("log")
    ax.set_xlabel("env steps (log)")
    ax.set_ylabel("median best fitness so far")
    ax.set_title("every setting on the env-step axis (median over runs)")
    return _finish(fig, ax, many, out, "lower right")


def _env_step_curves(
    curves: list[tuple[np.ndarray, np.ndarray]],
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """A setting's curves by env steps, without PPO's untrained evaluation at 0 steps."""
    keep = [c[0] > 0 for c in curves]
    xs = [c[0][k] for c, k in zip(curves, keep, strict=True)]
    ys = [c[1][k] for c, k in zip(curves, keep, strict=True)]
    return xs, ys


def plot_pairs(
    study: StudySpec, figures: Path, runs: dict[str, list[tuple[np.ndarray, np.ndarray]]]
) -> list[tuple[SettingSpec, SettingSpec, Path]]:
    """Each compared pair on the env-step axis: both settings' median and interquartile band
    over runs, the levels they are tested on; (a, b, its file) a pair, for the page to link."""
    import matplotlib.pyplot as plt

    written = []
    for a, b in _compared_pairs(study, runs):
        fig, ax = plt.subplots(figsize=(7.5, 4.2), dpi=120)
        for k, setting in enumerate((a, b)):
            xs, ys = _env_step_curves(runs[setting.name])
            x, (low, mid, high) = plots.quantile_curves(xs, ys, True, (0.25, 0.5, 0.75))
            ax.fill_between(x, low, high, step="post", color=f"C{k}", alpha=0.18, lw=0)
            ax.plot(
                x, mid, drawstyle="steps-post", lw=1.8, color=f"C{k}",
                label=f"{setting.label}: median of {len(xs)} runs, quartiles shaded",
            )  # fmt: skip
        for level in (study.target, *study.milestones):
            ax.axhline(level, color="crimson", ls="--", lw=0.9, alpha=0.8)
        if study.compare_at:
            ax.axvline(study.compare_at, color="grey", ls=":", lw=1)
        ax.set_xscale("log")
        ax.set_xlabel("env steps (log)")
        ax.set_ylabel("best fitness so far")
        ax.set_title(f"{a.label}\nagainst {b.label}", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7.5, loc="lower right")
        fig.tight_layout()
        path = figures / f"compare-{a.name}-{b.name}.png"
        atomic_save_figure(fig, path)
        plt.close(fig)
        written.append((a, b, path))
    return written


def _compared_pairs(
    study: StudySpec, runs: dict[str, list[tuple[np.ndarray, np.ndarray]]]
) -> list[tuple[SettingSpec, SettingSpec]]:
    """The study's compared pairs (:meth:`StudySpec.pairs`) whose settings both have runs."""
    pairs = [(study.setting(a), study.setting(b)) for a, b in study.pairs()]
    return [(a, b) for a, b in pairs if runs.get(a.name) and runs.get(b.name)]


def plot_transfer(study: StudySpec, rows: Sequence[dict[str, Any]], out: Path) -> Path:
    """Fitness of the transferred genotypes per grid, and genotype size per grid."""
    import matplotlib.pyplot as plt

    spec = study.transfer
    assert spec is not None
    grids = [f"{g[0]}x{g[1]}" for g in spec.grids]
    inputs = [inputs_of(rows, g) for g in grids]
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 5.2), dpi=120)
    styles = {"none": "-", "density": "--"}
    for k, name in enumerate(spec.settings):
        mine = [r for r in rows if r["setting"] == name]
        label = study.setting(name).label
        for j, scaling in enumerate(spec.scalings):
            these = [r for r in mine if r["scaling"] == scaling]
            for i, g in enumerate(grids):
                values = [r["fitness"] for r in these if r["grid"] == g]
                jitter = (k - (len(spec.settings) - 1) / 2) * 0.1 + j * 0.03
                left.scatter(
                    np.full(len(values), i + jitter), values, s=9, alpha=0.45, color=f"C{k}"
                )
            means = [statistics.mean(r["fitness"] for r in these if r["grid"] == g) for g in grids]
            left.plot(
                range(len(grids)),
                means,
                marker="o",
                ls=styles.get(scaling, ":"),
                color=f"C{k}",
                label=label if scaling == "none" else f"{label}, {scaling} scaling",
            )
        sizes = [statistics.mean(r["genotype_size"] for r in mine if r["grid"] == g) for g in grids]
        right.plot(inputs, sizes, marker="o", color=f"C{k}", label=label)
    if spec.direct:
        mine = [r for r in rows if r["setting"] == spec.direct and r["seed"] == 0]
        right.plot(
            inputs,
            [r["genotype_size"] for r in mine],
            marker="s",
            color="black",
            label=f"{study.setting(spec.direct).label} (direct)",
        )
    left.axhline(study.target, color="crimson", ls="--", lw=1)
    left.set_xticks(range(len(grids)), [g.replace("x", " × ") for g in grids])
    left.set(xlabel="sensor grid (trained at the first)", ylabel="fitness, genotype unchanged")
    left.set_title("the same genotypes at other resolutions", fontsize=10)
    left.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
    left.grid(alpha=0.3)
    right.set_yscale("log")
    right.set(xlabel="sensor inputs", ylabel="genotype size (genes)")
    right.set_title("genotype size against resolution", fontsize=10)
    right.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
    right.grid(alpha=0.3)
    fig.tight_layout()
    atomic_save_figure(fig, out)
    plt.close(fig)
    return out


def trajectory(folder: Path, out: Path) -> Path | None:
    """The path of a run's best controller on the track (the paper's Fig. 1b), on the episode it
    was scored on; None for envs without a ``scenario`` trait to draw it on (ViVAE's)."""
    import gymnasium as gym

    from hyper_trainers.core.envs import resolve_spec
    from hyper_trainers.core.traits import env_traits
    from hyper_trainers.evolution.replay import load_controller, load_prepared, network_policy
    from vivae_gym.rendering import render_trajectory, save_png

    prepared = load_prepared(folder)
    controller = load_controller(folder, prepared)
    spec = prepared.spec
    env = gym.make(resolve_spec(spec.env_id).id, **dict(spec.env_kwargs))
    try:
        scenario = env_traits(env).scenario
        if scenario is None:
            return None
        assert controller.params is not None, "an evolution run's controller is a network"
        act, reset = network_policy(controller.params, spec)
        reset()
        obs, info = env.reset(seed=controller.seeds[0])
        positions = [(info["x"], info["y"])]
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(act(obs))
            positions.append((info["x"], info["y"]))
            steps = len(positions) - 1
            done = (
                terminated or truncated or (spec.max_steps is not None and steps >= spec.max_steps)
            )
        save_png(render_trajectory(scenario, np.array(positions), scale=2.0), out)
    finally:
        env.close()
    return out


def statistic_settings(study: StudySpec) -> list[SettingSpec]:
    """The settings the statistics figures draw: those of the test family's pairs (every
    compared pair's without a family), in table order."""
    pairs = study.family_pairs() or study.pairs()
    named = {n for p in pairs for n in p}
    return [s for s in study.settings if s.name in named]


def _setting_axes(many: bool) -> tuple[Any, Any, list[Any]]:
    """A figure for one curve a setting: wide, with tab20's colours, for many settings."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(12, 5.2) if many else (7.5, 4.4), dpi=120)
    tab20 = plt.get_cmap("tab20")
    colours = [tab20(i) for i in range(20)] if many else [f"C{i}" for i in range(10)]
    return fig, ax, colours


def _finish(fig: Any, ax: Any, many: bool, out: Path, loc: str = "best") -> Path:
    """Grid, legend (beside the axes for many settings), save, close."""
    import matplotlib.pyplot as plt

    ax.grid(alpha=0.3)
    if many:
        ax.legend(fontsize=7.5, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    else:
        ax.legend(fontsize=7.5, loc=loc)
    fig.tight_layout()
    atomic_save_figure(fig, out)
    plt.close(fig)
    return out


def plot_iqm_curves(
    study: StudySpec, out: Path, runs: dict[str, list[tuple[np.ndarray, np.ndarray]]]
) -> Path | None:
    """The IQM of the best so far over runs against env steps, per setting of
    :func:`statistic_settings`, with its 95 % stratified-bootstrap band (rliable's sample
    efficiency curves); None when no setting has runs."""
    from hyper_trainers.study.aggregates import iqm_curve
    from hyper_trainers.study.statistics import seeded_rng

    drawn = [s for s in statistic_settings(study) if runs.get(s.name)]
    if not drawn:
        return None
    many = len(drawn) > 8
    fig, ax, colours = _setting_axes(many)
    for i, setting in enumerate(drawn):
        xs, ys = _env_step_curves(runs[setting.name])
        curve = iqm_curve(
            list(zip(xs, ys, strict=True)), seeded_rng(study.identity(), setting.name, "curve")
        )
        colour = colours[i % len(colours)]
        ax.fill_between(
            curve.env_steps, curve.low, curve.high, step="post", color=colour, alpha=0.15, lw=0
        )
        ax.plot(
            curve.env_steps, curve.iqm, drawstyle="steps-post", lw=1.6, color=colour,
            ls="--" if random_draws.is_random(setting) else "-",
            label=f"{setting.label} ({len(xs)})",
        )  # fmt: skip
    for level in (study.target, *study.milestones):
        ax.axhline(level, color="crimson", ls="--", lw=0.9, alpha=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("env steps (log)")
    ax.set_ylabel("IQM of the best fitness so far")
    ax.set_title("IQM over runs against env steps, 95 % bootstrap bands", fontsize=10)
    return _finish(fig, ax, many, out)


def plot_profiles(
    study: StudySpec, out: Path, rows: Sequence[dict[str, Any]], column: str
) -> Path | None:
    """Performance profiles of ``column`` (a runs.csv fitness: the final best, or the best at
    the equal budget): the share of each setting's runs above τ, with its 95 % bootstrap band;
    None when no setting has runs."""
    from hyper_trainers.study.aggregates import performance_profile
    from hyper_trainers.study.statistics import seeded_rng

    scores = {
        s.name: [float(r[column]) for r in rows if r["setting"] == s.name and r[column] != ""]
        for s in statistic_settings(study)
    }
    drawn = [s for s in statistic_settings(study) if scores[s.name]]
    if not drawn:
        return None
    every = np.concatenate([scores[s.name] for s in drawn])
    margin = 0.02 * (float(every.max()) - float(every.min()) or 1.0)
    taus = np.linspace(float(every.min()) - margin, float(every.max()) + margin, 200)
    many = len(drawn) > 8
    fig, ax, colours = _setting_axes(many)
    for i, setting in enumerate(drawn):
        rng = seeded_rng(study.identity(), setting.name, column, "profile")
        profile = performance_profile(scores[setting.name], taus, rng, resamples=2_000)
        colour = colours[i % len(colours)]
        if not many:  # with more settings the bands hide the lines
            ax.fill_between(taus, profile.low, profile.high, step="post", color=colour, alpha=0.12)
        ax.plot(
            taus, profile.share, drawstyle="steps-post", lw=1.6, color=colour,
            ls="--" if random_draws.is_random(setting) else "-",
            label=f"{setting.label} ({len(scores[setting.name])})",
        )  # fmt: skip
    ax.axvline(study.target, color="crimson", ls="--", lw=0.9)
    what = "final best" if column == "final_best" else f"best at {formats.steps(study.compare_at)}"
    ax.set_xlabel(f"τ ({what} env steps)" if column != "final_best" else f"τ ({what})")
    ax.set_ylabel("share of runs above τ")
    bands = "95 % bootstrap bands" if not many else f"{len(drawn)} settings, bands left out"
    ax.set_title(f"performance profiles ({bands})", fontsize=10)
    return _finish(fig, ax, many, out)


def plot_improvement(study: StudySpec, out: Path, found: Sequence[Any]) -> Path | None:
    """P(a better than b) on the primary endpoint for each pair of the family, with its
    95 % bootstrap interval, marked where Holm's correction within the family keeps the test;
    None without primary tests."""
    import matplotlib.pyplot as plt

    from hyper_trainers.study.statistics import ALPHA

    tests = [t for t in found if t.role == "primary"]
    if not tests:
        return None
    fig, ax = plt.subplots(figsize=(9, 0.9 + 0.42 * len(tests)), dpi=120)
    for k, t in enumerate(reversed(tests)):
        poi = t.improvement
        kept = t.p_holm is not None and t.p_holm < ALPHA
        colour = "C0" if kept else "grey"
        ax.plot([poi.low, poi.high], [k, k], color=colour, lw=3, alpha=0.6)
        ax.plot([poi.value], [k], "o", color=colour)
    ax.set_yticks(range(len(tests)), [f"{t.a.label}\nagainst {t.b.label}" for t in reversed(tests)])
    ax.tick_params(axis="y", labelsize=7)
    ax.axvline(0.5, color="black", lw=0.8, ls=":")
    ax.set_xlim(0, 1)
    assert study.primary is not None
    ax.set_xlabel(f"P(a better than b) on {study.primary.title} (blue: survives Holm)")
    ax.set_title("probability of improvement, 95 % bootstrap intervals", fontsize=10)
    ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    atomic_save_figure(fig, out)
    plt.close(fig)
    return out
