"""The compatibility distance, with the paper's activation term:

δ = C1·E/N + C2·D/N + C3·W̄ + C_ACT·A

E and D count excess and disjoint connection genes, W̄ is the mean absolute weight difference of
matching genes (disabled ones included), A counts matching genes whose output nodes have different
activation functions (Buk et al. 2009, §3.4), and N is the larger genome's gene count, or 1 when
both have fewer than ``normalize_below`` genes (Stanley & Miikkulainen 2002, §3.3).

:func:`distances` measures one genome against a whole population at once: the population's genes
are flattened once per generation (:class:`GenePool`) and matched with ``searchsorted``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hyper_trainers.neat.config import NEATConfig
from hyper_trainers.neat.genome import Genome


@dataclass(frozen=True)
class Coefficients:
    excess: float
    disjoint: float
    weight: float
    activation: float
    normalize_below: int

    @classmethod
    def from_config(cls, config: NEATConfig) -> Coefficients:
        return cls(
            config.excess_coefficient,
            config.disjoint_coefficient,
            config.weight_coefficient,
            config.activation_coefficient,
            config.normalize_below,
        )


class GenePool:
    """Every connection gene of a list of genomes, concatenated in genome order."""

    def __init__(self, genomes: Sequence[Genome]) -> None:
        counts = np.array([g.n_connections for g in genomes], np.int64)
        self.size = len(genomes)
        self.counts = counts
        self.starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
        self.innovations = np.concatenate([g.innovations for g in genomes])
        self.weights = np.concatenate([g.weights for g in genomes])
        self.activations = np.concatenate([g.target_activations for g in genomes])
        self.max_innovation = np.array(
            [g.innovations[-1] if g.n_connections else -1 for g in genomes], np.int64
        )
        self._owner = (
            None if counts.min(initial=1) > 0 else np.repeat(np.arange(len(counts)), counts)
        )

    def sums(self, columns: np.ndarray) -> np.ndarray:
        """Per-genome sums of each row of ``columns`` (k, genes) → (k, genomes)."""
        if self._owner is None:  # one reduceat for all rows (it cannot sum empty segments)
            return np.add.reduceat(columns, self.starts, axis=1)
        return np.stack([np.bincount(self._owner, r, self.size) for r in columns])


def distances(genome: Genome, pool: GenePool, c: Coefficients) -> np.ndarray:
    """δ between ``genome`` and each genome of ``pool`` (shape (len(pool),))."""
    n_ref, ref = genome.n_connections, genome.innovations
    columns = np.zeros((4, pool.innovations.size))
    if n_ref:
        pos = np.searchsorted(ref, pool.innovations)
        np.minimum(pos, n_ref - 1, out=pos)
        match = ref[pos] == pool.innovations
        columns[0] = match
        np.multiply(match, np.abs(pool.weights - genome.weights[pos]), out=columns[1])
        columns[2] = match & (pool.activations != genome.target_activations[pos])
        columns[3] = pool.innovations > ref[-1]
    else:
        columns[3] = 1.0
    matches, weight_diff, act_diff, own_excess = pool.sums(columns)
    ref_excess = n_ref - np.searchsorted(ref, pool.max_innovation, "right")
    excess = own_excess + ref_excess
    disjoint = (pool.counts - matches - own_excess) + (n_ref - matches - ref_excess)
    larger = np.maximum(pool.counts, n_ref)
    n = np.where(larger < c.normalize_below, 1.0, larger)
    mean_weight = weight_diff / np.maximum(matches, 1.0)
    return (
        c.excess * excess / n
        + c.disjoint * disjoint / n
        + c.weight * mean_weight
        + c.activation * act_diff
    )


def distance(first: Genome, second: Genome, c: Coefficients) -> float:
    """δ between two genomes."""
    return float(distances(first, GenePool([second]), c)[0])
