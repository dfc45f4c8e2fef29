"""What every kind of run (evolution, the PPO baseline) offers the tools that start and read runs.

The train API, the study and the CLI see a run only through these: a :class:`RunKind` turns a
config into an opened :class:`Run` (validated, its folder claimed), resumes one, or replays one
from its folder; :class:`RunResult` is what a finished run reports. The registry of kinds is
:data:`hyper_trainers.training.RUN_KINDS`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from hyper_trainers.core.trainer import GenerationRecord
from hyper_trainers.runs.config import HeldoutSet
from hyper_trainers.runs.replay import ReplayParts

#: where a run reports what a user would want to read (the run folder, notices, progress)
Say = Callable[[str], None]


def quiet(_: str) -> None:
    """A :data:`Say` that says nothing."""


@dataclass(frozen=True)
class RunResult:
    """A finished (or budget-ended) run.

    Attributes:
        out: the run folder.
        best_fitness: the best fitness so far (None: none scored, or not finite).
        best_at: where the best was scored, as the run counts (``generation 12``,
            ``evaluation 4, 50000 steps``).
        stop_reason: the budget that ended the run (``generations``, ``target_fitness``,
            ``env_steps``, ``timesteps``).
        records: the rows of ``metrics.csv``.
        evaluations: episodes or individuals scored over the whole run.
        env_steps: env steps over the whole run.
        wall_time_s: the run's wall time (over all its sessions, for a resumed run).
        files: the run folder's main files, for a summary.
        best: the best candidate (evolution; None for PPO).
        description: the best's readable form, if its encoding has one (HyperGP's CPPFs).
    """

    out: Path
    best_fitness: float | None
    best_at: str
    stop_reason: str
    records: tuple[GenerationRecord, ...]
    evaluations: int
    env_steps: int
    wall_time_s: float
    files: tuple[str, ...]
    best: Any = None
    description: str | None = None


class ClosesOnExit:
    """``with run:`` closes the run on leaving the block."""

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> Any:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()


class Run(Protocol):
    """An opened run: validated, its folder claimed (released by :meth:`close`, or on leaving
    a ``with`` block)."""

    config: Any
    out: Path

    @property
    def generation(self) -> int:
        """Rows of ``metrics.csv`` so far (a resumed run's generations done; 0 when new)."""
        ...

    def train(self, callbacks: Sequence[Any] = ()) -> RunResult:
        """Train to the budget; ``callbacks`` see each generation (evolution: ``on_generation
        (trainer, record, evaluation)``). Ctrl-C propagates with the folder consistent."""
        ...

    def close(self) -> None:
        """Release the folder and whatever the run holds (worker processes)."""


class RunKind(Protocol):
    """One kind of run, known by the algorithms it trains with.

    Attributes:
        name: the kind's name (``evolution``, ``ppo``).
        title: its name in messages (``PPO``).
        config_type: its typed run config (``TrainConfig``, ``PPORunConfig``).
        algorithms: the ``algorithm.name`` values this kind runs.
        resumable: a stopped run continues from its checkpoint (PPO's restart).
        counts_generations: ``metrics.csv``'s rows are generations (PPO's are evaluations
            every so many env steps).
        has_genotype: its controllers are genotypes (the transfer experiment, ``show``).
    """

    # read-only, so that a kind's class attributes (``config_type = TrainConfig``) conform
    @property
    def name(self) -> str: ...
    @property
    def title(self) -> str: ...
    @property
    def config_type(self) -> type: ...
    @property
    def algorithms(self) -> tuple[str, ...]: ...
    @property
    def resumable(self) -> bool: ...
    @property
    def counts_generations(self) -> bool: ...
    @property
    def has_genotype(self) -> bool: ...

    @property
    def summaries(self) -> Mapping[str, str]:
        """Each of its algorithms' one-line description (``--help``)."""
        ...

    def options(self, algorithm: str) -> type:
        """The dataclass of ``algorithm``'s own options (``algorithm.<option>`` keys)."""
        ...

    def budget(self, generations: int | None, env_steps: int | None) -> dict[str, Any]:
        """The config keys of a budget of ``generations`` or ``env_steps`` (a study's)."""
        ...

    def config_from_dict(self, data: Mapping[str, Any]) -> Any:
        """The kind's typed config from plain data (a file, flags, a study); ConfigError."""

    def check(self, config: Any) -> Any:
        """Validate ``config`` as :meth:`open` would, writing and claiming nothing; returns it
        with every default the run resolves (from its env, its algorithm) filled in, as the
        run's ``config.json`` records it."""

    def open(self, config: Any, *, checkpoint_every: int | None, say: Say) -> Run:
        """A new run in ``config.out``, refused if the folder holds anything."""
        ...

    def resume(
        self,
        folder: Path,
        *,
        budget: Mapping[str, Any],
        checkpoint_every: int | None,
        say: Say,
    ) -> Run:
        """The run in ``folder``, to continue; ``budget``: new values of its budget keys."""
        ...

    def replay(
        self, folder: Path, generation: int | None, episodes: HeldoutSet | None = None
    ) -> ReplayParts:
        """What replaying the run's best (or generation ``generation``'s best) needs; on
        ``episodes`` (its env kwargs over the run's, its seeds) instead of those it was scored
        on, if given."""
        ...
