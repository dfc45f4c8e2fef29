"""Helpers for the NEAT tests: hand-built genomes and a hypothesis strategy of evolved ones."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from hyper_trainers.neat.config import NEATConfig
from hyper_trainers.neat.genes import ConnectionGene, NodeGene, NodeKind
from hyper_trainers.neat.genome import Genome
from hyper_trainers.neat.innovation import InnovationTracker
from hyper_trainers.neat.operators import GenomeSpec, initial_genome, mutate

FUNCTIONS = ("sig", "gauss")


def genome(connections, hidden=(), n_inputs=1, n_outputs=1, functions=FUNCTIONS) -> Genome:
    """Inputs 0…I-1, bias I, outputs I+1…; ``hidden`` as (key, activation); connections as
    (innovation, source, target, weight[, enabled])."""
    nodes = [NodeGene(k, NodeKind.INPUT, functions[0]) for k in range(n_inputs)]
    nodes.append(NodeGene(n_inputs, NodeKind.BIAS, functions[0]))
    nodes += [NodeGene(n_inputs + 1 + j, NodeKind.OUTPUT, functions[0]) for j in range(n_outputs)]
    nodes += [NodeGene(k, NodeKind.HIDDEN, a) for k, a in hidden]
    return Genome.from_genes(nodes, [ConnectionGene(*c) for c in connections], functions)


def evolved(seed: int, steps: int, feed_forward: bool, spec: GenomeSpec | None = None) -> Genome:
    """A genome after ``steps`` aggressive mutations."""
    spec = spec or GenomeSpec(2, 2, FUNCTIONS, "sig", FUNCTIONS)
    config = NEATConfig(
        add_node_probability=0.3,
        add_link_probability=0.5,
        toggle_enable_probability=0.3,
        activation_mutation_probability=0.3,
        feed_forward=feed_forward,
    )
    rng = np.random.default_rng(seed)
    tracker = InnovationTracker(spec.first_hidden_key, spec.n_initial_links)
    g = initial_genome(spec, config, rng)
    for _ in range(steps):
        tracker.new_generation()
        g = mutate(g, spec, config, tracker, rng)
    return g


def evolved_genomes(feed_forward: bool = True) -> st.SearchStrategy[Genome]:
    return st.builds(
        evolved,
        st.integers(0, 2**31 - 1),
        st.integers(0, 40),
        st.just(feed_forward),
    )
