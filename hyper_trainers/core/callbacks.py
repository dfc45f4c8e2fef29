"""Trainer callbacks beyond the run folder: optional TensorBoard scalars (``--tensorboard``).

Every column of a generation's ``metrics.csv`` row becomes a scalar ``metrics/<column>`` at step
= env steps so far, so evolution and PPO runs line up on the same x-axis in TensorBoard. The
writer is torch's ``SummaryWriter``, which needs the ``tensorboard`` package; without it the CLI
refuses ``--tensorboard`` with an install hint before anything is written.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hyper_trainers.core.rollout import Evaluation
from hyper_trainers.core.trainer import GenerationRecord, Trainer


class TensorBoardCallback:
    """A Trainer callback writing each generation's metrics as TensorBoard scalars."""

    def __init__(self, log_dir: Path) -> None:
        from torch.utils.tensorboard import SummaryWriter

        self.writer = SummaryWriter(log_dir=str(log_dir))

    @staticmethod
    def check() -> type[TensorBoardCallback]:
        """The class, if TensorBoard logging is possible here; else a one-line ValueError."""
        try:
            import tensorboard  # noqa: F401
            from torch.utils.tensorboard import SummaryWriter  # noqa: F401
        except ImportError:
            raise ValueError(
                "--tensorboard needs torch and tensorboard: pip install 'vivae-hyper[tensorboard]'"
            ) from None
        return TensorBoardCallback

    def record(self, row: dict[str, Any], step: int) -> None:
        for key, value in row.items():
            if isinstance(value, (int, float)) and key != "env_steps":
                self.writer.add_scalar(f"metrics/{key}", value, step)
        self.writer.flush()

    def on_generation(
        self, trainer: Trainer, record: GenerationRecord, evaluation: Evaluation
    ) -> None:
        self.record(record.as_row(), record.env_steps)

    def close(self) -> None:
        self.writer.close()
