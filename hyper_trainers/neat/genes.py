"""NEAT's genes: node genes (input, bias, output, hidden) and connection genes.

A :class:`~hyper_trainers.neat.genome.Genome` stores its genes column-wise in numpy arrays (the
operators and the distance work on whole columns); these classes are the one-gene view that
``Genome.node_genes``/``connection_genes`` return and that tests and readers build genomes from.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


class NodeKind(IntEnum):
    """What a node is. Inputs and the bias (an input fixed at 1.0) are never link targets."""

    INPUT = 0
    BIAS = 1
    OUTPUT = 2
    HIDDEN = 3


@dataclass(frozen=True)
class NodeGene:
    """A node: its key (unique in the run), kind and activation function name."""

    key: int
    kind: NodeKind
    activation: str


@dataclass(frozen=True)
class ConnectionGene:
    """A link ``source → target`` with its historical marking (``innovation``)."""

    innovation: int
    source: int
    target: int
    weight: float
    enabled: bool = True
