"""XOR, NEAT's classic smoke test, as a built-in task for direct NEAT genomes.

Fitness is 4 − Σ(out − target)² over the four cases (neat-python's example), with every node
applying Stanley's steepened sigmoid 1/(1+e^(−4.9x)) (Stanley & Miikkulainen 2002, §4.1); 3.9
counts as solved (neat-python's example threshold). Genomes must be feed-forward.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hyper_trainers.neat.cppn import FeedForward
from hyper_trainers.neat.genome import Genome

INPUTS = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0], [1.0, 1.0]])
TARGETS = np.array([0.0, 1.0, 1.0, 0.0])
XOR_SOLVED = 3.9


def steep_sigmoid(x: np.ndarray) -> np.ndarray:
    """1/(1+e^(−4.9x)), as 0.5·(tanh(2.45x) + 1) (no overflow)."""
    return 0.5 * (np.tanh(2.45 * x) + 1.0)


def xor_fitness(genomes: Sequence[Genome]) -> np.ndarray:
    """4 − squared error of each genome's single output over the four cases."""
    fitness = np.empty(len(genomes))
    for i, g in enumerate(genomes):
        functions = dict.fromkeys(g.functions, steep_sigmoid)
        out = FeedForward(g, functions)(INPUTS)[:, 0]
        fitness[i] = 4.0 - float(np.sum((out - TARGETS) ** 2))
    return fitness
