"""Helpers shared by the hyper_trainers tests (a unique module name: tests are not packages)."""

from __future__ import annotations

import csv
from pathlib import Path

import gymnasium as gym
import pytest


def vivae_available() -> bool:
    try:
        import vivae_gym  # noqa: F401

        gym.make("ViVAE-Road-v0").close()
    except Exception:
        return False
    return True


requires_vivae = pytest.mark.skipif(not vivae_available(), reason="ViVAE-Road-v0 not available")


#: The metrics.csv columns the issue requires (at least).
REQUIRED_METRIC_COLUMNS = frozenset(
    "generation best_fitness mean_fitness median_fitness best_so_far evaluations env_steps "
    "wall_time_s".split()
)


def metrics(folder: Path) -> list[dict[str, str]]:
    """A run's metrics.csv without its wall-time column (the only one allowed to differ)."""
    with open(folder / "metrics.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    for row in rows:
        row.pop("wall_time_s")
    return rows
