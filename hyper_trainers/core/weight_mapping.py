"""HyperNEAT's mapping from raw weight-function outputs to connection weights."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class WeightMapping:
    """Outputs with |w| below ``threshold`` are no connection (0); the rest are rescaled so that
    |w| in [threshold, 1] maps linearly onto [0, amplitude], keeping the sign.

    Raw outputs are first clipped to [-1, 1] (a CPPN's bipolar sigmoid output already is; a GP
    function need not be): +inf counts as 1 and -inf as -1, NaN (a GP function gone wrong) as 0.

    Attributes:
        threshold: expression threshold in [0, 1); the paper's HyperNEAT setting is 0.2.
        amplitude: the largest weight magnitude; 3.0 in the paper (Table 1).
    """

    threshold: float = 0.2
    amplitude: float = 3.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.threshold < 1.0:
            raise ValueError(f"weight threshold must be in [0, 1), got {self.threshold}")
        if not self.amplitude > 0.0:
            raise ValueError(f"weight amplitude must be positive, got {self.amplitude}")

    def __call__(self, raw: np.ndarray) -> np.ndarray:
        raw = np.asarray(raw, dtype=np.float64)
        w = np.clip(np.nan_to_num(raw, nan=0.0, posinf=1.0, neginf=-1.0), -1.0, 1.0)
        magnitude = np.abs(w)
        scaled = (magnitude - self.threshold) / (1.0 - self.threshold) * self.amplitude
        return np.where(magnitude > self.threshold, np.sign(w) * scaled, 0.0)
