"""A NEAT genome: node genes and connection genes, stored column-wise.

Node keys are sorted (inputs, then the bias, then outputs, then hidden nodes in creation order),
connection genes are sorted by innovation, so aligning two genomes is a merge of sorted arrays.
Genomes are immutable: operators (:mod:`~hyper_trainers.neat.operators`) return new ones.
Activations are codes into ``functions``, a name table shared by every genome of a run.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from hyper_trainers.neat.genes import ConnectionGene, NodeGene, NodeKind

_ARRAYS = (
    "nodes",
    "kinds",
    "activations",
    "innovations",
    "sources",
    "targets",
    "weights",
    "enabled",
)


@dataclass(frozen=True, eq=False)
class Genome:
    """Attributes:
    nodes: (n,) int64 node keys, ascending.
    kinds: (n,) int8 :class:`NodeKind` values.
    activations: (n,) int16 codes into ``functions``.
    innovations: (c,) int64 connection innovations, ascending.
    sources, targets: (c,) int64 node keys of each connection.
    weights: (c,) float64.
    enabled: (c,) bool.
    functions: activation names that ``activations`` index.
    """

    nodes: np.ndarray
    kinds: np.ndarray
    activations: np.ndarray
    innovations: np.ndarray
    sources: np.ndarray
    targets: np.ndarray
    weights: np.ndarray
    enabled: np.ndarray
    functions: tuple[str, ...]

    @classmethod
    def from_genes(
        cls,
        nodes: Iterable[NodeGene],
        connections: Iterable[ConnectionGene],
        functions: Sequence[str],
    ) -> Genome:
        """Build (and check) a genome from gene objects, in any order."""
        functions = tuple(functions)
        ns = sorted(nodes, key=lambda n: n.key)
        cs = sorted(connections, key=lambda c: c.innovation)
        unknown = {n.activation for n in ns} - set(functions)
        if unknown:
            raise ValueError(f"activations {sorted(unknown)} are not in {functions}")
        genome = cls(
            np.array([n.key for n in ns], np.int64),
            np.array([int(n.kind) for n in ns], np.int8),
            np.array([functions.index(n.activation) for n in ns], np.int16),
            np.array([c.innovation for c in cs], np.int64),
            np.array([c.source for c in cs], np.int64),
            np.array([c.target for c in cs], np.int64),
            np.array([c.weight for c in cs], np.float64),
            np.array([c.enabled for c in cs], bool),
            functions,
        )
        genome.check()
        return genome

    def check(self) -> None:
        """Raise ValueError unless the genome is well formed."""
        if np.any(np.diff(self.nodes) <= 0):
            raise ValueError("node keys must be unique")
        if np.any(np.diff(self.innovations) <= 0):
            raise ValueError("innovation numbers must be unique")
        known = set(self.nodes.tolist())
        ends = set(self.sources.tolist()) | set(self.targets.tolist())
        if not ends <= known:
            raise ValueError(f"connections use unknown nodes {sorted(ends - known)}")
        target_kinds = self.kinds[np.searchsorted(self.nodes, self.targets)]
        if np.any(target_kinds <= NodeKind.BIAS):
            raise ValueError("inputs and the bias cannot be connection targets")
        pairs = set(zip(self.sources.tolist(), self.targets.tolist(), strict=True))
        if len(pairs) != len(self.innovations):
            raise ValueError("a node pair is connected twice")

    @property
    def n_nodes(self) -> int:
        return int(self.nodes.size)

    @property
    def n_connections(self) -> int:
        return int(self.innovations.size)

    @property
    def size(self) -> tuple[int, int]:
        """(nodes, enabled connections), neat-python's ``size()``."""
        return self.n_nodes, int(self.enabled.sum())

    @cached_property
    def target_activations(self) -> np.ndarray:
        """Each connection's output-node activation code (the distance's C_ACT term)."""
        return self.activations[np.searchsorted(self.nodes, self.targets)]

    def index_of(self, keys: np.ndarray) -> np.ndarray:
        """Positions of node keys in ``nodes``."""
        return np.searchsorted(self.nodes, keys)

    def replace(self, **arrays: Any) -> Genome:
        """A copy with some columns replaced (no checks: operators keep genomes valid)."""
        get = arrays.get
        return Genome(
            get("nodes", self.nodes),
            get("kinds", self.kinds),
            get("activations", self.activations),
            get("innovations", self.innovations),
            get("sources", self.sources),
            get("targets", self.targets),
            get("weights", self.weights),
            get("enabled", self.enabled),
            self.functions,
        )

    def node_genes(self) -> list[NodeGene]:
        return [
            NodeGene(int(k), NodeKind(int(t)), self.functions[int(a)])
            for k, t, a in zip(self.nodes, self.kinds, self.activations, strict=True)
        ]

    def connection_genes(self) -> list[ConnectionGene]:
        return [
            ConnectionGene(int(i), int(s), int(t), float(w), bool(e))
            for i, s, t, w, e in zip(
                self.innovations,
                self.sources,
                self.targets,
                self.weights,
                self.enabled,
                strict=True,
            )
        ]

    def topological_order(self) -> list[int]:
        """Non-input node keys in an order where every enabled link's source comes first.

        Raises ValueError if enabled links form a cycle (only feed-forward genomes have one).
        """
        on = self.enabled
        src, dst = self.sources[on].tolist(), self.targets[on].tolist()
        inputs = self.nodes[self.kinds <= NodeKind.BIAS].tolist()
        pending = {k: 0 for k in self.nodes.tolist()}
        children: dict[int, list[int]] = {k: [] for k in pending}
        for s, t in zip(src, dst, strict=True):
            pending[t] += 1
            children[s].append(t)
        ready = [k for k in pending if pending[k] == 0]
        order: list[int] = []
        while ready:
            k = ready.pop()
            order.append(k)
            for c in children[k]:
                pending[c] -= 1
                if pending[c] == 0:
                    ready.append(c)
        if len(order) != len(pending):
            raise ValueError("the enabled connections form a cycle")
        skip = set(inputs)
        return [k for k in order if k not in skip]

    def to_json(self) -> dict[str, Any]:
        """Readable genes: what ``best.json`` holds (weights exact, as floats)."""
        return {
            "nodes": [
                {"key": n.key, "kind": n.kind.name.lower(), "activation": n.activation}
                for n in self.node_genes()
            ],
            "connections": [
                {
                    "innovation": c.innovation,
                    "in": c.source,
                    "out": c.target,
                    "weight": c.weight,
                    "enabled": c.enabled,
                }
                for c in self.connection_genes()
            ],
        }

    @classmethod
    def from_json(cls, data: dict[str, Any], functions: Sequence[str]) -> Genome:
        nodes = [
            NodeGene(int(n["key"]), NodeKind[n["kind"].upper()], n["activation"])
            for n in data["nodes"]
        ]
        conns = [
            ConnectionGene(
                int(c["innovation"]), int(c["in"]), int(c["out"]), float(c["weight"]), c["enabled"]
            )
            for c in data["connections"]
        ]
        return cls.from_genes(nodes, conns, functions)


