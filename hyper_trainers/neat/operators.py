"""NEAT's genetic operators: the initial genome, mutation and crossover.

Every draw comes from the ``numpy.random.Generator`` passed in; structural mutations take their
numbers from an :class:`~hyper_trainers.neat.innovation.InnovationTracker`. Mutation follows
Stanley's NEAT: a child gets an add-node mutation, or else an add-link mutation, or else its
weights (and possibly an enable flag and a hidden activation) mutated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hyper_trainers.neat.config import NEATConfig
from hyper_trainers.neat.genes import NodeKind
from hyper_trainers.neat.genome import Genome
from hyper_trainers.neat.innovation import InnovationTracker


@dataclass(frozen=True)
class GenomeSpec:
    """The fixed part of every genome of a run.

    Node keys: inputs 0 … I-1, the bias I (an input fixed at 1.0), outputs I+1 … I+O; hidden nodes
    get keys from I+O+1 on. The initial genome links every input and the bias to every output.

    Attributes:
        n_inputs: inputs, not counting the bias.
        n_outputs: outputs.
        functions: activation names (the table genomes' activation codes index).
        output_activation: the outputs' activation (never mutated).
        hidden_activations: what a new hidden node's activation is drawn from.
    """

    n_inputs: int
    n_outputs: int
    functions: tuple[str, ...]
    output_activation: str
    hidden_activations: tuple[str, ...]

    def __post_init__(self) -> None:
        if self.n_inputs < 1 or self.n_outputs < 1:
            raise ValueError("a genome needs at least one input and one output")
        missing = {self.output_activation, *self.hidden_activations} - set(self.functions)
        if missing or not self.hidden_activations:
            raise ValueError(
                f"activations must come from {self.functions}; got {sorted(missing)} "
                f"(hidden: {self.hidden_activations})"
            )

    @property
    def bias_key(self) -> int:
        return self.n_inputs

    @property
    def output_keys(self) -> np.ndarray:
        return np.arange(self.n_inputs + 1, self.n_inputs + 1 + self.n_outputs)

    @property
    def first_hidden_key(self) -> int:
        return self.n_inputs + 1 + self.n_outputs

    @property
    def n_initial_links(self) -> int:
        return (self.n_inputs + 1) * self.n_outputs

    def code(self, name: str) -> int:
        return self.functions.index(name)


def uniform_weights(n: int, config: NEATConfig, rng: np.random.Generator) -> np.ndarray:
    a = config.weight_amplitude
    return rng.uniform(-a, a, n)


def initial_genome(spec: GenomeSpec, config: NEATConfig, rng: np.random.Generator) -> Genome:
    """Inputs and bias fully linked to the outputs (innovations 0 … (I+1)·O-1, the same in every
    initial genome), weights uniform in ±``weight_amplitude``."""
    n_in, n_out = spec.n_inputs + 1, spec.n_outputs
    kinds = [NodeKind.INPUT] * spec.n_inputs + [NodeKind.BIAS] + [NodeKind.OUTPUT] * n_out
    out_code = spec.code(spec.output_activation)
    targets, sources = np.meshgrid(spec.output_keys, np.arange(n_in), indexing="ij")
    return Genome(
        nodes=np.arange(n_in + n_out, dtype=np.int64),
        kinds=np.array(kinds, np.int8),
        activations=np.array([out_code] * (n_in + n_out), np.int16),
        innovations=np.arange(n_in * n_out, dtype=np.int64),
        sources=sources.ravel().astype(np.int64),
        targets=targets.ravel().astype(np.int64),
        weights=uniform_weights(n_in * n_out, config, rng),
        enabled=np.ones(n_in * n_out, bool),
        functions=spec.functions,
    )


def mutate(
    genome: Genome,
    spec: GenomeSpec,
    config: NEATConfig,
    tracker: InnovationTracker,
    rng: np.random.Generator,
) -> Genome:
    """One child's mutation: add-node, else add-link, else weights / enable flag / activation."""
    if rng.random() < config.add_node_probability:
        return add_node(genome, spec, tracker, rng)
    if rng.random() < config.add_link_probability:
        return add_link(genome, config, tracker, rng)
    if rng.random() < config.weight_mutation_probability:
        genome = mutate_weights(genome, config, rng)
    if rng.random() < config.toggle_enable_probability:
        genome = toggle_enable(genome, rng)
    if rng.random() < config.activation_mutation_probability:
        genome = mutate_activation(genome, spec, rng)
    return genome


def mutate_weights(genome: Genome, config: NEATConfig, rng: np.random.Generator) -> Genome:
    """Every weight perturbed uniformly in ±``weight_perturb_power``, or with
    ``weight_replace_probability`` replaced by a fresh uniform value; clamped to the amplitude."""
    n = genome.n_connections
    if n == 0:
        return genome
    replace = rng.random(n) < config.weight_replace_probability
    power = config.weight_perturb_power
    perturbed = genome.weights + rng.uniform(-power, power, n)
    weights = np.where(replace, uniform_weights(n, config, rng), perturbed)
    a = config.weight_amplitude
    return genome.replace(weights=np.clip(weights, -a, a))


def toggle_enable(genome: Genome, rng: np.random.Generator) -> Genome:
    """Flip one connection gene's enabled flag (cycles cannot appear: feed-forward checks count
    disabled links too)."""
    if genome.n_connections == 0:
        return genome
    enabled = genome.enabled.copy()
    i = int(rng.integers(enabled.size))
    enabled[i] = not enabled[i]
    return genome.replace(enabled=enabled)


def mutate_activation(genome: Genome, spec: GenomeSpec, rng: np.random.Generator) -> Genome:
    """Give one hidden node an activation drawn from ``spec.hidden_activations``."""
    hidden = np.flatnonzero(genome.kinds == NodeKind.HIDDEN)
    if hidden.size == 0:
        return genome
    activations = genome.activations.copy()
    name = spec.hidden_activations[int(rng.integers(len(spec.hidden_activations)))]
    activations[hidden[int(rng.integers(hidden.size))]] = spec.code(name)
    return genome.replace(activations=activations)


def _insert_connections(genome: Genome, **new: np.ndarray) -> dict[str, np.ndarray]:
    """The connection columns with ``new`` rows added, kept sorted by innovation."""
    columns = {
        name: np.concatenate([getattr(genome, name), new[name]])
        for name in ("innovations", "sources", "targets", "weights", "enabled")
    }
    order = np.argsort(columns["innovations"], kind="stable")
    return {name: column[order] for name, column in columns.items()}


def add_node(
    genome: Genome, spec: GenomeSpec, tracker: InnovationTracker, rng: np.random.Generator
) -> Genome:
    """Split a random enabled connection a → b: disable it, add a node n (activation drawn from
    ``spec.hidden_activations``), a → n with weight 1 and n → b with the old weight."""
    on = np.flatnonzero(genome.enabled)
    if on.size == 0:
        return genome
    i = int(on[int(rng.integers(on.size))])
    source, target = int(genome.sources[i]), int(genome.targets[i])
    node, first, second = tracker.split(int(genome.innovations[i]), source, target)
    activation = spec.hidden_activations[int(rng.integers(len(spec.hidden_activations)))]
    if node in genome.nodes or first in genome.innovations or second in genome.innovations:
        return genome  # this genome already made this split in this generation
    enabled = genome.enabled.copy()
    enabled[i] = False
    at = int(np.searchsorted(genome.nodes, node))
    conns = _insert_connections(
        genome.replace(enabled=enabled),
        innovations=np.array([first, second], np.int64),
        sources=np.array([source, node], np.int64),
        targets=np.array([node, target], np.int64),
        weights=np.array([1.0, genome.weights[i]]),
        enabled=np.ones(2, bool),
    )
    return genome.replace(
        nodes=np.insert(genome.nodes, at, node),
        kinds=np.insert(genome.kinds, at, NodeKind.HIDDEN),
        activations=np.insert(genome.activations, at, spec.code(activation)),
        **conns,
    )


def _reaches(genome: Genome, start: int, goal: int) -> bool:
    """Whether a path start → … → goal exists over all connections, enabled or not."""
    if start == goal:
        return True
    children: dict[int, list[int]] = {}
    for s, t in zip(genome.sources.tolist(), genome.targets.tolist(), strict=True):
        children.setdefault(s, []).append(t)
    seen, stack = {start}, [start]
    while stack:
        for c in children.get(stack.pop(), ()):
            if c == goal:
                return True
            if c not in seen:
                seen.add(c)
                stack.append(c)
    return False


def add_link(
    genome: Genome, config: NEATConfig, tracker: InnovationTracker, rng: np.random.Generator
) -> Genome:
    """Link a random unconnected pair (any node → an output or hidden node), up to
    ``add_link_tries`` attempts; with ``feed_forward``, pairs that would close a cycle are
    refused. The weight is uniform in ±``weight_amplitude``."""
    targets = genome.nodes[genome.kinds >= NodeKind.OUTPUT]
    for _ in range(config.add_link_tries):
        source = int(genome.nodes[int(rng.integers(genome.n_nodes))])
        target = int(targets[int(rng.integers(targets.size))])
        if np.any((genome.sources == source) & (genome.targets == target)):
            continue
        if config.feed_forward and _reaches(genome, target, source):
            continue
        conns = _insert_connections(
            genome,
            innovations=np.array([tracker.link(source, target)], np.int64),
            sources=np.array([source], np.int64),
            targets=np.array([target], np.int64),
            weights=uniform_weights(1, config, rng),
            enabled=np.ones(1, bool),
        )
        return genome.replace(**conns)
    return genome


def crossover(
    first: Genome,
    first_fitness: float,
    second: Genome,
    second_fitness: float,
    config: NEATConfig,
    rng: np.random.Generator,
) -> Genome:
    """Align genes by innovation: each matching gene (weight and flag) from either parent at
    random, disjoint and excess genes from the fitter (on a tie, the one with fewer genes, as in
    Stanley's NEAT; then a coin). A gene disabled in either parent is disabled with probability
    ``disabled_inherit_probability``. Nodes come from the fitter parent, each shared node's
    activation from either parent at random."""
    if first_fitness == second_fitness:
        if first.n_connections != second.n_connections:
            swap = second.n_connections < first.n_connections
        else:
            swap = bool(rng.random() < 0.5)
    else:
        swap = second_fitness > first_fitness
    fit, other = (second, first) if swap else (first, second)
    _, i_fit, i_other = np.intersect1d(
        fit.innovations, other.innovations, assume_unique=True, return_indices=True
    )
    weights = fit.weights.copy()
    take = rng.random(i_fit.size) < 0.5
    weights[i_fit[take]] = other.weights[i_other[take]]
    either_off = ~fit.enabled
    either_off[i_fit] |= ~other.enabled[i_other]
    enabled = ~(either_off & (rng.random(weights.size) < config.disabled_inherit_probability))
    activations = fit.activations
    _, n_fit, n_other = np.intersect1d(
        fit.nodes, other.nodes, assume_unique=True, return_indices=True
    )
    differ = fit.activations[n_fit] != other.activations[n_other]
    if differ.any():
        activations = activations.copy()
        pick = differ & (rng.random(n_fit.size) < 0.5)
        activations[n_fit[pick]] = other.activations[n_other[pick]]
    return fit.replace(weights=weights, enabled=enabled, activations=activations)
