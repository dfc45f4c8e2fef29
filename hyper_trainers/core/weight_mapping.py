"""HyperNEAT's mapping from raw weight-function outputs to connection weights."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

#: how raw outputs are brought into [-1, 1] before the threshold
SQUASHES = ("clip", "tanh")


@dataclass(frozen=True)
class WeightMapping:
    """Outputs with |w| below ``threshold`` are no connection (0); the rest are rescaled so that
    |w| in [threshold, 1] maps linearly onto [0, amplitude], keeping the sign.

    Raw outputs are first brought into [-1, 1] (a CPPN's bipolar sigmoid output already is; a GP
    function need not be): ``squash="clip"`` clips them (the paper does not say; our default),
    ``"tanh"`` squashes them smoothly, so that a GP function's whole range still orders its
    weights. NaN becomes 0 (no connection); +inf and -inf become +1 and -1, the full amplitude.

    Attributes:
        threshold: expression threshold in [0, 1); the paper's HyperNEAT setting is 0.2.
        amplitude: the largest weight magnitude; 3.0 in the paper (Table 1).
        squash: ``clip`` or ``tanh``.
    """

    threshold: float = 0.2
    amplitude: float = 3.0
    squash: Literal["clip", "tanh"] = "clip"

    def __post_init__(self) -> None:
        if self.squash not in SQUASHES:
            raise ValueError(
                f"weight squash must be one of {', '.join(SQUASHES)}, got {self.squash!r}"
            )
        if not 0.0 <= self.threshold < 1.0:
            raise ValueError(f"weight threshold must be in [0, 1), got {self.threshold}")
        if not self.amplitude > 0.0:
            raise ValueError(f"weight amplitude must be positive, got {self.amplitude}")

    def __call__(self, raw: np.ndarray) -> np.ndarray:
        raw = np.asarray(raw, dtype=np.float64)
        finite = np.nan_to_num(raw, nan=0.0, posinf=1.0, neginf=-1.0)
        w = np.tanh(finite) if self.squash == "tanh" else np.clip(finite, -1.0, 1.0)
        if self.squash == "tanh":  # tanh(±1) would lose the infinities' full amplitude
            w = np.where(np.isinf(raw), np.sign(raw), w)
        magnitude = np.abs(w)
        scaled = (magnitude - self.threshold) / (1.0 - self.threshold) * self.amplitude
        return np.where(magnitude > self.threshold, np.sign(w) * scaled, 0.0)
