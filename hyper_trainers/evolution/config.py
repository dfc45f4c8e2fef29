"""The one typed config of an evolution run, as the CLI, config files and ``config.json`` see it.

Sections mirror the parts of a run: ``env`` (the config every run kind shares,
:class:`~hyper_trainers.runs.config.EnvConfig`), ``substrate``, ``algorithm`` (its own options
sit next to ``name`` and ``pop_size`` and are checked by the chosen algorithm's ``Config``),
``evaluator``, and the top-level budget and seed.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field, fields, replace
from typing import Any, Literal

from hyper_trainers.algorithms import ALGORITHMS
from hyper_trainers.core.activations import ACTIVATIONS
from hyper_trainers.core.bounds import MAX_ENV_STEPS, MAX_GENERATIONS, at_most
from hyper_trainers.core.evaluators import EVALUATORS
from hyper_trainers.core.evaluators.base import OPTION_NAMES, EvaluatorOptions
from hyper_trainers.core.typed_config import ConfigError, from_dict, to_dict
from hyper_trainers.runs.config import (
    EnvConfig,
    HeldoutSet,
    at_least,
    check_heldout,
    check_logger_names,
)


@dataclass(frozen=True)
class SubstrateConfig:
    """Attributes:
    hidden: neurons in the generic substrate's hidden layer (0 = none; ignored for ViVAE).
    recurrent: connect every neuron to every neuron in the generic substrate.
    coordinates: ``polar`` (the paper) or ``cartesian`` coordinates for the ViVAE substrate.
    normalize_observations: rescale finite-bounded Box observations to [-1, 1].
    activation: the neurons' activation (see ``hyper_trainers.core.activations``).
    weight_threshold: HyperNEAT expression threshold for indirect encodings.
    weight_amplitude: HyperNEAT weight amplitude for indirect encodings.
    weight_squash: how raw weight-function outputs reach [-1, 1] before the threshold:
        ``clip`` or ``tanh`` (see ``hyper_trainers.core.weight_mapping``).
    """

    hidden: int = 0
    recurrent: bool = False
    coordinates: Literal["polar", "cartesian"] = "polar"
    normalize_observations: bool = False
    activation: str = "bipolar_sigmoid"
    weight_threshold: float = 0.2
    weight_amplitude: float = 3.0
    weight_squash: Literal["clip", "tanh"] = "clip"

    def __post_init__(self) -> None:
        at_least("substrate.hidden", self.hidden, 0)
        if self.activation not in ACTIVATIONS:
            raise ConfigError(
                f"substrate.activation: unknown '{self.activation}'; "
                f"choose one of {', '.join(ACTIVATIONS)}"
            )
        if not 0.0 <= self.weight_threshold < 1.0:
            raise ConfigError(
                f"substrate.weight_threshold must be in [0, 1), got {self.weight_threshold}"
            )
        if not self.weight_amplitude > 0:
            raise ConfigError(
                f"substrate.weight_amplitude must be positive, got {self.weight_amplitude}"
            )


@dataclass(frozen=True)
class EvaluatorConfig:
    """Attributes: see ``hyper_trainers.core.evaluators.EvaluatorOptions``; ``name`` picks one of
    ``EVALUATORS`` (``auto``: serial unless a probe predicts the process evaluator faster)."""

    name: str = "auto"
    workers: int | None = None
    chunk_size: int | None = None
    ray_address: str | None = None
    max_retries: int = 3

    def __post_init__(self) -> None:
        if self.name not in EVALUATORS:
            raise ConfigError(
                f"evaluator.name: unknown '{self.name}'; choose one of {', '.join(EVALUATORS)}"
            )
        at_least("evaluator.workers", self.workers, 1)
        at_least("evaluator.chunk_size", self.chunk_size, 1)
        at_least("evaluator.max_retries", self.max_retries, 0)

    def options(self) -> EvaluatorOptions:
        """The evaluator's options: this section but its ``name``."""
        return EvaluatorOptions(**{key: getattr(self, key) for key in OPTION_NAMES})


#: the hyper-train flags that set an evaluator option (the others: --set evaluator.KEY=VALUE)
EVALUATOR_FLAGS = {"workers": "--workers", "ray_address": "--ray-address"}


def check_evaluator_options(evaluator: EvaluatorConfig) -> None:
    """Refuse an evaluator option the chosen evaluator would ignore (a new run's config; a
    saved run's is not re-checked, so every run folder still resumes): one set to other than
    its default that the evaluator's class does not declare in its ``option_names``."""
    chosen = EVALUATORS[evaluator.name]
    options = evaluator.options()
    for option in fields(options):
        value = getattr(options, option.name)
        if value != option.default and option.name not in chosen.option_names:
            raise ConfigError(_unread_option(option.name, evaluator.name))


def _unread_option(option: str, name: str) -> str:
    """The one line refusing ``option`` beside ``--evaluator name``, naming the evaluators
    that read it."""
    key = f"evaluator.{option}"
    what = f"{EVALUATOR_FLAGS[option]} ({key})" if option in EVALUATOR_FLAGS else key
    readers = [other for other, cls in EVALUATORS.items() if option in cls.option_names]
    if len(readers) == 1:
        return (
            f"{what} is read by --evaluator {readers[0]} only, not '{name}'; "
            f"add --evaluator {readers[0]} or drop it"
        )
    # each option has a reader (tests/hyper_trainers/core/test_evaluators.py)
    *others, last = readers
    return (
        f"{what} is unused by --evaluator {name}, which evaluates {EVALUATORS[name].evaluates}; "
        f"drop it or choose --evaluator {', '.join(others)} or {last}"
    )