def describe(genome: Genome, output_names: Mapping[int, str]) -> str:
    """Hidden nodes with their activations, then each enabled link ``a -> b (w)``; inputs are
    x1 … xI, outputs named by ``output_names`` (output index → name)."""
    names: dict[int, str] = {}
    counts = {NodeKind.INPUT: 0, NodeKind.OUTPUT: 0}
    hidden = []
    for gene in genome.node_genes():
        if gene.kind == NodeKind.INPUT:
            counts[NodeKind.INPUT] += 1
            names[gene.key] = f"x{counts[NodeKind.INPUT]}"
        elif gene.kind == NodeKind.BIAS:
            names[gene.key] = "bias"
        elif gene.kind == NodeKind.OUTPUT:
            k = counts[NodeKind.OUTPUT]
            counts[NodeKind.OUTPUT] += 1
            names[gene.key] = output_names.get(k, f"out{k}")
        else:
            names[gene.key] = f"h{gene.key}"
            hidden.append(f"h{gene.key}={gene.activation}")
    links = [
        f"  {names[c.source]} -> {names[c.target]} ({c.weight:+.3f})"
        for c in genome.connection_genes()
        if c.enabled
    ]
    n_nodes, n_links = genome.size
    return "\n".join(
        [f"{n_nodes} nodes, {n_links} enabled links; hidden: {', '.join(hidden) or 'none'}", *links]
    )


def pack(genomes: Sequence[Genome], prefix: str) -> dict[str, np.ndarray]:
    """Genomes as a few flat arrays (for ``.npz`` checkpoints): columns concatenated, plus each
    genome's node and connection counts."""
    out = {
        f"{prefix}{name}": np.concatenate([getattr(g, name) for g in genomes]) for name in _ARRAYS
    }
    out[f"{prefix}n_nodes"] = np.array([g.n_nodes for g in genomes], np.int64)
    out[f"{prefix}n_connections"] = np.array([g.n_connections for g in genomes], np.int64)
    return out


def unpack(arrays: dict[str, np.ndarray], prefix: str, functions: tuple[str, ...]) -> list[Genome]:
    """Inverse of :func:`pack`."""
    node_cuts = np.cumsum(arrays[f"{prefix}n_nodes"])[:-1]
    conn_cuts = np.cumsum(arrays[f"{prefix}n_connections"])[:-1]
    columns = {}
    for name in _ARRAYS:
        cuts = node_cuts if name in ("nodes", "kinds", "activations") else conn_cuts
        columns[name] = np.split(np.asarray(arrays[f"{prefix}{name}"]), cuts)
    count = len(arrays[f"{prefix}n_nodes"])
    return [
        Genome(**{name: columns[name][i].copy() for name in _ARRAYS}, functions=functions)
        for i in range(count)
    ]
