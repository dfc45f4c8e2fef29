"""The evolvable substrate: where a weight function puts hidden neurons (ES-HyperNEAT).

Risi & Stanley (2012), "An Enhanced Hypercube-Based Encoding for Evolving the Placement,
Density, and Connectivity of Neurons", Artificial Life 18(4). A weight function (a CPPN) over
coordinate tuples (x1, y1, x2, y2) is searched around each node of a fixed set (the inputs, then
the hidden nodes found, then the outputs) with a quadtree over the plane of hidden neurons:

* **division**: the square is divided into four, and each quarter's centre is queried, from the
  node (outgoing: node → point) or to it (incoming: point → node); a cell is divided further while
  its level is below ``initial_depth``, or below ``max_depth`` while the variance of its four
  children's values exceeds ``division_threshold``;
* **pruning and extraction**: walking the tree again, a child whose own children vary more than
  ``variance_threshold`` is descended into; any other child is a candidate, expressed when it
  lies in a band: the larger of min(|w − w_up|, |w − w_down|) and min(|w − w_left|, |w − w_right|),
  w_* the values one cell away, exceeds ``band_threshold``; it is a connection when
  |w| · ``max_weight`` ≥ ``weight_threshold``, of weight w · ``max_weight``; with a link-expression
  output (``leo``, Verbancsics & Stanley 2011) a candidate is considered only where that output
  exceeds ``leo_threshold`` (the weight function then returns (n, 2): weight, LEO), as
  MultiNEAT's ``PruneExpress`` does before its band check;
* **iterated discovery**: the targets of the inputs' connections are the first hidden nodes; the
  search is repeated from the hidden nodes not yet searched, ``iteration_level`` times; then each
  output is searched incoming, and only its connections from known hidden nodes are kept;
* **path pruning**: only hidden nodes on a path from an input to an output are kept, with the
  connections between kept nodes (no input → output connections are made).

The rules follow MultiNEAT's ``Genome::BuildESHyperNEATPhenotype`` (its defaults are the
:class:`SearchParams` defaults), with four documented differences (docs/eshyperneat.md):
``width``/``height`` are the searched square's full size (MultiNEAT's code uses its ``Width`` and
``Height`` as half sizes), each hidden node is searched once (MultiNEAT searches the first ones
again from ``IterationLevel`` 3, doubling their connections), the last step keeps what lies on
an input-to-output path (MultiNEAT's ``Clean_Net`` also keeps dead-end cycles) and the band
check's top and bottom neighbours are a cell's height away (MultiNEAT's its width: the same on
a square). Variance is that of MultiNEAT 0.12 (the PyPI package, the ci-group fork): the sample
variance of a cell's four children (the original MultiNEAT divides by 4, not 3).

:func:`discover` is a pure function of the weight function and the coordinates; its tree is
built level by level for all nodes of a step at once, so the weight function is called on large
arrays a few times per step instead of point by point.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from hyper_trainers.core.network import NetworkParams

#: A weight function: coordinate tuples (n, 4) as (x1, y1, x2, y2), source then target → (n,).
WeightFunction = Callable[[np.ndarray], np.ndarray]

#: Children of a cell, in MultiNEAT's order: (−,−), (−,+), (+,+), (+,−) times half its size.
CHILD_SIGNS = np.array([[-1.0, -1.0], [-1.0, 1.0], [1.0, 1.0], [1.0, -1.0]])

#: the deepest tree allowed: 4^8 = 65 536 leaves a node already
DEPTH_LIMIT = 8


@dataclass(frozen=True)
class SearchParams:
    """The evolvable substrate's search (MultiNEAT's ``Parameters`` defaults).

    Attributes:
        initial_depth: levels every tree is divided to (MultiNEAT ``InitialDepth``, 3).
        max_depth: the deepest level a varied cell is divided to (``MaxDepth``, 3).
        division_threshold: variance above which a cell is divided further (0.03).
        variance_threshold: variance above which pruning descends into a cell (0.03).
        band_threshold: how much a point must differ from its neighbours to be expressed (0.3).
        iteration_level: searches from newly found hidden nodes (``IterationLevel``, 1).
        weight_threshold: the smallest |weight| expressed (MultiNEAT's fixed 0.2).
        max_weight: CPPN output 1 → this weight (MultiNEAT's ``m_max_weight_and_bias``, 5.0).
        center_x, center_y: the searched square's centre (``Qtree_X``, ``Qtree_Y``, 0).
        width, height: the searched square's full size: 2.0 searches [-1, 1]² around the centre.
        max_hidden: more hidden nodes than this (found, before path pruning) and the network
            expresses nothing: the bound on a network's size and on the search's work.
        leo: the weight function has a second output, the link expression (``Leo``).
        leo_threshold: a point is a candidate only where that output exceeds this
            (``LeoThreshold``, 0.1).
    """

    initial_depth: int = 3
    max_depth: int = 3
    division_threshold: float = 0.03
    variance_threshold: float = 0.03
    band_threshold: float = 0.3
    iteration_level: int = 1
    weight_threshold: float = 0.2
    max_weight: float = 5.0
    center_x: float = 0.0
    center_y: float = 0.0
    width: float = 2.0
    height: float = 2.0
    max_hidden: int = 256
    leo: bool = False
    leo_threshold: float = 0.1

    def __post_init__(self) -> None:
        if not 1 <= self.initial_depth <= self.max_depth <= DEPTH_LIMIT:
            raise ValueError(
                f"need 1 <= initial_depth <= max_depth <= {DEPTH_LIMIT}, got initial_depth "
                f"{self.initial_depth} and max_depth {self.max_depth}"
            )
        if self.iteration_level < 0:
            raise ValueError(f"iteration_level must be >= 0, got {self.iteration_level}")
        for name in ("division_threshold", "variance_threshold", "band_threshold"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not self.weight_threshold >= 0:
            raise ValueError(f"weight_threshold must be >= 0, got {self.weight_threshold}")
        for name in ("max_weight", "width", "height"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.max_hidden < 1:
            raise ValueError(f"max_hidden must be at least 1, got {self.max_hidden}")
        check_leo_threshold(self.leo_threshold)


def check_leo_threshold(value: float) -> None:
    """ValueError unless ``value`` is a threshold a step output (0 or 1) can cross."""
    if not 0.0 <= value < 1.0:
        raise ValueError(
            f"leo_threshold must lie in [0, 1) (the LEO is a step: 0 or 1), got {value}"
        )


@dataclass(frozen=True, eq=False)
class Discovered:
    """An evolvable substrate's network, nodes numbered as MultiNEAT does: inputs
    0 … I−1, outputs I … I+O−1, hidden nodes from I+O on (sorted by x, then y).

    Attributes:
        n_inputs, n_outputs: the fixed nodes.
        hidden: (H, 2) the kept hidden nodes' coordinates.
        sources, targets: (C,) node numbers of each connection (sorted by target, then source).
        weights: (C,) the connections' weights.
        found: hidden nodes found before path pruning.
        over_cap: more than ``max_hidden`` were found: the network expresses nothing.
    """

    n_inputs: int
    n_outputs: int
    hidden: np.ndarray
    sources: np.ndarray
    targets: np.ndarray
    weights: np.ndarray
    found: int = 0
    over_cap: bool = False

    @property
    def n_hidden(self) -> int:
        return len(self.hidden)

    @property
    def n_connections(self) -> int:
        return int(self.sources.size)


@dataclass(frozen=True, eq=False)
class _Tree:
    """The quadtrees of many nodes, level by level. Entry k holds the cells of level k + 1 (the
    roots first): ``owner`` (the node each belongs to), ``centre``, ``weights`` (its four
    children's values), ``leo`` (their link expressions, with an LEO), ``variance`` (of the
    values), ``child_cell`` (the index of each child among the next entry's cells, −1 for a
    child not divided) and ``half`` (the cells' half size)."""

    owner: list[np.ndarray]
    centre: list[np.ndarray]
    weights: list[np.ndarray]
    leo: list[np.ndarray]
    variance: list[np.ndarray]
    child_cell: list[np.ndarray]  # (n, 4): index of the child in the next level, or −1
    half: list[np.ndarray]  # (2,): the half size of the cells of each level


def _query(nodes: np.ndarray, points: np.ndarray, outgoing: bool) -> np.ndarray:
    """(n, 4) tuples: node → point when outgoing, point → node when incoming."""
    return np.hstack([nodes, points] if outgoing else [points, nodes])


def _evaluate(cppn: WeightFunction, coords: np.ndarray, leo: bool = False) -> np.ndarray:
    """(n,) weights, or with an LEO (n, 2) weights and link expressions."""
    shape = (len(coords), 2) if leo else (len(coords),)
    if not len(coords):
        return np.zeros(shape)
    values = np.asarray(cppn(coords), np.float64).reshape(shape)
    return np.where(np.isfinite(values), values, 0.0)  # a non-finite output expresses nothing


def _variance(w: np.ndarray) -> np.ndarray:
    """The sample variance of each row's four values, summed in MultiNEAT's order."""
    mean = (((w[:, 0] + w[:, 1]) + w[:, 2]) + w[:, 3]) / 4
    d = w - mean[:, None]
    terms = d * d / 3
    return ((terms[:, 0] + terms[:, 1]) + terms[:, 2]) + terms[:, 3]


def _divide(cppn: WeightFunction, nodes: np.ndarray, outgoing: bool, params: SearchParams) -> _Tree:
    """Division and initialisation: every node's quadtree, all nodes at once."""
    owner = np.arange(len(nodes))
    centre = np.tile([params.center_x, params.center_y], (len(nodes), 1))
    half = np.array([params.width, params.height]) / 2
    tree = _Tree([], [], [], [], [], [], [])
    level = 1
    while owner.size:
        children = centre[:, None, :] + CHILD_SIGNS * (half / 2)  # (n, 4, 2)
        points = children.reshape(-1, 2)
        query = _query(nodes[np.repeat(owner, 4)], points, outgoing)
        if params.leo:
            values = _evaluate(cppn, query, True)
            w, leo = values[:, 0].reshape(-1, 4), values[:, 1].reshape(-1, 4)
        else:
            w = _evaluate(cppn, query).reshape(-1, 4)
            leo = np.zeros((0, 4))
        var = _variance(w)
        if level < params.initial_depth:
            divide = np.ones(len(owner), bool)
        elif level < params.max_depth:
            divide = var > params.division_threshold
        else:
            divide = np.zeros(len(owner), bool)
        child_cell = np.full((len(owner), 4), -1, np.int64)
        n_next = 4 * int(divide.sum())
        child_cell[divide] = np.arange(n_next).reshape(-1, 4)
        tree.owner.append(owner)
        tree.centre.append(centre)
        tree.weights.append(w)
        tree.leo.append(leo)
        tree.variance.append(var)
        tree.child_cell.append(child_cell)
        tree.half.append(half)
        owner = np.repeat(owner[divide], 4)
        centre = children[divide].reshape(-1, 2)
        half = half / 2
        level += 1
    return tree


def _extract(
    cppn: WeightFunction,
    nodes: np.ndarray,
    tree: _Tree,
    outgoing: bool,
    params: SearchParams,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pruning and extraction: (node index, point, value) of every expressed point. The walk
    goes level by level; the band check of every level's candidates is one call."""
    owners, centres, values, leos, halves = [], [], [], [], []
    descend = np.ones(len(tree.owner[0]), bool)  # every root is walked
    for k in range(len(tree.owner)):
        cells = np.flatnonzero(descend)
        child = tree.child_cell[k][cells]  # (m, 4)
        last = k + 1 == len(tree.owner)
        child_var = np.zeros(child.shape)
        has = child >= 0
        if not last:
            child_var[has] = tree.variance[k + 1][child[has]]
        deeper = has & (child_var > params.variance_threshold)
        descend = np.zeros(0 if last else len(tree.owner[k + 1]), bool)
        descend[child[deeper]] = True
        # the other children are candidates, their neighbours one parent half size away
        cell, which = np.nonzero(~deeper)
        cell = cells[cell]
        half = tree.half[k]
        centres.append(tree.centre[k][cell] + CHILD_SIGNS[which] * (half / 2))
        values.append(tree.weights[k][cell, which])
        if params.leo:
            leos.append(tree.leo[k][cell, which])
        owners.append(tree.owner[k][cell])
        halves.append(np.broadcast_to(half, (cell.size, 2)))
    owner, centre, w = np.concatenate(owners), np.concatenate(centres), np.concatenate(values)
    hx, hy = np.concatenate(halves).T
    if params.leo:  # only the points the LEO expresses are band-checked
        lit = np.concatenate(leos) > params.leo_threshold
        owner, centre, w, hx, hy = owner[lit], centre[lit], w[lit], hx[lit], hy[lit]
    zero = np.zeros_like(hx)
    # left, right, top, bottom (MultiNEAT's names for −x, +x, −y, +y)
    shifts = np.stack(
        [np.column_stack(p) for p in ((-hx, zero), (hx, zero), (zero, -hy), (zero, hy))], axis=1
    )
    around = (centre[:, None, :] + shifts).reshape(-1, 2)
    near = _evaluate(cppn, _query(nodes[np.repeat(owner, 4)], around, outgoing), params.leo)
    near = near[:, 0] if params.leo else near
    d = np.abs(w[:, None] - near.reshape(-1, 4))
    band = np.maximum(np.minimum(d[:, 2], d[:, 3]), np.minimum(d[:, 0], d[:, 1]))
    keep = band > params.band_threshold
    keep &= np.abs(w * params.max_weight) >= params.weight_threshold
    return owner[keep], centre[keep], w[keep]


def search(
    cppn: WeightFunction, nodes: np.ndarray, outgoing: bool, params: SearchParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The quadtree search around each of ``nodes`` (n, 2): (node index (m,), point (m, 2),
    weight (m,)) of every connection it expresses, from the node (``outgoing``) or to it."""
    nodes = np.asarray(nodes, np.float64).reshape(-1, 2)
    if not len(nodes):
        return np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros(0)
    tree = _divide(cppn, nodes, outgoing, params)
    owner, points, w = _extract(cppn, nodes, tree, outgoing, params)
    return owner, points, w * params.max_weight


def _on_paths(
    n_fixed_in: int, n_out: int, n_nodes: int, sources: np.ndarray, targets: np.ndarray
) -> np.ndarray:
    """Which nodes lie on a path from an input (nodes 0 … I−1) to an output (I … I+O−1)."""

    def reach(start: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        seen = np.zeros(n_nodes, bool)
        seen[start] = True
        while True:
            new = b[seen[a] & ~seen[b]]
            if not new.size:
                return seen
            seen[new] = True

    forward = reach(np.arange(n_fixed_in), sources, targets)
    backward = reach(np.arange(n_fixed_in, n_fixed_in + n_out), targets, sources)
    return forward & backward


def discover(
    cppn: WeightFunction,
    inputs: np.ndarray,
    outputs: np.ndarray,
    params: SearchParams = SearchParams(),
) -> Discovered:
    """ES-HyperNEAT's network for weight function ``cppn`` between ``inputs`` (I, 2) and
    ``outputs`` (O, 2) (see the module doc)."""
    inputs = np.asarray(inputs, np.float64).reshape(-1, 2)
    outputs = np.asarray(outputs, np.float64).reshape(-1, 2)
    n_in, n_out = len(inputs), len(outputs)
    hidden: dict[tuple[float, float], int] = {}
    edges: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # (source, target key, w)

    def found(points: np.ndarray) -> np.ndarray:
        """Hidden numbers of points (new ones added, in order)."""
        return np.array([hidden.setdefault((x, y), len(hidden)) for x, y in points.tolist()])

    def empty(count: int, over: bool) -> Discovered:
        none = np.zeros(0, np.int64)
        return Discovered(n_in, n_out, np.zeros((0, 2)), none, none, np.zeros(0), count, over)

    owner, points, w = search(cppn, inputs, True, params)
    edges.append((owner, found(points) + n_in + n_out, w))
    frontier = np.arange(len(hidden))
    for _ in range(params.iteration_level):
        if len(hidden) > params.max_hidden:
            return empty(len(hidden), True)
        if not frontier.size:
            break
        coords = np.array(list(hidden))[frontier]
        before = len(hidden)
        owner, points, w = search(cppn, coords, True, params)
        edges.append((frontier[owner] + n_in + n_out, found(points) + n_in + n_out, w))
        frontier = np.arange(before, len(hidden))
    if len(hidden) > params.max_hidden:
        return empty(len(hidden), True)
    owner, points, w = search(cppn, outputs, False, params)
    known = np.array([hidden.get((x, y), -1) for x, y in points.tolist()], np.int64)
    on = known >= 0
    edges.append((known[on] + n_in + n_out, owner[on] + n_in, w[on]))

    sources = np.concatenate([e[0] for e in edges]).astype(np.int64)
    targets = np.concatenate([e[1] for e in edges]).astype(np.int64)
    weights = np.concatenate([e[2] for e in edges])
    n_nodes = n_in + n_out + len(hidden)
    kept = _on_paths(n_in, n_out, n_nodes, sources, targets)
    on = kept[sources] & kept[targets]
    sources, targets, weights = sources[on], targets[on], weights[on]
    # renumber the kept hidden nodes in coordinate order
    coords = np.array(list(hidden), np.float64).reshape(-1, 2)
    kept_hidden = np.flatnonzero(kept[n_in + n_out :])
    order = kept_hidden[np.lexsort((coords[kept_hidden, 1], coords[kept_hidden, 0]))]
    number = np.arange(n_nodes)
    number[n_in + n_out + order] = n_in + n_out + np.arange(order.size)
    sources, targets = number[sources], number[targets]
    by = np.lexsort((sources, targets))
    return Discovered(
        n_in,
        n_out,
        coords[order],
        sources[by],
        targets[by],
        weights[by],
        found=len(hidden),
    )


def network_params(
    networks: Sequence[Discovered],
    n_hidden: int | None = None,
    *,
    output_indices: Sequence[int] | np.ndarray | None = None,
    n_fixed: int | None = None,
) -> NetworkParams:
    """Dense parameters of discovered networks for the batched network: the substrate's
    ``n_fixed`` neurons (default: just the outputs) with output j at ``output_indices[j]``
    (default j), then the hidden nodes, padded to ``n_hidden`` (default: the batch's largest).
    A padded neuron, and a fixed one that is not an output, has no connections at all: it stays
    at σ(0) and feeds nothing, so a network's outputs do not depend on its padding. Biases are 0
    (ES-HyperNEAT has none)."""
    n_in, n_out = networks[0].n_inputs, networks[0].n_outputs
    outputs = np.arange(n_out) if output_indices is None else np.asarray(output_indices)
    fixed = n_out if n_fixed is None else int(n_fixed)
    largest = max(d.n_hidden for d in networks)
    size = fixed + (largest if n_hidden is None else max(n_hidden, largest))
    # node number (inputs, outputs, hidden) → neuron index, for nodes that are neurons
    neuron = np.concatenate([np.full(n_in, -1), outputs, fixed + np.arange(size - fixed)])
    pop = len(networks)
    w_in, w_rec = np.zeros((pop, size, n_in)), np.zeros((pop, size, size))
    for p, d in enumerate(networks):
        if (d.n_inputs, d.n_outputs) != (n_in, n_out):
            raise ValueError("networks of one batch must share their inputs and outputs")
        from_input = d.sources < n_in
        to = neuron[d.targets]
        w_in[p, to[from_input], d.sources[from_input]] = d.weights[from_input]
        rec = ~from_input
        w_rec[p, to[rec], neuron[d.sources[rec]]] = d.weights[rec]
    return NetworkParams(w_in, w_rec, np.zeros((pop, size)))
