"""Behaviour descriptors: what an episode did, as a few bounded numbers, beside how well.

Quality-diversity search (novelty search, MAP-Elites) compares controllers by their behaviour,
not only by their fitness. The contract is the fitness's own: a descriptor is an ``info`` key
the env reports, read at the episode's end (mean over a team's robots, then over an
individual's episodes), and the env declares which keys are descriptors and their ranges in its
``descriptors`` trait (``{name: (low, high)}``, :mod:`hyper_trainers.core.traits`). A run picks
some with ``env.descriptors``; :func:`resolve_descriptors` checks them against the env before
the run starts. A value may leave its range (ViVAE's ``progress`` on a shortcut): the range is
what an archive's grid spans, and :meth:`DescriptorSpace.clip` puts a value on its edge.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from hyper_trainers.core.typed_config import ConfigError


@dataclass(frozen=True)
class DescriptorSpace:
    """The descriptors a run collects, in order, with their ranges.

    Attributes:
        names: the descriptors (info keys), the columns of ``Evaluation.descriptors``.
        low: ``(D,)`` each one's lower bound.
        high: ``(D,)`` each one's upper bound (above ``low``).
    """

    names: tuple[str, ...] = ()
    low: tuple[float, ...] = ()
    high: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if not len(self.names) == len(self.low) == len(self.high):
            raise ValueError("a descriptor space needs one low and one high per name")

    def clip(self, values: np.ndarray) -> np.ndarray:
        """``(..., D)`` descriptors put in their ranges (NaN stays NaN)."""
        return np.clip(values, np.asarray(self.low), np.asarray(self.high))

    def normalised(self, values: np.ndarray) -> np.ndarray:
        """``(..., D)`` descriptors clipped and scaled to [0, 1] each, what a distance between
        behaviours compares (a px position and a share would otherwise weigh apart)."""
        low, high = np.asarray(self.low), np.asarray(self.high)
        return (self.clip(values) - low) / (high - low)


def resolve_descriptors(
    names: tuple[str, ...] | None,
    declared: Mapping[str, tuple[float, float]],
    reported: set[str],
    env_id: str,
    absent: Mapping[str, str] | None = None,
) -> DescriptorSpace:
    """The run's descriptors: ``names`` (None or empty: none), each declared by the env (its
    ``descriptors`` trait), with a finite range low < high, and reported in its info
    (``reported``: the info keys it reports); else a ConfigError naming the first problem
    (why the env does not report a key, when its ``absent_info`` says)."""
    if not names:
        return DescriptorSpace()
    for name in names:
        if absent and name in absent:
            raise ConfigError(
                f"env.descriptors: '{name}' is not reported by this env: {absent[name]}"
            )
    if not declared:
        raise ConfigError(
            f"env.descriptors: env '{env_id}' declares no behaviour descriptors (its "
            "'descriptors' trait: {name: (low, high)}); see docs/quality_diversity.md"
        )
    low, high = [], []
    for name in names:
        if name not in declared:
            known = ", ".join(declared)
            raise ConfigError(
                f"env.descriptors: '{name}' is not a descriptor of env '{env_id}' (it "
                f"declares: {known})"
            )
        a, b = declared[name]
        if not (math.isfinite(a) and math.isfinite(b) and a < b):
            raise ConfigError(
                f"env.descriptors: env '{env_id}' declares '{name}' with the range "
                f"[{a}, {b}]; a range must be finite with low < high"
            )
        if name not in reported:
            raise ConfigError(
                f"env.descriptors: env '{env_id}' declares '{name}' but does not report it "
                "in its info"
            )
        low.append(float(a))
        high.append(float(b))
    return DescriptorSpace(tuple(names), tuple(low), tuple(high))


__all__ = ["DescriptorSpace", "resolve_descriptors"]
