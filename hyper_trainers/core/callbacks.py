"""Logging where researchers look, beside metrics.csv: TensorBoard and Weights & Biases.

``log: [tensorboard, wandb]`` (``hyper-train --log NAME``) adds a logger per name to a run. Each
generation (a PPO run: each evaluation) every logger gets the row of ``metrics.csv`` (the
algorithm's own columns included: species and δ_t for NEAT, tree sizes for HyperGP) as scalars
``metrics/<column>`` (``env_steps`` too), and the population's fitness as a histogram
``population/fitness``, all at step = env steps so far, so evolution and PPO runs line up on
one x-axis. metrics.csv stays the record: a logger only mirrors it.

* ``tensorboard``: torch's ``SummaryWriter`` into ``RUN/tensorboard`` (the ``tensorboard``
  extra: torch and tensorboard), with the resolved config as a text summary ``config``. PPO
  runs also get SB3's own TensorBoard scalars there.
* ``wandb``: a W&B run named after the run folder, holding the resolved config, its files under
  ``RUN/wandb`` (the ``wandb`` extra). ``WANDB_MODE=offline`` keeps it on disk; a resumed run
  continues the same W&B run.

A logger whose package is missing is refused with an install hint before anything is written,
and so is ``wandb`` with a ``WANDB_MODE`` W&B does not know or, online, without a login (no
API key, no terminal to ask for one).
"""

from __future__ import annotations

import hashlib
import importlib
import json
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from hyper_trainers.core.rollout import Evaluation
from hyper_trainers.core.trainer import GenerationRecord, Trainer
from hyper_trainers.core.typed_config import ConfigError


class Logger(Protocol):
    """A Trainer callback mirroring each generation somewhere; closed at the end of the run."""

    def on_generation(
        self, trainer: Trainer | None, record: GenerationRecord, evaluation: Evaluation | None
    ) -> None: ...

    def close(self) -> None: ...


def _scalars(record: GenerationRecord) -> dict[str, float]:
    return {
        f"metrics/{key}": float(value)
        for key, value in record.as_row().items()
        if isinstance(value, (int, float))
    }


def _population(evaluation: Evaluation | None) -> np.ndarray | None:
    if evaluation is None:
        return None
    fitness = np.asarray(evaluation.fitness, dtype=float).ravel()
    fitness = fitness[np.isfinite(fitness)]
    return fitness if fitness.size else None


def _importable(module: str) -> bool:
    try:
        importlib.import_module(module)
    except ImportError:
        return False
    return True


class TensorBoardCallback:
    """Scalars and the population histogram as TensorBoard events in ``out/tensorboard``, and
    the resolved config as a text summary ``config`` (config.json's ``config``, as JSON)."""

    name = "tensorboard"

    def __init__(self, out: Path, config: Mapping[str, Any] | None = None) -> None:
        from torch.utils.tensorboard import SummaryWriter

        self.writer = SummaryWriter(log_dir=str(Path(out) / "tensorboard"))
        resolved = dict((config or {}).get("config", {}))
        if resolved:  # indented: TensorBoard's text is Markdown, and this a code block
            text = json.dumps(resolved, indent=2, sort_keys=True, default=str)
            self.writer.add_text("config", "\n".join(f"    {line}" for line in text.splitlines()))

    @staticmethod
    def check() -> None:
        missing = [name for name in ("torch", "tensorboard") if not _importable(name)]
        if missing:
            raise ConfigError(
                f"log: tensorboard needs torch and tensorboard, and {' and '.join(missing)} "
                f"{'is' if len(missing) == 1 else 'are'} missing: "
                "pip install 'vivae-hyper[tensorboard]'"
            )

    def on_generation(
        self, trainer: Trainer | None, record: GenerationRecord, evaluation: Evaluation | None
    ) -> None:
        for key, value in _scalars(record).items():
            self.writer.add_scalar(key, value, record.env_steps)
        population = _population(evaluation)
        if population is not None:
            self.writer.add_histogram("population/fitness", population, record.env_steps)
        self.writer.flush()

    def close(self) -> None:
        self.writer.close()


