"""What the best controllers do on a road loop: do they follow the road, or remember a route?

A controller that reaches 0.88 on the paper task from its one start pose may drive the road or
may have learnt one path that happens to be fast from there. For each run's best controller
(replayed as ``hyper-train replay`` replays it, through the run kind's own policy) this
measures, from the episodes it was scored on and from every start pose of
:class:`~hyper_trainers.study.config.BehaviourSpec` ``starts``:

* **on road**: the share of its steps that end with the robot's centre on road;
* **progress**: how far round the loop it gets, in px of the loop's centre line and in laps.
  Each position is projected on its nearest point of the centre line, and the moves of that
  point between steps are summed, each taken the shorter way round the loop (so that crossing
  the start line counts as going on, not as a lap back), positive in driving direction. The
  sum depends only on where the robot is, lap for lap: driving back and forth adds nothing, a
  loop over the grass that comes back to the road adds nothing, driving backwards counts
  against it, and a cut across the infield counts the arc between where it left the loop and
  where it rejoined it;
* **fitness** from each start pose, their mean, minimum, and how many reach the study's target.

The same is measured for a scripted driver of the loop (:class:`RouteDriver`), which steers
along ``route`` from the env's own x, y and heading: the reference "follows the loop" behaviour.

``behaviour.csv`` holds one row per run (and one for the driver), the report's "Behaviour"
section the per-setting medians and means, and ``figures/behaviour-<setting>.png`` the paths of
each setting's best controller from the ``pictures`` start poses.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hyper_trainers.core.envs import make_env, resolve_spec
from hyper_trainers.core.fitness import played_fitness
from hyper_trainers.core.traits import env_traits
from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.runs.atomic import atomic_save_figure, atomic_write_csv
from hyper_trainers.runs.saved import read_json, run_config
from hyper_trainers.study.config import SettingSpec, StudySpec, run_folder
from hyper_trainers.study.parallel import map_in_order
from vivae_gym.scenario.centre_line import CentreLine

#: the name of the scripted driver's row in behaviour.csv
DRIVER = "scripted-driver"

#: A policy of one episode: (observation, info) → action.
Policy = Callable[[Any, dict[str, Any]], Any]


class RouteDriver:
    """A scripted driver of a closed route for ViVAE's ``vivae`` control law, steered from the
    env's own ``x``, ``y`` and ``heading`` (privileged: no sensors): it aims at the route's
    point ``lookahead`` px beyond its nearest one (pure pursuit) and cuts the thrust the more it
    must turn, since the law turns faster the slower the robot goes.

    The defaults were picked from a small grid (lookahead 20-80 px, gain 0.6-2.5, slowest
    0.05-0.25) on the paper task for a high fitness from every start pose: in 2000 steps it
    goes 0.83 of the loop from the paper's start and 0.88-0.95 from ten others, round the
    blocks and across the gap, at 0.83-0.86 (``benchmarks/paper_calibration.py``'s waypoint
    driver, which turns at fixed points, scores 0.82).

    Args:
        route: the route, in driving order.
        lookahead: px ahead along the route it aims at.
        gain: thrust lost per rad of heading error.
        slowest: the least thrust (both wheels), so that it never stops.
    """

    def __init__(
        self, route: CentreLine, lookahead: float = 35.0, gain: float = 1.5, slowest: float = 0.05
    ) -> None:
        self.route, self.lookahead, self.gain, self.slowest = route, lookahead, gain, slowest

    def __call__(self, _observation: Any, info: dict[str, Any]) -> np.ndarray:
        x, y, heading = info["x"], info["y"], info["heading"]
        arc, _ = self.route.project(np.array([[x, y]]))
        tx, ty = self.route.point_at(arc[0] + self.lookahead)
        # the bearing of the target in the env's convention: 0 up the page, clockwise positive
        error = (math.atan2(tx - x, y - ty) - heading + math.pi) % (2 * math.pi) - math.pi
        thrust = max(self.slowest, 1.0 - self.gain * abs(error))
        # under the vivae law a faster right wheel turns right (clockwise)
        return np.array([thrust * (0.98 if error > 0 else 1.0), thrust], dtype=np.float32)


@dataclass(frozen=True, eq=False)
class Drive:
    """One episode: the path and the fitness.

    Attributes:
        start: the start pose it set off from (the run's own: -1).
        positions: ``(T + 1, 2)`` px, the start first.
        fitness: as the run measures it.
    """

    start: int
    positions: np.ndarray
    fitness: float


def drive(
    env: gym.Env,
    policy: Policy,
    seed: int,
    measure: str,
    max_steps: int | None,
    start: int = -1,
) -> Drive:
    """One episode of ``policy`` (reset before) in ``env``, recording the robot's path."""
    obs, info = env.reset(seed=int(seed))
    positions = [(info["x"], info["y"])]
    returns, steps, done = 0.0, 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        returns += float(reward)
        steps += 1
        positions.append((info["x"], info["y"]))
        done = terminated or truncated or (max_steps is not None and steps >= max_steps)
    fitness = played_fitness(measure, returns, steps, info)
    return Drive(start, np.array(positions, dtype=np.float64), fitness)


def on_road(scenario: Any, positions: np.ndarray) -> float:
    """The share of steps after which the robot's centre is on road (the start not counted)."""
    from vivae_gym import SURFACE_FRICTION

    path = np.asarray(positions, dtype=np.float64)[1:]
    friction = scenario.friction_at(path[:, 0], path[:, 1])
    return float(np.mean(friction == SURFACE_FRICTION["road"])) if len(path) else 0.0


def episode_measures(drives: Sequence[Drive], scenario: Any, loop: CentreLine) -> dict[str, float]:
    """Mean fitness, share on road, progress (px) and laps over ``drives``."""
    progress = [float(loop.progress(d.positions)[-1]) for d in drives]
    return {
        "fitness": statistics.mean(d.fitness for d in drives),
        "on_road": statistics.mean(on_road(scenario, d.positions) for d in drives),
        "progress_px": statistics.mean(progress),
        "laps": statistics.mean(progress) / loop.length,
    }


class Behaviour:
    """The behaviour measures of one study: its spec, the start-pose scenario, the loop."""

    def __init__(self, study: StudySpec) -> None:
        from vivae_gym import load_scenario

        spec = study.behaviour
        if spec is None:
            raise ValueError(f"study '{study.name}' has no 'behaviour'")
        self.study, self.spec = study, spec
        try:
            self.scenario = load_scenario(spec.scenario)
        except (ValueError, TypeError) as error:
            raise ConfigError(f"behaviour.scenario: {error}") from None
        self.loop = CentreLine(np.array(spec.centre_line))
        self.route = CentreLine(np.array(spec.route))

    def env(self, env_id: str, kwargs: dict[str, Any], start: int | None) -> gym.Env:
        """The env of ``env_id`` with ``kwargs``; on the start-pose scenario from ``start``
        (None: as given)."""
        if start is not None:
            kwargs = {**kwargs, "scenario": self.spec.scenario, "start": int(start)}
        return gym.make(resolve_spec(env_id).id, **kwargs)

    def row(
        self, trained: Sequence[Drive], starts: Sequence[Drive], fitness: float | None = None
    ) -> dict[str, Any]:
        """behaviour.csv's measures of one controller; ``fitness``: its trained fitness as the
        training code scored it (None: the mean over ``trained``)."""
        mine = episode_measures(trained, self.scenario, self.loop)
        if fitness is not None:
            mine["fitness"] = fitness
        theirs = episode_measures(starts, self.scenario, self.loop)
        fitness_from = [d.fitness for d in starts]
        target = self.study.target
        return {
            **{f"trained_{k}": v for k, v in mine.items()},
            "starts_fitness_mean": theirs["fitness"],
            "starts_fitness_min": min(fitness_from),
            "starts_reaching_target": sum(f >= target for f in fitness_from),
            "starts_on_road": theirs["on_road"],
            "starts_progress_px": theirs["progress_px"],
            "starts_laps": theirs["laps"],
            **{f"fitness_from_{d.start}": d.fitness for d in starts},
        }

    def controller(
        self, setting: SettingSpec, folder: Path
    ) -> tuple[dict[str, Any], dict[int, Drive]]:
        """A run's best controller: its row, and its drives by start pose (-1: the episodes it
        was scored on; for the pictures)."""
        parts = setting.kind.replay(folder, None)
        env_config = run_config(folder)["env"]
        if env_config.get("robots", "first") != "first":
            raise ConfigError(f"behaviour: '{folder}' drives a team; it measures one robot")
        env_id, kwargs = env_config["id"], dict(env_config.get("kwargs", {}))
        act, reset = parts.make_policy()

        def policy(obs: Any, _info: dict[str, Any]) -> Any:
            return act(obs)

        def play(start: int | None, seed: int) -> Drive:
            env = self.env(env_id, kwargs, start)
            try:
                reset()
                where = -1 if start is None else start
                return drive(env, policy, seed, parts.measure, parts.max_steps, where)
            finally:
                env.close()

        seeds = parts.controller.seeds
        trained = [play(None, s) for s in seeds]
        starts = [play(i, seeds[0]) for i in self.spec.starts]
        drives = {-1: trained[0], **{d.start: d for d in starts}}
        for i in self.spec.pictures:
            if i not in drives:
                drives[i] = play(i, seeds[0])
        # The episodes it was scored on, as the training code scores them and averages them
        # (numpy's mean over the episodes): what was logged. Each drive above scores its
        # episode the same (one fitness, one policy), but statistics.mean need not be np.mean.
        scored = None if parts.scored is None else float(np.mean(parts.scored(seeds)))
        best = float(read_json(Path(folder) / "best.json")["fitness"])
        return {"logged_fitness": best, **self.row(trained, starts, scored)}, drives

    def driver(self) -> tuple[dict[str, Any], dict[int, Drive]]:
        """The scripted route driver on the study's env, from pose 0 (as trained) and from
        every start pose."""
        study = self.study
        driver = RouteDriver(self.route)

        def play(start: int) -> Drive:
            env = self.env(study.env, dict(study.env_kwargs), start)
            try:
                return drive(env, driver, 0, env_traits(env).default_fitness, None, start)
            finally:
                env.close()

        trained = [play(0)]
        starts = [play(i) for i in self.spec.starts]
        drives = {0: trained[0], **{d.start: d for d in starts}}
        for i in self.spec.pictures:
            if i not in drives:
                drives[i] = play(i)
        return {"logged_fitness": "", **self.row(trained, starts)}, drives


def check_behaviour(study: StudySpec) -> None:
    """Refuse a ``behaviour`` the runs cannot be measured with, before any run: a scenario
    that does not load or is not the runs' arena (its page, surfaces and obstacles), or a
    start pose it does not have."""
    if study.behaviour is None:
        return
    from vivae_gym.raster import friction_raster

    measured = Behaviour(study)
    scenario, spec = measured.scenario, measured.spec
    for key in ("starts", "pictures"):
        missing = [i for i in getattr(spec, key) if i >= len(scenario.robots)]
        if missing:
            raise ConfigError(
                f"behaviour.{key}: scenario '{spec.scenario}' has no start pose {missing[0]} "
                f"(it has {len(scenario.robots)})"
            )
    for setting in study.settings:
        env = make_env(study.env, study.env_kwargs_of(setting))
        try:
            theirs = env_traits(env).scenario
        finally:
            env.close()
        if theirs is None:
            raise ConfigError(
                f"behaviour: the env of setting '{setting.name}' ('{study.env}') has no "
                "scenario to drive a loop on"
            )
        same = (scenario.width, scenario.height) == (theirs.width, theirs.height) and (
            np.array_equal(friction_raster(scenario), friction_raster(theirs))
            and _solids(scenario) == _solids(theirs)
        )
        if not same:
            raise ConfigError(
                f"behaviour.scenario '{spec.scenario}' is not the arena of setting "
                f"'{setting.name}' ('{theirs.name}'): it must have the same page, surfaces and "
                "obstacles, only more start poses"
            )


def _solids(scenario: Any) -> list[Any]:
    """A scenario's obstacles and pucks, comparable."""
    obstacles = [(o.movable, np.concatenate(o.rings).tolist()) for o in scenario.obstacles]
    return [obstacles, [(p.x, p.y, p.radius, p.kind) for p in scenario.pucks]]


def measure_study(
    study: StudySpec, out: Path, best_runs: dict[str, Path], workers: int = 1
) -> tuple[list[dict[str, Any]], dict[str, dict[int, Drive]]]:
    """Every run's row (the driver's first), and the drives of each setting's best run (and
    the driver's) for the pictures; the runs measured on ``workers`` processes."""
    row, drives = Behaviour(study).driver()
    rows = [{"setting": DRIVER, "seed": "", **row}]
    pictures = {DRIVER: drives}
    runs = [
        (study, s.name, run_folder(out, s.name, seed), seed)
        for s in study.settings
        for seed in range(study.seeds_of(s))
    ]
    for (_, name, folder, seed), (row, drives) in zip(
        runs, map_in_order(_measure_run, runs, workers), strict=True
    ):
        rows.append({"setting": name, "seed": seed, **row})
        if folder == best_runs.get(name):
            pictures[name] = drives
    return rows, pictures


def _measure_run(
    run: tuple[StudySpec, str, Path, int],
) -> tuple[dict[str, Any], dict[int, Drive]]:
    """One run's row and drives (in a worker process: its own scenario and envs)."""
    study, name, folder, _ = run
    return Behaviour(study).controller(study.setting(name), folder)


#: the measures the report's table shows: (behaviour.csv column, header, format)
TABLE = (
    ("trained_fitness", "fitness", "{:.3f}"),
    ("trained_on_road", "on road", "{:.0%}"),
    ("trained_laps", "laps", "{:.2f}"),
    ("starts_fitness_mean", "mean fitness", "{:.3f}"),
    ("starts_fitness_min", "min fitness", "{:.3f}"),
    ("starts_reaching_target", "starts ≥ {target:g}", "{:.1f}"),
    ("starts_on_road", "on road", "{:.0%}"),
    ("starts_laps", "laps", "{:.2f}"),
)


def summarize(study: StudySpec, rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per setting (the driver first): the median and mean of each measure over its runs."""
    labels = {DRIVER: "scripted route driver (reference)"}
    labels |= {s.name: s.label for s in study.settings}
    out = []
    for name, label in labels.items():
        mine = [r for r in rows if r["setting"] == name]
        summary: dict[str, Any] = {"setting": name, "label": label, "runs": len(mine)}
        for column, _, _ in TABLE:
            values = [float(r[column]) for r in mine]
            summary[f"median_{column}"] = statistics.median(values)
            summary[f"mean_{column}"] = statistics.mean(values)
        out.append(summary)
    return out


def markdown(study: StudySpec, summaries: Sequence[dict[str, Any]], loop: CentreLine) -> list[str]:
    """The report's "Behaviour" section."""
    spec = study.behaviour
    assert spec is not None
    count = len(spec.starts)
    headers = [h.format(target=study.target) for _, h, _ in TABLE]
    md = [
        "## Behaviour",
        "",
        "What each run's best controller does: on the episodes it was scored on (as trained) and "
        f"from {count} start poses of `{spec.scenario}` ({', '.join(map(str, spec.starts))}). "
        "On road: the share of steps ending with the robot's centre on road; laps: progress "
        f"round the loop's {loop.length:g} px centre line (driving back and forth, or a loop "
        "over the grass that comes back, adds nothing; driving backwards subtracts); "
        f"starts ≥ {study.target:g}: from how many of the {count} start poses it reaches the "
        "target. Each cell is the median over the setting's runs, the mean in parentheses. The "
        "scripted route driver (as trained: from start pose 0) steers along the study's route "
        "from the env's own position and heading, not from its sensors: the reference for "
        "following the loop. Per run and start pose: `behaviour.csv`.",
        "",
        "| setting | runs | "
        + " | ".join(f"as trained: {h}" for h in headers[:3])
        + " | "
        + " | ".join(f"from the {count} starts: {h}" for h in headers[3:])
        + " |",
        "|---|---|" + "---|" * len(TABLE),
    ]
    for s in summaries:
        cells = []
        for column, _, fmt in TABLE:
            median, mean = s[f"median_{column}"], s[f"mean_{column}"]
            if column == "starts_reaching_target":
                median_text, mean_text = f"{median:g}/{count}", f"{mean:.1f}"
            else:
                median_text, mean_text = fmt.format(median), fmt.format(mean)
            cells.append(median_text if s["runs"] == 1 else f"{median_text} ({mean_text})")
        md.append(f"| {s['label']} | {s['runs']} | " + " | ".join(cells) + " |")
    md += [
        "",
        "Paths of each setting's best controller from start poses "
        f"{', '.join(map(str, spec.pictures))}: "
        + ", ".join(f"[{s['label']}](figures/behaviour-{s['setting']}.png)" for s in summaries),
        "",
    ]
    return md


def plot_drives(
    scenario: Any,
    loop: CentreLine,
    drives: dict[int, Drive],
    starts: Sequence[int],
    title: str,
    out: Path,
) -> Path:
    """The paths from ``starts`` side by side over the arena, each titled with its numbers."""
    import matplotlib.pyplot as plt

    from vivae_gym.rendering import render_trajectory

    fig, axes = plt.subplots(1, len(starts), figsize=(5.2 * len(starts), 4.5), dpi=120)
    for ax, start in zip(np.atleast_1d(axes), starts, strict=True):
        d = drives[start]
        laps = loop.progress(d.positions)[-1] / loop.length
        ax.imshow(render_trajectory(scenario, d.positions, scale=1.0))
        ax.set_title(
            f"start {start}: fitness {d.fitness:.3f}, {laps:.2f} laps, "
            f"{on_road(scenario, d.positions):.0%} on road",
            fontsize=9,
        )
        ax.set_axis_off()
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    atomic_save_figure(fig, out)
    plt.close(fig)
    return out


def write_behaviour(
    study: StudySpec, out: Path, report: Path, best_runs: dict[str, Path], workers: int = 1
) -> tuple[list[Path], list[str]]:
    """``behaviour.csv``, the figures and the report's section: (files, Markdown lines); the
    runs measured on ``workers`` processes."""
    measured = Behaviour(study)
    spec = measured.spec
    rows, pictures = measure_study(study, out, best_runs, workers)
    columns = list(dict.fromkeys(k for r in rows for k in r))
    written = [atomic_write_csv(report / "behaviour.csv", rows, columns)]
    summaries = summarize(study, rows)
    poses = ", ".join(map(str, spec.pictures))
    for s in summaries:
        whose = "its path" if s["setting"] == DRIVER else "the best controller's path"
        written.append(
            plot_drives(
                measured.scenario,
                measured.loop,
                pictures[s["setting"]],
                spec.pictures,
                f"{s['label']}: {whose} from start poses {poses}",
                report / "figures" / f"behaviour-{s['setting']}.png",
            )
        )
    return written, markdown(study, summaries, measured.loop)
