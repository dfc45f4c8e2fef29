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
    """Every connection gene of a list of genomes, concatenated, with its owner's index."""

    def __init__(self, genomes: Sequence[Genome]) -> None:
        counts = np.array([g.n_connections for g in genomes], np.int64)
        self.size = len(genomes)
        self.counts = counts
        self.owner = np.repeat(np.arange(len(genomes)), counts)
        self.innovations = np.concatenate([g.innovations for g in genomes])
        self.weights = np.concatenate([g.weights for g in genomes])
        self.activations = np.concatenate([g.target_activations for g in genomes])
        self.max_innovation = np.array(
            [g.innovations[-1] if g.n_connections else -1 for g in genomes], np.int64
        )

    def _sum(self, values: np.ndarray) -> np.ndarray:
        return np.bincount(self.owner, weights=values, minlength=self.size)


def distances(genome: Genome, pool: GenePool, c: Coefficients) -> np.ndarray:
    """δ between ``genome`` and each genome of ``pool`` (shape (len(pool),))."""
    n_ref = genome.n_connections
    if n_ref:
        pos = np.minimum(np.searchsorted(genome.innovations, pool.innovations), n_ref - 1)
        match = genome.innovations[pos] == pool.innovations
        matches = pool._sum(match)
        weight_diff = pool._sum(match * np.abs(pool.weights - genome.weights[pos]))
        act_diff = pool._sum(match & (pool.activations != genome.target_activations[pos]))
        own_excess = pool._sum(pool.innovations > genome.innovations[-1])
        ref_excess = n_ref - np.searchsorted(genome.innovations, pool.max_innovation, "right")
    else:
        matches = weight_diff = act_diff = np.zeros(pool.size)
        own_excess, ref_excess = pool.counts.astype(float), np.zeros(pool.size)
    excess = own_excess + ref_excess
    disjoint = (pool.counts - matches - own_excess) + (n_ref - matches - ref_excess)
    larger = np.maximum(pool.counts, n_ref)
    n = np.where(larger < c.normalize_below, 1.0, np.maximum(larger, 1))
    mean_weight = np.divide(weight_diff, matches, out=np.zeros(pool.size), where=matches > 0)
    return (
        c.excess * excess / n
        + c.disjoint * disjoint / n
        + c.weight * mean_weight
        + c.activation * act_diff
    )


def distance(first: Genome, second: Genome, c: Coefficients) -> float:
    """δ between two genomes."""
    return float(distances(first, GenePool([second]), c)[0])