#: the values of ``WANDB_MODE`` that W&B takes
WANDB_MODES = ("online", "offline", "disabled", "dryrun", "run", "shared")


def _wandb_can_log_in() -> bool:
    """Whether ``wandb.init`` online would find credentials (an API key in ``WANDB_API_KEY``
    or from ``wandb login``) or could ask for them on a terminal. True where this version of
    wandb does not tell (its own error then stands)."""
    if os.environ.get("WANDB_API_KEY") or sys.stdin is not None and sys.stdin.isatty():
        return True
    try:
        from wandb.sdk.lib.wbauth import authenticate_session

        host = os.environ.get("WANDB_BASE_URL", "https://api.wandb.ai")
        found = authenticate_session(
            host=host, source="hyper-train", prompt=False, update_session=False
        )
    except Exception:  # noqa: BLE001 - an internal API of wandb: unknown means "try"
        return True
    return found is not None


class WandbCallback:
    """Scalars and the population histogram in a W&B run (``out/wandb``), one per run folder:
    its id is derived from the folder and the run's identity, so a resumed run continues it."""

    name = "wandb"

    def __init__(self, out: Path, config: Mapping[str, Any] | None = None) -> None:
        import wandb

        out = Path(out)
        (out / "wandb").mkdir(parents=True, exist_ok=True)
        key = f"{out.resolve()}:{(config or {}).get('run', '')}"
        self._wandb = wandb
        self._run = wandb.init(
            project="vivae-hyper",
            name=out.name,
            id=hashlib.sha256(key.encode()).hexdigest()[:16],
            resume="allow",
            dir=str(out),
            config=dict((config or {}).get("config", {})),
            reinit="create_new",
        )

    @staticmethod
    def check() -> None:
        """The package, ``WANDB_MODE`` and, online, a login: W&B would otherwise fail in
        ``wandb.init``, after the run folder is made."""
        try:
            import wandb  # noqa: F401
        except ImportError:
            raise ConfigError("log: wandb needs wandb: pip install 'vivae-hyper[wandb]'") from None
        mode = os.environ.get("WANDB_MODE", "online")
        if mode not in WANDB_MODES:
            raise ConfigError(
                f"log: wandb: WANDB_MODE={mode} is not a W&B mode; choose one of "
                f"{', '.join(WANDB_MODES)} (offline keeps the run on disk)"
            )
        if mode in ("online", "run", "shared") and not _wandb_can_log_in():
            raise ConfigError(
                "log: wandb has no login (no API key, and no terminal to ask for one): run "
                "`wandb login` or set WANDB_API_KEY, or WANDB_MODE=offline to keep the run on disk"
            )

    def on_generation(
        self, trainer: Trainer | None, record: GenerationRecord, evaluation: Evaluation | None
    ) -> None:
        data: dict[str, Any] = dict(_scalars(record))
        population = _population(evaluation)
        if population is not None:
            # wandb.Histogram takes an array (it calls np.histogram); its hint says Sequence
            data["population/fitness"] = self._wandb.Histogram(population)  # type: ignore[arg-type]
        self._run.log(data, step=record.env_steps)

    def close(self) -> None:
        self._run.finish()


#: logger name → class (``log:`` in a run config, ``hyper-train --log NAME``)
LOGGERS: dict[str, Any] = {"tensorboard": TensorBoardCallback, "wandb": WandbCallback}


def check_loggers(names: Sequence[str]) -> None:
    """Refuse an unknown logger, or one whose package is not installed (ConfigError)."""
    for name in names:
        if name not in LOGGERS:
            raise ConfigError(f"log: unknown logger '{name}'; choose from {', '.join(LOGGERS)}")
        LOGGERS[name].check()


def make_loggers(names: Sequence[str], out: Path, config: Mapping[str, Any]) -> list[Logger]:
    """One logger per name for the run in ``out`` (``config``: its config.json)."""
    check_loggers(names)
    made: list[Logger] = []
    try:
        for name in names:
            made.append(LOGGERS[name](out, config))
    except BaseException:
        for logger in made:
            logger.close()
        raise
    return made
