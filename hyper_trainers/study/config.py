"""The typed description of a study: settings × seeds on one env, plus a transfer experiment.

A study file is YAML or JSON (``hyper_trainers/study/studies/paper.yaml`` is the paper's). Each
setting is what one ``hyper-train`` command line says: an algorithm and its options, a budget
(generations, or env steps for budget-matched baselines and PPO), env keyword arguments and any
other run-config key. ``--quick`` swaps in each setting's ``quick`` budget and the study's quick
seed count, so the small study runs the same code on less compute.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import MISSING, dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

from hyper_trainers.core.bounds import MAX_ENV_STEPS, MAX_GENERATIONS, at_most
from hyper_trainers.core.typed_config import ConfigError, from_dict, load_untrusted, to_dict
from hyper_trainers.runs.kind import RunKind
from hyper_trainers.training import algorithm_names, kind_for

#: algorithms a setting may name: the evolution registry plus the PPO baseline
#: how the transfer experiment scales decoded input weights at another grid
SCALINGS = ("none", "density")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
#: a ``set:`` key: dotted identifiers (``substrate.weight_threshold``), nothing a command line
#: could read otherwise (``=``, spaces, empty parts)
_SET_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")

#: run-config keys the study writes into every run's command line, and where a study says them
#: instead: a ``set:`` key equal to one, under one or above one is refused, since it would
#: silently replace what the study (and its report) says the run is
OWNED_KEYS: dict[str, str] = {
    "seed": "the study's or the setting's 'seeds' (runs get seeds 0…n-1)",
    "out": "hyper-train study --out (each run goes to OUT/runs/<setting>/seed-<k>)",
    "env.id": "the study's 'env'",
    "env.kwargs": "'env_kwargs' (the study's or the setting's)",
    "algorithm": "the setting's 'algorithm' (its name and options)",
    "generations": "the setting's 'generations'",
    "max_env_steps": "the setting's 'env_steps'",
    "target": "the setting's 'generations' or 'env_steps' (a study's runs use their whole budget, "
    "which its report describes; the study's 'target' is a level the report measures)",
    "evaluator": "hyper-train study --workers or --ray (each run evaluates on one core)",
}

# Bounds on every count of a study file, checked when it is read, before any run is planned.
# Each is far beyond a real study (the paper's has 9 settings, 10 seeds, 4 grids, budgets of
# 100 generations and 5·10⁶ env steps) yet small enough that planning, checking and writing
# the study's files stays instant and its numbers fit the int64 counters of a run.
#: runs of one setting: 10⁴ seeds resolve a mean to 1 % of its spread, far past any paper
MAX_SEEDS = 10_000
#: settings of one study: each is checked as a command line when the study starts
MAX_SETTINGS = 1_000
#: runs of one study (settings × seeds): 10⁵ run folders already hold millions of files
MAX_RUNS = 100_000
# a setting's generation and env-step budgets: a run's (hyper_trainers.core.bounds)
#: runs at once (``workers``, ``--workers``): each is a process; 1024 is beyond any one
#: machine's cores (clusters use --ray, whose tasks are scheduled by Ray)
MAX_WORKERS = 1024
#: entries of every list of a study file (milestones, transfer grids, settings, scalings)
MAX_LIST = 1_000
#: without ``compare``, the report tests every pair of settings up to this many settings (15
#: pairs, each a few rows of its table); a larger study names the pairs it compares
ALL_PAIRS_UP_TO = 6
#: trajectory pictures drawn per setting by the behaviour measures (each a panel of a figure)
MAX_PICTURES = 4
#: the largest coordinate of a centre line or route, px (a scenario's, after transforms)
MAX_COORDINATE = 1e6


def _at_most(key: str, value: int | None, limit: int) -> None:
    at_most(key, value, limit, see="docs/cli.md, 'hyper-train study'")


def _flat_keys(key: str, value: Any) -> list[str]:
    """The dotted keys a ``set:`` entry reaches: a mapping value reaches each of its keys."""
    if isinstance(value, dict) and value:
        return [k for sub, v in value.items() for k in _flat_keys(f"{key}.{sub}", v)]
    return [key]


def owned_key(key: str, value: Any) -> str | None:
    """The study-owned key that ``set: {key: value}`` would replace, or None."""
    for reached in _flat_keys(key, value):
        for owned in OWNED_KEYS:
            if (
                reached == owned
                or reached.startswith(f"{owned}.")
                or owned.startswith(f"{reached}.")
            ):
                return owned
    return None


@dataclass(frozen=True)
class QuickSpec:
    """What ``--quick`` changes (None keeps the full study's value).

    Attributes:
        seeds: runs per setting.
        generations: the generation budget.
        env_steps: the env-step budget.
    """

    seeds: int | None = None
    generations: int | None = None
    env_steps: int | None = None

    def __post_init__(self) -> None:
        limits = {"seeds": MAX_SEEDS, "generations": MAX_GENERATIONS, "env_steps": MAX_ENV_STEPS}
        for key, limit in limits.items():
            value = getattr(self, key)
            if value is not None and value < 1:
                raise ConfigError(f"quick.{key} must be at least 1, got {value}")
            _at_most(f"quick.{key}", value, limit)


@dataclass(frozen=True)
class SettingSpec:
    """One setting of a study: every run of it differs only in the seed.

    Attributes:
        name: folder-safe identifier (runs go to ``runs/<name>/seed-<k>``).
        algorithm: ``name`` (an evolution algorithm or ``ppo``) and its options.
        label: what tables and figures call it (default: ``name``).
        generations: generation budget (evolution only).
        env_steps: env-step budget (evolution's ``max_env_steps``, PPO's ``--timesteps``).
        seeds: runs (seeds 0…n-1); None = the study's ``seeds``.
        env_kwargs: keyword arguments for the env (e.g. ``sensor_grid``).
        set: further run-config keys, dotted (``{"env.max_steps": 200}``).
        paper: the paper's numbers for this setting, shown beside ours
            (``median_generation``, ``reached``, ``mean_final``).
        quick: the budget and seeds under ``--quick``.
    """

    name: str
    algorithm: dict[str, Any]
    label: str = ""
    generations: int | None = None
    env_steps: int | None = None
    seeds: int | None = None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    set: dict[str, Any] = field(default_factory=dict)
    paper: dict[str, Any] = field(default_factory=dict)
    quick: QuickSpec = field(default_factory=QuickSpec)

    def __post_init__(self) -> None:
        where = f"setting '{self.name}'"
        if not _NAME.match(self.name):
            raise ConfigError(
                f"setting name '{self.name}' must be letters, digits, '_', '.' or '-' "
                "(it names a folder)"
            )
        algo = self.algorithm.get("name")
        if algo not in algorithm_names():
            raise ConfigError(
                f"{where}: algorithm.name '{algo}' unknown; choose one of "
                f"{', '.join(algorithm_names())}"
            )
        if (self.generations is None) == (self.env_steps is None):
            raise ConfigError(f"{where}: give exactly one budget, generations or env_steps")
        try:
            kind_for(algo).budget(self.generations, self.env_steps)
        except ConfigError as error:
            raise ConfigError(f"{where}: {error}") from None
        limits = {"generations": MAX_GENERATIONS, "env_steps": MAX_ENV_STEPS, "seeds": MAX_SEEDS}
        for key, limit in limits.items():
            value = getattr(self, key)
            if value is not None and value < 1:
                raise ConfigError(f"{where}: {key} must be at least 1, got {value}")
            _at_most(f"{where}: {key}", value, limit)
        for key, value in self.set.items():
            if not isinstance(key, str) or not _SET_KEY.match(key):
                raise ConfigError(
                    f"{where}: set key {key!r} is not a dotted config key "
                    "(e.g. substrate.weight_threshold)"
                )
            owned = owned_key(key, value)
            if owned is not None:
                what = f"'{key}'" if key == owned else f"'{key}' would replace '{owned}', which"
                raise ConfigError(
                    f"{where}: set: {what} is decided by the study; use {OWNED_KEYS[owned]}"
                )
        if not self.label:
            object.__setattr__(self, "label", self.name)

    @property
    def algo(self) -> str:
        """The algorithm's name."""
        return str(self.algorithm["name"])

    @property
    def kind(self) -> RunKind:
        """The kind of run its algorithm makes (whether it counts generations, has genotypes)."""
        return kind_for(self.algo)

    def quickened(self) -> SettingSpec:
        """This setting under ``--quick``."""
        q = self.quick
        budget: dict[str, Any] = {}
        if q.generations is not None and self.generations is not None:
            budget["generations"] = q.generations
        if q.env_steps is not None and self.env_steps is not None:
            budget["env_steps"] = q.env_steps
        if q.seeds is not None:
            budget["seeds"] = q.seeds
        return replace(self, **budget)


@dataclass(frozen=True)
class TransferSpec:
    """The resolution experiment: the best genotype of every run of ``settings``, trained at the
    env's default sensor grid, evaluated unchanged at each of ``grids``.

    Attributes:
        settings: the indirect-encoding settings whose genotypes are transferred.
        grids: sensor grids (distances, angles) to evaluate at.
        trained: settings trained from scratch at another grid, reported beside the transfer.
        direct: the direct-encoding setting whose genotype grows with the grid (e.g. ``cmaes``).
        scalings: how the decoded input weights are scaled (:data:`SCALINGS`): ``none`` (as
            decoded), ``density`` (by trained inputs / inputs).
    """

    settings: tuple[str, ...] = ()
    grids: tuple[tuple[int, int], ...] = ((3, 5), (5, 9), (7, 15), (11, 21))
    trained: tuple[str, ...] = ()
    direct: str | None = None
    scalings: tuple[str, ...] = ("none", "density")

    def __post_init__(self) -> None:
        for key in ("settings", "grids", "trained", "scalings"):
            if len(getattr(self, key)) > MAX_LIST:
                raise ConfigError(
                    f"transfer.{key} has {len(getattr(self, key))} entries; the limit is {MAX_LIST}"
                )
        unknown = [s for s in self.scalings if s not in SCALINGS]
        if unknown or not self.scalings:
            raise ConfigError(
                f"transfer.scalings: unknown '{unknown[0] if unknown else ''}'; choose from "
                f"{', '.join(SCALINGS)}"
            )
        for grid in self.grids:
            if min(grid) < 1:
                raise ConfigError(f"transfer.grids: {list(grid)} must be positive")


def _check_polyline(key: str, points: tuple[tuple[float, float], ...]) -> None:
    """A closed polyline of 3 to :data:`MAX_LIST` points, within the coordinate bound, none
    equal to the next (the last's next is the first)."""
    if not 3 <= len(points) <= MAX_LIST:
        raise ConfigError(
            f"{key} has {len(points)} points; a closed line needs 3 to {MAX_LIST} [x, y] points"
        )
    for i, point in enumerate(points):
        if max(abs(point[0]), abs(point[1])) > MAX_COORDINATE:
            raise ConfigError(f"{key}[{i}] = {list(point)} is beyond ±{MAX_COORDINATE:g} px")
        if point == points[(i + 1) % len(points)]:
            raise ConfigError(
                f"{key}[{i}] and the next point are both {list(point)}: a segment of length 0"
            )


@dataclass(frozen=True)
class BehaviourSpec:
    """What each run's best controller does on a road loop
    (:mod:`hyper_trainers.study.behaviour`): its share of steps on road, its progress along
    the loop, and its fitness from other start poses; and the same for a scripted driver of
    the loop, for reference. Not part of the study's identity: it only reads finished runs.

    Attributes:
        scenario: the runs' arena with the start poses to drive from (a bundled name or an
            SVG file, e.g. ``paper-starts``): the same page, surfaces and obstacles as the
            scenario the runs trained on, which is checked.
        centre_line: the loop's centre line, ``[x, y]`` px, a closed polyline in driving order
            (progress is measured along it, positive in this direction).
        starts: the start poses (indices into ``scenario``'s) to drive from.
        route: the scripted driver's route, a closed polyline in driving order (default: the
            centre line); it may leave the road where the road is blocked.
        pictures: start poses from which each setting's best controller's path is drawn
            (default: ``scenario``'s first and the middle one of ``starts``).
    """

    scenario: str
    centre_line: tuple[tuple[float, float], ...]
    starts: tuple[int, ...]
    route: tuple[tuple[float, float], ...] = ()
    pictures: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if not self.scenario.strip():
            raise ConfigError("behaviour.scenario must name a scenario (e.g. paper-starts)")
        _check_polyline("behaviour.centre_line", self.centre_line)
        if self.route:
            _check_polyline("behaviour.route", self.route)
        if not 1 <= len(self.starts) <= MAX_LIST:
            raise ConfigError(
                f"behaviour.starts has {len(self.starts)} entries; give 1 to {MAX_LIST} "
                "start-pose indices"
            )
        if len(self.pictures) > MAX_PICTURES:
            raise ConfigError(
                f"behaviour.pictures has {len(self.pictures)} entries; at most {MAX_PICTURES}"
            )
        for key in ("starts", "pictures"):
            negative = [i for i in getattr(self, key) if i < 0]
            if negative:
                raise ConfigError(f"behaviour.{key}: {negative[0]} is not a start-pose index")
        if not self.pictures:
            object.__setattr__(self, "pictures", (0, self.starts[len(self.starts) // 2]))
        if not self.route:
            object.__setattr__(self, "route", self.centre_line)


#: what a study's primary endpoint measures (:class:`PrimarySpec`)
PRIMARY_MEASURES = ("env_steps", "generation", "best")


@dataclass(frozen=True)
class PrimarySpec:
    """The study's pre-registered primary endpoint: the one measure each pair of its test
    family is tested on, with Holm's correction over the family
    (:mod:`hyper_trainers.study.comparisons`).

    Attributes:
        measure: ``env_steps`` or ``generation`` (the time to reach ``level``; lower is
            better) or ``best`` (the best so far at ``budget`` env steps; higher is better).
        level: the fitness level timed (the study's target or one of its milestones).
        budget: the env steps of ``best`` (the study's ``compare_at``).
    """

    measure: str
    level: float | None = None
    budget: int | None = None

    def __post_init__(self) -> None:
        if self.measure not in PRIMARY_MEASURES:
            raise ConfigError(
                f"primary.measure '{self.measure}' unknown; choose one of "
                f"{', '.join(PRIMARY_MEASURES)}"
            )
        timed = self.measure != "best"
        if timed and (self.level is None or self.budget is not None):
            raise ConfigError(
                f"primary: measure '{self.measure}' is the time to a level: give 'level' (the "
                "target or a milestone), not 'budget'"
            )
        if not timed and (self.budget is None or self.level is not None):
            raise ConfigError(
                "primary: measure 'best' is the best at an env-step budget: give 'budget' (the "
                "study's compare_at), not 'level'"
            )

    @property
    def name(self) -> str:
        """Its measure's name in ``comparisons.csv``."""
        if self.measure == "best":
            return f"best_at_{self.budget}_steps"
        return f"{self.measure}_to_{self.level:g}"

    @property
    def title(self) -> str:
        """What the page calls it."""
        if self.measure == "best":
            return f"the best at {self.budget} env steps"
        what = "env steps" if self.measure == "env_steps" else "generations"
        return f"{what} to {self.level:g}"


@dataclass(frozen=True)
class PilotSpec:
    """The pilot that picks a study's levels before its runs (``hyper-train study FILE
    --pilot``, :mod:`hyper_trainers.study.pilot`): random search from each initializer at the
    budget, and the levels it reaches in fewer than ``share`` of its runs.

    Attributes:
        initializers: the random-search initializers (``hypergp``, ``hyperneat``, ``direct``).
        seeds: runs per initializer.
        env_steps: each run's env-step budget (the main runs').
        share: a level is hard enough when fewer than this share of a random search's runs
            reach it within the budget (0.1: fewer than 10 %).
        step: levels are printed rounded up to a multiple of this.
        quick: its budget and seeds under ``--quick``.
    """

    initializers: tuple[str, ...]
    seeds: int
    env_steps: int
    share: float = 0.1
    step: float = 0.01
    quick: QuickSpec = field(default_factory=QuickSpec)

    def __post_init__(self) -> None:
        if not 1 <= len(self.initializers) <= MAX_LIST:
            raise ConfigError(f"pilot.initializers: give 1 to {MAX_LIST} initializers")
        for key, value, limit in (
            ("seeds", self.seeds, MAX_SEEDS),
            ("env_steps", self.env_steps, MAX_ENV_STEPS),
        ):
            if value < 1:
                raise ConfigError(f"pilot.{key} must be at least 1, got {value}")
            _at_most(f"pilot.{key}", value, limit)
        if not 0 < self.share < 1:
            raise ConfigError(f"pilot.share must be within (0, 1), got {self.share}")
        if not 0 < self.step <= 1:
            raise ConfigError(f"pilot.step must be within (0, 1], got {self.step}")


@dataclass(frozen=True)
class StudySpec:
    """A whole study.

    Attributes:
        name: folder-safe name (the default output is ``runs/study-<name>``).
        settings: the settings, in table order.
        env: the Gymnasium id every setting runs on.
        env_kwargs: keyword arguments for the env of every setting (a setting's own win), e.g.
            the paper task's ``scenario``, ``fitness_scale`` and ``max_episode_steps``.
        seeds: runs per setting (a setting's own ``seeds`` wins).
        target: the fitness whose first reaching the table reports (the paper's 0.83).
        milestones: further fitness levels the table reports runs reaching (e.g. 0.9).
        compare_at: an env-step count at which the table also reports every setting's mean
            best so far (an equal-budget comparison of settings with different budgets).
        compare: the pairs of settings whose runs the report tests against each other
            (:mod:`hyper_trainers.study.statistics`); None = every pair when the study has at
            most :data:`ALL_PAIRS_UP_TO` settings, else none.
        primary: the pre-registered primary endpoint (None: none; every test is exploratory).
        family: the compared pairs whose primary test forms the Holm family (None = every
            compared pair); the other tests are exploratory.
        pilot: the pilot that chose the levels (``--pilot``; None = none).
        workers: runs at once (None = every core).
        transfer: the resolution experiment (None = none).
        behaviour: what the best controllers do on a road loop (None = not measured).
        quick: the study-level ``--quick`` change (its ``seeds``).
        description: one paragraph for the report.
    """

    name: str
    settings: tuple[SettingSpec, ...]
    env: str = "ViVAE-Road-v0"
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    seeds: int = 10
    target: float = 0.83
    milestones: tuple[float, ...] = ()
    compare_at: int | None = None
    compare: tuple[tuple[str, str], ...] | None = None
    primary: PrimarySpec | None = None
    family: tuple[tuple[str, str], ...] | None = None
    pilot: PilotSpec | None = None
    workers: int | None = None
    transfer: TransferSpec | None = None
    behaviour: BehaviourSpec | None = None
    quick: QuickSpec = field(default_factory=lambda: QuickSpec(seeds=3))
    description: str = ""

    def __post_init__(self) -> None:
        if not _NAME.match(self.name):
            raise ConfigError(f"study name '{self.name}' must be letters, digits, '_', '.' or '-'")
        if not self.settings:
            raise ConfigError("a study needs at least one setting")
        names = [s.name for s in self.settings]
        duplicate = next((n for n in names if names.count(n) > 1), None)
        if duplicate:
            raise ConfigError(f"setting name '{duplicate}' is used twice")
        if len(self.settings) > MAX_SETTINGS:
            raise ConfigError(
                f"the study has {len(self.settings)} settings; the limit is {MAX_SETTINGS}"
            )
        if len(self.milestones) > MAX_LIST:
            raise ConfigError(
                f"milestones has {len(self.milestones)} entries; the limit is {MAX_LIST}"
            )
        if self.seeds < 1:
            raise ConfigError(f"seeds must be at least 1, got {self.seeds}")
        _at_most("seeds", self.seeds, MAX_SEEDS)
        runs = sum(self.seeds_of(s) for s in self.settings)
        if runs > MAX_RUNS:
            text = f"the study has {runs:,} runs (settings × seeds); the limit is {MAX_RUNS:,}"
            raise ConfigError(text.replace(",", " "))
        if self.workers is not None and self.workers < 1:
            raise ConfigError(f"workers must be at least 1, got {self.workers}")
        _at_most("workers", self.workers, MAX_WORKERS)
        self._check_compare(names)
        self._check_primary()
        if self.transfer is not None:
            t = self.transfer
            for key, refs in (("settings", t.settings), ("trained", t.trained)):
                for ref in refs:
                    if ref not in names:
                        raise ConfigError(f"transfer.{key}: no setting named '{ref}'")
            if t.direct is not None and t.direct not in names:
                raise ConfigError(f"transfer.direct: no setting named '{t.direct}'")
            kinds = [self.setting(r).kind for r in t.settings]
            for ref, kind in zip(t.settings, kinds, strict=True):
                if not kind.has_genotype:
                    raise ConfigError(
                        f"transfer.settings: '{ref}' is {kind.title}; it has no genotype"
                    )

    def _check_compare(self, names: list[str]) -> None:
        if self.compare is None:
            return
        if len(self.compare) > MAX_LIST:
            raise ConfigError(f"compare has {len(self.compare)} entries; the limit is {MAX_LIST}")
        seen: set[frozenset[str]] = set()
        for a, b in self.compare:
            for ref in (a, b):
                if ref not in names:
                    raise ConfigError(f"compare: no setting named '{ref}' (in [{a}, {b}])")
            if a == b:
                raise ConfigError(f"compare: [{a}, {b}] compares a setting with itself")
            if frozenset((a, b)) in seen:
                raise ConfigError(f"compare: [{a}, {b}] is given twice")
            seen.add(frozenset((a, b)))

    def _check_primary(self) -> None:
        primary = self.primary
        if primary is None:
            if self.family is not None:
                raise ConfigError("family: a test family needs a 'primary' endpoint to test on")
            return
        if primary.level is not None and primary.level not in (self.target, *self.milestones):
            raise ConfigError(
                f"primary.level {primary.level:g} is neither the target ({self.target:g}) nor a "
                "milestone; the report times only those"
            )
        if primary.budget is not None and primary.budget != self.compare_at:
            raise ConfigError(
                f"primary.budget {primary.budget} is not compare_at ({self.compare_at}); the "
                "report takes the best at compare_at only"
            )
        if primary.measure == "generation":
            counting = [s.name for s in self.settings if not s.kind.counts_generations]
            if counting:
                raise ConfigError(
                    f"primary.measure 'generation': '{counting[0]}' does not count generations"
                )
        if self.family is None:
            return
        if len(self.family) > MAX_LIST:
            raise ConfigError(f"family has {len(self.family)} entries; the limit is {MAX_LIST}")
        compared = {frozenset(p) for p in self.pairs()}
        seen: set[frozenset[str]] = set()
        for a, b in self.family:
            if frozenset((a, b)) not in compared:
                raise ConfigError(f"family: [{a}, {b}] is not a compared pair (see 'compare')")
            if frozenset((a, b)) in seen:
                raise ConfigError(f"family: [{a}, {b}] is given twice")
            seen.add(frozenset((a, b)))

    def family_pairs(self) -> tuple[tuple[str, str], ...]:
        """The compared pairs (as :meth:`pairs` orders them) whose primary test is in the Holm
        family: ``family``'s, or every compared pair; none without a primary endpoint."""
        if self.primary is None:
            return ()
        if self.family is None:
            return self.pairs()
        chosen = {frozenset(p) for p in self.family}
        return tuple(p for p in self.pairs() if frozenset(p) in chosen)

    def pairs(self) -> tuple[tuple[str, str], ...]:
        """The pairs of settings the report compares: ``compare``, or every pair (in table
        order) of a study with at most :data:`ALL_PAIRS_UP_TO` settings."""
        if self.compare is not None:
            return self.compare
        if len(self.settings) > ALL_PAIRS_UP_TO:
            return ()
        names = [s.name for s in self.settings]
        return tuple((a, b) for i, a in enumerate(names) for b in names[i + 1 :])

    def setting(self, name: str) -> SettingSpec:
        """The setting called ``name``."""
        return next(s for s in self.settings if s.name == name)

    def env_kwargs_of(self, setting: SettingSpec) -> dict[str, Any]:
        """The env keyword arguments of ``setting``'s runs: the study's, then its own."""
        return {**self.env_kwargs, **setting.env_kwargs}

    def seeds_of(self, setting: SettingSpec) -> int:
        """How many runs ``setting`` has."""
        return setting.seeds if setting.seeds is not None else self.seeds

    def part(self, names: set[str]) -> StudySpec:
        """The study cut down to the settings ``names`` (a partial report's): the compared pairs
        of those only, and the transfer experiment only if every setting it names is kept."""
        transfer = self.transfer
        if transfer is not None:
            named = {*transfer.settings, *transfer.trained, *filter(None, [transfer.direct])}
            transfer = transfer if named <= names else None
        pairs = tuple(p for p in self.pairs() if set(p) <= names)
        family = self.family
        if family is not None:
            family = tuple(p for p in family if set(p) <= names)
        return replace(
            self,
            settings=tuple(s for s in self.settings if s.name in names),
            compare=pairs,
            family=family,
            transfer=transfer,
        )

    def quickened(self) -> StudySpec:
        """The ``--quick`` study: each setting's quick budget, at most ``quick.seeds`` seeds; its
        description (the report's header) says so before the full study's."""
        seeds = self.quick.seeds or self.seeds
        settings = []
        for s in self.settings:
            q = s.quickened()
            settings.append(replace(q, seeds=min(self.seeds_of(q), seeds)))
        description = (
            f"The quick variant (`--quick`): at most {seeds} seed(s) a setting and short budgets, "
            f"a smoke test of the study rather than its results. The full study: "
            f"{self.description.strip()}"
            if self.description.strip()
            else ""
        )
        return replace(
            self,
            name=f"{self.name}-quick",
            settings=tuple(settings),
            seeds=seeds,
            description=description,
        )

    def to_dict(self) -> dict[str, Any]:
        """The JSON-able form (``study.json`` keeps it)."""
        return to_dict(self)

    def identity(self) -> str:
        """A hash of what the runs depend on (env, seeds, each setting's algorithm, budget and
        env): an output folder holds the runs of one study only, while labels, the paper's
        numbers, the target, the compared pairs, the transfer experiment and the behaviour
        measures can change between report rewrites."""
        report_only = ("label", "paper", "quick")
        settings = [
            {k: v for k, v in to_dict(s).items() if k not in report_only}
            | {"seeds": self.seeds_of(s)}
            for s in self.settings
        ]
        data: dict[str, Any] = {"env": self.env, "settings": settings}
        if self.env_kwargs:  # studies from before study-level kwargs keep their identity
            data["env_kwargs"] = self.env_kwargs
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> StudySpec:
        """Build from a parsed study file; unknown keys fail naming the key."""
        return from_dict(cls, data)


def run_key(setting: str, seed: int) -> str:
    """A run's name in ``study.json``: ``<setting>/seed-<k>``."""
    return f"{setting}/seed-{seed}"


def run_folder(out: Path, setting: str, seed: int) -> Path:
    """A run's folder in the study folder ``out``."""
    return Path(out) / "runs" / run_key(setting, seed)


def bundled_studies() -> dict[str, Path]:
    """The studies shipped with the package, by name."""
    folder = resources.files("hyper_trainers.study") / "studies"
    return {Path(str(p)).stem: Path(str(p)) for p in folder.iterdir() if str(p).endswith(".yaml")}


def load_study(name_or_path: str) -> StudySpec:
    """A bundled study by name (``paper``) or a YAML/JSON study file."""
    bundled = bundled_studies()
    path = bundled.get(name_or_path, Path(name_or_path))
    if name_or_path not in bundled and not path.exists():
        raise ConfigError(
            f"no study file '{name_or_path}' (bundled studies: {', '.join(sorted(bundled))})"
        )
    return study_from_data(load_untrusted(path, "study file"), path)


def study_from_data(data: Any, path: str | Path) -> StudySpec:
    """The study a parsed study file holds; its shape is checked first, each problem in one
    line naming the file."""
    required = ", ".join(
        f.name
        for f in fields(StudySpec)
        if f.default is MISSING and f.default_factory is MISSING and f.init
    )
    if data is None:
        raise ConfigError(f"{path}: the study file is empty; a study needs at least {required}")
    if not isinstance(data, dict):
        kind = "a list" if isinstance(data, list) else f"{type(data).__name__} {data!r}"
        raise ConfigError(
            f"{path}: a study file holds a mapping of study keys ({required}, …), not {kind}"
        )
    missing = [name for name in required.split(", ") if name not in data]
    unknown = [k for k in data if k not in {f.name for f in fields(StudySpec)}]
    if missing and not unknown:
        raise ConfigError(f"{path}: the study has no '{missing[0]}' (a study needs {required})")
    for key in ("compare", "family"):
        pairs = data.get(key)
        if isinstance(pairs, list):
            _at_most_list(f"{path}: {key}", pairs, MAX_LIST)
    pilot = data.get("pilot")
    initializers = pilot.get("initializers") if isinstance(pilot, dict) else None
    if isinstance(initializers, list):
        _at_most_list(f"{path}: pilot.initializers", initializers, MAX_LIST)
    behaviour = data.get("behaviour")
    for key in ("centre_line", "route", "starts", "pictures"):  # before each entry is typed
        values = behaviour.get(key) if isinstance(behaviour, dict) else None
        if isinstance(values, list):
            _at_most_list(f"{path}: behaviour.{key}", values, MAX_LIST)
    settings = data.get("settings")
    if isinstance(settings, list):
        _at_most_list("settings", settings, MAX_SETTINGS)
        for index, setting in enumerate(settings):
            if not isinstance(setting, dict):
                raise ConfigError(
                    f"{path}: settings[{index}]: expected a mapping (name, algorithm, a budget), "
                    f"got {setting!r}"
                )
            name = setting.get("name", index)
            where = f"setting '{name}'" if isinstance(name, str) else f"settings[{index}]"
            absent = [k for k in ("name", "algorithm") if k not in setting]
            if absent:
                raise ConfigError(f"{path}: {where}: no '{absent[0]}'")
            try:
                from_dict(SettingSpec, setting)
            except ConfigError as error:
                text = str(error)
                prefix = "" if text.startswith(where) else f"{where}: "
                raise ConfigError(f"{path}: {prefix}{text}") from None
    try:
        return StudySpec.from_dict(data)
    except ConfigError as error:
        raise ConfigError(f"{path}: {error}") from None


def _at_most_list(key: str, values: list[Any], limit: int) -> None:
    if len(values) > limit:
        raise ConfigError(f"{key} has {len(values)} entries; the limit is {limit}")
