"""NEAT's genetic operators: the initial genome, mutation and crossover.

Every draw comes from the ``numpy.random.Generator`` passed in; structural mutations take their
numbers from an :class:`~hyper_trainers.neat.innovation.InnovationTracker`. Mutation follows
Stanley's NEAT: a child gets an add-node mutation, or else an add-link mutation, or else its
weights (and possibly an enable flag and a hidden activation) mutated.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hyper_trainers.neat.config import NEATConfig
from hyper_trainers.neat.genes import NodeKind
from hyper_trainers.neat.genome import Genome
from hyper_trainers.neat.innovation import InnovationTracker


@dataclass(frozen=True)
class GenomeSpec:
    """The fixed part of every genome of a run.

    Node keys: inputs 0 … I-1, the bias I (an input fixed at 1.0), outputs I+1 … I+O, then the
    seed's hidden nodes; mutations' hidden nodes get the keys after those. The initial genome
    links every input and the bias to every output, plus the seed's links.

    Attributes:
        n_inputs: inputs, not counting the bias.
        n_outputs: outputs.
        functions: activation names (the table genomes' activation codes index).
        output_activation: the outputs' activation (never mutated).
        hidden_activations: what a new hidden node's activation is drawn from.
        output_activations: one activation per output, where they differ (a CPPN's LEO);
            empty: ``output_activation`` for all.
        seed_nodes: the activations of hidden nodes every initial genome has (keys I+O+1 on).
        seed_links: (source key, target key, weight) links every initial genome has with that
            weight: one of the initial input → output links gets it instead of a random weight,
            any other is added (innovations after the initial links, in this order).
    """

    n_inputs: int
    n_outputs: int
    functions: tuple[str, ...]
    output_activation: str
    hidden_activations: tuple[str, ...]
    output_activations: tuple[str, ...] = ()
    seed_nodes: tuple[str, ...] = ()
    seed_links: tuple[tuple[int, int, float], ...] = ()

    def __post_init__(self) -> None:
        if self.n_inputs < 1 or self.n_outputs < 1:
            raise ValueError("a genome needs at least one input and one output")
        named = {self.output_activation, *self.hidden_activations, *self.output_activations}
        missing = (named | set(self.seed_nodes)) - set(self.functions)
        if missing or not self.hidden_activations:
            raise ValueError(
                f"activations must come from {self.functions}; got {sorted(missing)} "
                f"(hidden: {self.hidden_activations})"
            )
        if self.output_activations and len(self.output_activations) != self.n_outputs:
            raise ValueError(
                f"output_activations names {len(self.output_activations)} activations for "
                f"{self.n_outputs} outputs"
            )
        hidden = range(self.first_hidden_key, self.first_free_key)
        outputs = range(self.bias_key + 1, self.first_hidden_key)
        for source, target, _ in self.seed_links:  # an output or a later hidden node: acyclic
            if not (0 <= source <= self.bias_key or source in hidden):
                raise ValueError(f"seed link {source} -> {target}: no such source node")
            if not (target in outputs or (target in hidden and target > source)):
                raise ValueError(f"seed link {source} -> {target}: not an admissible target")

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
    def first_free_key(self) -> int:
        """The first node key a mutation may give (after the seed's hidden nodes)."""
        return self.first_hidden_key + len(self.seed_nodes)

    @property
    def n_full_links(self) -> int:
        """Inputs and bias to every output."""
        return (self.n_inputs + 1) * self.n_outputs

    @property
    def n_initial_links(self) -> int:
        return self.n_full_links + sum(not self.is_full_link(s, t) for s, t, _ in self.seed_links)

    def is_full_link(self, source: int, target: int) -> bool:
        """Whether ``source → target`` is one of the initial input → output links."""
        return source <= self.bias_key and target < self.first_hidden_key

    def code(self, name: str) -> int:
        return self.functions.index(name)


def uniform_weights(n: int, config: NEATConfig, rng: np.random.Generator) -> np.ndarray:
    a = config.weight_amplitude
    return rng.uniform(-a, a, n)


def initial_genome(spec: GenomeSpec, config: NEATConfig, rng: np.random.Generator) -> Genome:
    """Inputs and bias fully linked to the outputs (innovations 0 … (I+1)·O-1, the same in every
    initial genome) and the seed's links, weights uniform in ±``weight_amplitude`` but the
    seed's, which are its own.

    Initial genomes share their structure arrays (read-only), so crossover between genomes of
    unchanged structure can skip aligning them."""
    n = spec.n_initial_links
    weights = uniform_weights(n, config, rng)
    structure = _initial_structure(spec)
    if spec.seed_links:
        at, fixed = _seed_positions(spec)
        weights[at] = fixed
    return structure.replace(weights=weights, enabled=np.ones(n, bool))


def initial_population(
    spec: GenomeSpec, config: NEATConfig, n: int, rng: np.random.Generator
) -> list[Genome]:
    """``n`` initial genomes, one after another from the generator: NEAT's and HyperNEAT's
    generation 0 (and what random search with the ``hyperneat`` initializer draws)."""
    return [initial_genome(spec, config, rng) for _ in range(n)]


@functools.lru_cache(maxsize=8)
def _initial_structure(spec: GenomeSpec) -> Genome:
    n_in, n_out = spec.n_inputs + 1, spec.n_outputs
    kinds = [NodeKind.INPUT] * spec.n_inputs + [NodeKind.BIAS] + [NodeKind.OUTPUT] * n_out
    activations = [spec.code(spec.output_activation)] * (n_in + n_out)
    if spec.output_activations:
        activations[n_in:] = [spec.code(name) for name in spec.output_activations]
    kinds += [NodeKind.HIDDEN] * len(spec.seed_nodes)
    activations += [spec.code(name) for name in spec.seed_nodes]
    targets, sources = np.meshgrid(spec.output_keys, np.arange(n_in), indexing="ij")
    added = [(s, t) for s, t, _ in spec.seed_links if not spec.is_full_link(s, t)]
    n = spec.n_initial_links
    genome = Genome(
        nodes=np.arange(spec.first_free_key, dtype=np.int64),
        kinds=np.array(kinds, np.int8),
        activations=np.array(activations, np.int16),
        innovations=np.arange(n, dtype=np.int64),
        sources=np.concatenate([sources.ravel(), np.array([s for s, _ in added], np.int64)]),
        targets=np.concatenate([targets.ravel(), np.array([t for _, t in added], np.int64)]),
        weights=np.zeros(n),
        enabled=np.ones(n, bool),
        functions=spec.functions,
    )
    if spec.seed_links:
        genome.check()
    for name in ("nodes", "kinds", "activations", "innovations", "sources", "targets"):
        getattr(genome, name).flags.writeable = False
    return genome


@functools.lru_cache(maxsize=8)
def _seed_positions(spec: GenomeSpec) -> tuple[np.ndarray, np.ndarray]:
    """Where the seed's links sit among the initial genome's genes, and their weights."""
    n_in, added = spec.n_inputs + 1, spec.n_full_links
    at = []
    for source, target, _ in spec.seed_links:
        if spec.is_full_link(source, target):
            at.append((target - n_in) * n_in + source)
        else:
            at.append(added)
            added += 1
    return np.array(at, np.int64), np.array([w for _, _, w in spec.seed_links], np.float64)


def mutate(
    genome: Genome,
    spec: GenomeSpec,
    config: NEATConfig,
    tracker: InnovationTracker,
    rng: np.random.Generator,
) -> Genome:
    """One child's mutation: add-node, else add-link, else weights / enable flag / activation."""
    genome, weights = mutate_structure(genome, spec, config, tracker, rng)
    return mutate_weights(genome, config, rng) if weights else genome


def mutate_structure(
    genome: Genome,
    spec: GenomeSpec,
    config: NEATConfig,
    tracker: InnovationTracker,
    rng: np.random.Generator,
) -> tuple[Genome, bool]:
    """:func:`mutate` without the weight mutation: (genome, whether its weights are to be
    mutated), so that reproduction can mutate all children's weights in one vectorised pass."""
    u = rng.random(5)
    if u[0] < config.add_node_probability:
        return add_node(genome, spec, tracker, rng), False
    if u[1] < config.add_link_probability:
        return add_link(genome, config, tracker, rng), False
    if u[3] < config.toggle_enable_probability:
        genome = toggle_enable(genome, rng)
    if u[4] < config.activation_mutation_probability:
        genome = mutate_activation(genome, spec, rng)
    return genome, bool(u[2] < config.weight_mutation_probability)


def mutate_weights(genome: Genome, config: NEATConfig, rng: np.random.Generator) -> Genome:
    """Every weight perturbed uniformly in ±``weight_perturb_power``, or with
    ``weight_replace_probability`` replaced by a fresh uniform value; clamped to the amplitude."""
    return mutate_weights_of([genome], config, rng)[0]


def mutate_weights_of(
    genomes: Sequence[Genome], config: NEATConfig, rng: np.random.Generator
) -> list[Genome]:
    """:func:`mutate_weights` for many genomes with one set of draws."""
    if not genomes:
        return []
    weights = np.concatenate([g.weights for g in genomes])
    n = weights.size
    u = rng.random((2, n))
    a, power = config.weight_amplitude, config.weight_perturb_power
    weights += (2.0 * u[0] - 1.0) * power
    replace = u[1] < config.weight_replace_probability
    if replace.any():
        weights[replace] = rng.uniform(-a, a, int(replace.sum()))
    np.minimum(weights, a, out=weights)
    np.maximum(weights, -a, out=weights)
    cuts = np.cumsum([g.n_connections for g in genomes])[:-1]
    return [g.replace(weights=w) for g, w in zip(genomes, np.split(weights, cuts), strict=True)]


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


def _reaches(children: dict[int, list[int]], start: int, goal: int) -> bool:
    """Whether a path start → … → goal exists in the adjacency lists ``children``."""
    if start == goal:
        return True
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
    ``add_link_tries`` attempts; with ``feed_forward``, pairs that would close a cycle (counting
    disabled links, which may be re-enabled) are refused. The weight is uniform in
    ±``weight_amplitude``."""
    nodes = genome.nodes.tolist()
    targets = genome.nodes[genome.kinds >= NodeKind.OUTPUT].tolist()
    tries = config.add_link_tries
    picks = rng.random((2, tries))
    sources_at = (picks[0] * len(nodes)).astype(np.int64).tolist()
    targets_at = (picks[1] * len(targets)).astype(np.int64).tolist()
    edges = list(zip(genome.sources.tolist(), genome.targets.tolist(), strict=True))
    existing = set(edges)
    children: dict[int, list[int]] = {}
    if config.feed_forward:
        for s, t in edges:
            children.setdefault(s, []).append(t)
    for i, j in zip(sources_at, targets_at, strict=True):
        source, target = nodes[i], targets[j]
        if (source, target) in existing:
            continue
        if config.feed_forward and _reaches(children, target, source):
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
    if fit.innovations is other.innovations:  # same structure (shared arrays): all match
        i_fit = i_other = np.arange(fit.n_connections)
    else:
        i_fit, i_other = _matching(fit.innovations, other.innovations)
    weights = fit.weights.copy()
    u = rng.random(i_fit.size + weights.size)
    take = u[: i_fit.size] < 0.5
    weights[i_fit[take]] = other.weights[i_other[take]]
    either_off = ~fit.enabled
    either_off[i_fit] |= ~other.enabled[i_other]
    enabled = ~(either_off & (u[i_fit.size :] < config.disabled_inherit_probability))
    activations = fit.activations
    if len(fit.functions) == 1:  # homogeneous nodes: nothing to choose
        return fit.replace(weights=weights, enabled=enabled)
    n_fit, n_other = _matching(fit.nodes, other.nodes)
    differ = fit.activations[n_fit] != other.activations[n_other]
    if differ.any():
        activations = activations.copy()
        pick = differ & (rng.random(n_fit.size) < 0.5)
        activations[n_fit[pick]] = other.activations[n_other[pick]]
    return fit.replace(weights=weights, enabled=enabled, activations=activations)


def _matching(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions (in a, in b) of the values both sorted unique arrays hold."""
    if b.size == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    pos = np.searchsorted(b, a)
    np.minimum(pos, b.size - 1, out=pos)
    match = b[pos] == a
    return np.flatnonzero(match), pos[match]