@dataclass(frozen=True)
class AlgorithmConfig:
    """``name`` (one of ``ALGORITHMS``), ``pop_size`` (None = the algorithm's default) and the
    algorithm's own options (a dataclass instance of ``ALGORITHMS[name].Config``)."""

    name: str = "cmaes"
    pop_size: int | None = None
    options: Any = None

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> AlgorithmConfig:
        data = dict(data or {})
        name = data.pop("name", "cmaes")
        if not isinstance(name, str) or name not in ALGORITHMS:
            raise ConfigError(
                f"algorithm.name: unknown '{name}'; choose one of {', '.join(ALGORITHMS)}"
            )
        pop_size = data.pop("pop_size", None)
        if pop_size is not None and (isinstance(pop_size, bool) or not isinstance(pop_size, int)):
            raise ConfigError(f"algorithm.pop_size: expected an integer, got {pop_size!r}")
        at_least("algorithm.pop_size", pop_size, 2)
        option_cls = ALGORITHMS[name].Config
        allowed = {"name", "pop_size", *option_cls.__dataclass_fields__}
        unknown = [k for k in data if k not in allowed]
        if unknown:
            raise ConfigError(
                f"unknown key 'algorithm.{unknown[0]}'; allowed keys for '{name}': "
                f"{', '.join(sorted(allowed))}"
            )
        return cls(name, pop_size, from_dict(option_cls, data, where="algorithm."))

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "pop_size": self.pop_size, **to_dict(self.options)}


@dataclass(frozen=True)
class TrainConfig:
    """A whole run. Attributes besides the sections:
    generations: generation budget (None = unlimited; another budget must be set).
    max_env_steps: env-step budget over the whole run.
    target: stop once the best fitness reaches this.
    seed: the run seed; every random draw of the run derives from it.
    out: the run folder (None = ``runs/<algo>-<env>-s<seed>-<time>``).
    log: loggers mirroring each generation (``tensorboard``, ``wandb``; see
        :mod:`hyper_trainers.core.callbacks`); not part of the run's identity.
    heldout: name → episodes selection never sees (:class:`~hyper_trainers.runs.config.
        HeldoutSet`), on which each generation's best controllers are scored for metrics.csv's
        ``heldout_<name>_…`` columns; their env steps count in no budget.
    heldout_top: how many of a generation's best are scored on them (their median is a
        column; at most the population).
    """

    env: EnvConfig = field(default_factory=EnvConfig)
    substrate: SubstrateConfig = field(default_factory=SubstrateConfig)
    algorithm: AlgorithmConfig = field(default_factory=lambda: AlgorithmConfig.from_dict({}))
    evaluator: EvaluatorConfig = field(default_factory=EvaluatorConfig)
    generations: int | None = 50
    max_env_steps: int | None = None
    target: float | None = None
    seed: int = 0
    out: str | None = None
    log: tuple[str, ...] = ()
    heldout: dict[str, HeldoutSet] = field(default_factory=dict)
    heldout_top: int = 5

    def __post_init__(self) -> None:
        check_logger_names(self.log)
        check_heldout(self.heldout, self.heldout_top)
        at_least("generations", self.generations, 1)
        at_most("generations", self.generations, MAX_GENERATIONS)
        at_least("max_env_steps", self.max_env_steps, 1)
        at_most("max_env_steps", self.max_env_steps, MAX_ENV_STEPS)
        at_least("seed", self.seed, 0)
        if self.generations is None and self.max_env_steps is None and self.target is None:
            raise ConfigError("set at least one budget: generations, max_env_steps or target")

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> TrainConfig:
        """Build from a plain dict (a parsed config file plus overrides); unknown keys fail."""
        data = dict(data or {})
        algorithm = data.pop("algorithm", None)
        if algorithm is not None and not isinstance(algorithm, dict):
            raise ConfigError(f"algorithm: expected a mapping, got {algorithm!r}")
        config = from_dict(cls, data)
        return replace(config, algorithm=AlgorithmConfig.from_dict(algorithm))

    def to_dict(self) -> dict[str, Any]:
        """The JSON/YAML-able form; ``TrainConfig.from_dict(c.to_dict()) == c``."""
        out = to_dict(replace(self, algorithm=AlgorithmConfig()))
        out["algorithm"] = self.algorithm.to_dict()
        return out


#: budget keys a resumed run may change; everything else must match the checkpoint's run
BUDGET_KEYS = ("generations", "max_env_steps", "target", "out")


#: keys that change what a run reports, not the run: outside its identity too
REPORTING_KEYS = ("log",)


#: keys added after runs were made, each with the values that mean "as before it existed":
#: a run whose key holds one of them keeps the identity it had, so a run from before the key
#: resumes (section, key, values that are left out of the hash)
LATER_KEYS: tuple[tuple[str, str, tuple[Any, ...]], ...] = (
    ("env", "robots", ("first",)),
    ("substrate", "weight_squash", ("clip",)),
    ("env", "measures", (None, [])),  # a resumed run from before measures has []
    ("env", "descriptors", (None, [])),  # none collected: the run as before descriptors
    ("algorithm", "leo", (False,)),
    ("algorithm", "leo_threshold", (0.1,)),
    ("algorithm", "leo_seed", (False,)),
)


def run_identity(config: TrainConfig) -> str:
    """A hash of everything but the budget: a checkpoint continues only the run it came from."""
    data = {k: v for k, v in config.to_dict().items() if k not in BUDGET_KEYS + REPORTING_KEYS}
    for section, key, before in LATER_KEYS:
        if key in data[section] and data[section][key] in before:
            del data[section][key]
    if not data["heldout"]:  # runs from before held-out episodes
        del data["heldout"], data["heldout_top"]
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]
