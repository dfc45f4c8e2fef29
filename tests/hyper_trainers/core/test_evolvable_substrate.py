"""The evolvable substrate (ES-HyperNEAT's decoding): quadtree, band pruning, iterated discovery,
path pruning, the link-expression output, the batch's padding, and agreement with MultiNEAT's
phenotype (with and without LEO)."""

from __future__ import annotations

import numpy as np
import pytest
from multineat_cppn import CPPNS, identify, on_paths, phenotype, random_cppn

from hyper_trainers.core.evolvable_substrate import (
    SearchParams,
    discover,
    network_params,
    search,
)
from hyper_trainers.core.network import BatchedNetwork

INPUTS = np.array([[-1.0, -1.0], [0.0, -1.0], [1.0, -1.0]])
OUTPUTS = np.array([[-0.5, 1.0], [0.5, 1.0]])


def ripples(c: np.ndarray) -> np.ndarray:
    return np.tanh(2 * np.sin(4 * (c[:, 0] - c[:, 2])) + 2 * np.cos(5 * (c[:, 1] - c[:, 3])))


class Counting:
    """A weight function that records where it was asked."""

    def __init__(self, f):
        self.f, self.asked = f, []

    def __call__(self, coords):
        self.asked.append(coords.copy())
        return self.f(coords)


def test_the_tree_of_the_defaults_is_three_levels_of_the_square():
    # initial = max depth 3: every node's tree has 4 + 16 + 64 points, the deepest an 8 × 8 grid
    cppn = Counting(lambda c: np.zeros(len(c)))
    search(cppn, INPUTS[:1], True, SearchParams())
    division = np.vstack(cppn.asked[:3])
    assert [len(a) for a in cppn.asked[:3]] == [4, 16, 64]
    assert np.all(division[:, :2] == INPUTS[0])  # outgoing: the node is the source
    grid = np.sort(np.unique(cppn.asked[2][:, 2]))
    assert grid.tolist() == [-0.875, -0.625, -0.375, -0.125, 0.125, 0.375, 0.625, 0.875]
    assert np.array_equal(np.unique(cppn.asked[0][:, 2:]), [-0.5, 0.5])
    # incoming: the node is the target; the centre and size move the square
    cppn.asked.clear()
    search(cppn, OUTPUTS[:1], False, SearchParams(center_x=1.0, width=4.0, height=1.0))
    first = cppn.asked[0]
    assert np.all(first[:, 2:] == OUTPUTS[0])
    assert sorted(set(first[:, 0])) == [0.0, 2.0] and sorted(set(first[:, 1])) == [-0.25, 0.25]


def test_a_uniform_pattern_expresses_nothing_and_is_not_divided_beyond_the_initial_depth():
    cppn = Counting(lambda c: np.full(len(c), 0.9))
    assert discover(cppn, INPUTS, OUTPUTS, SearchParams(initial_depth=1, max_depth=5)).n_hidden == 0
    # per search one level (4 points a node: no variance to divide), then their band check
    # (4 neighbours a point): from the 3 inputs, then (no hidden node found) to the 2 outputs
    assert [len(a) for a in cppn.asked] == [12, 48, 8, 32]


def test_division_follows_the_variance():
    # a step at x2 = 0.3: a cell is divided only while its children straddle it
    cppn = Counting(lambda c: np.where(c[:, 2] > 0.3, 1.0, -1.0))
    search(cppn, INPUTS[:1], True, SearchParams(initial_depth=1, max_depth=6))
    division = [np.unique(a[:, 2]).tolist() for a in cppn.asked[:-1]]  # the last: band checks
    assert division == [
        [-0.5, 0.5],  # the root's children straddle the step: all four are divided
        [-0.75, -0.25, 0.25, 0.75],  # the two (y) cells at x = 0.5: children at 0.25, 0.75
        [0.125, 0.375, 0.625, 0.875],  # only the cells at x = 0.25: children at 0.125, 0.375
        [0.0625, 0.1875, 0.3125, 0.4375],  # none straddles 0.3: division stops at level 4
    ]
    assert [len(a) for a in cppn.asked[:-1]] == [4, 16, 32, 64]


def test_band_pruning_expresses_a_ridge():
    # a ridge along x2 = 0.25, a level-3 cell wide: the level-2 cell holding it varies and is
    # descended into; its level-3 cells on the ridge do not vary and differ from both their
    # neighbours across (one level-2 half size away), so they are expressed; the rest are 0
    def ridge(c):
        return np.where(np.abs(c[:, 2] - 0.25) < 0.2, 1.0, 0.0)

    _, points, w = search(ridge, INPUTS[:1], True, SearchParams())
    assert sorted(map(tuple, points.tolist())) == [(0.25, y) for y in (-0.75, -0.25, 0.25, 0.75)]
    assert np.all(w == 5.0)  # max_weight 5 × the ridge's 1
    # the band test is strict: a difference of 1 is not above a threshold of 1
    assert len(search(ridge, INPUTS[:1], True, SearchParams(band_threshold=1.0))[1]) == 0


def test_the_weight_threshold_and_max_weight():
    _, _, w = search(ripples, INPUTS, True, SearchParams())
    assert np.abs(w).min() >= 0.2 and np.abs(w).max() <= 5.0
    _, _, strong = search(ripples, INPUTS, True, SearchParams(weight_threshold=4.0))
    assert 0 < len(strong) < len(w) and np.abs(strong).min() >= 4.0
    _, _, doubled = search(ripples, INPUTS, True, SearchParams(max_weight=10.0))
    assert np.allclose(np.sort(doubled)[-5:], 2 * np.sort(w)[-5:])


def test_iterated_discovery_finds_more_nodes_and_only_paths_are_kept():
    found = [discover(ripples, INPUTS, OUTPUTS, SearchParams(iteration_level=k)) for k in range(3)]
    assert found[0].found < found[1].found < found[2].found
    for d in found:
        n_in, n_out = d.n_inputs, d.n_outputs
        kept = on_paths(n_in, n_out, list(zip(d.sources, d.targets, d.weights, strict=True)))
        assert kept == set(range(n_in + n_out + d.n_hidden))  # every kept node is on a path
        assert np.all(d.targets >= n_in)  # nothing into an input
        assert not np.any((d.sources < n_in) & (d.targets < n_in + n_out))  # no input → output
        assert np.all((d.sources < n_in) | (d.sources >= n_in + n_out))  # nothing from an output
        pairs = set(zip(d.sources.tolist(), d.targets.tolist(), strict=True))
        assert len(pairs) == d.n_connections
    assert found[0].n_connections < found[1].n_connections < found[2].n_connections


def test_dead_ends_are_pruned():
    # hidden nodes are found from the inputs, but no output sees any of them
    def left_only(c):
        return np.where(c[:, 2] < 0.0, ripples(c), 0.0) * (c[:, 3] > -1)

    def towards_outputs_nothing(c):
        return np.where(np.isin(c[:, 3], OUTPUTS[:, 1]) & np.isin(c[:, 2], OUTPUTS[:, 0]), 0.0,
                        left_only(c))  # fmt: skip

    d = discover(towards_outputs_nothing, INPUTS, OUTPUTS, SearchParams())
    assert d.found > 0 and d.n_hidden == 0 and d.n_connections == 0


def test_the_cap_on_hidden_nodes():
    params = SearchParams(iteration_level=2, max_hidden=20)
    d = discover(ripples, INPUTS, OUTPUTS, params)
    assert d.over_cap and d.found > 20 and d.n_hidden == 0 and d.n_connections == 0
    assert not discover(ripples, INPUTS, OUTPUTS, SearchParams(iteration_level=2)).over_cap


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match="initial_depth <= max_depth"):
        SearchParams(initial_depth=4, max_depth=3)
    with pytest.raises(ValueError, match="max_depth <= 8"):
        SearchParams(max_depth=9)
    with pytest.raises(ValueError, match="max_weight must be positive"):
        SearchParams(max_weight=0)


def test_padding_does_not_change_a_network():
    small = discover(ripples, INPUTS, OUTPUTS, SearchParams(iteration_level=0))
    large = discover(ripples, INPUTS, OUTPUTS, SearchParams(iteration_level=2))
    alone = network_params([small])
    padded = network_params([large, small])
    assert alone.n_neurons == 2 + small.n_hidden and padded.n_neurons == 2 + large.n_hidden
    x = np.random.default_rng(0).uniform(-1, 1, (30, 1, 3))
    for activation in ("bipolar_sigmoid", "sigmoid"):  # σ(0) = 0 and σ(0) = 0.5
        a = BatchedNetwork(alone, activation=activation, activation_steps=3)
        b = BatchedNetwork(padded, activation=activation, activation_steps=3)
        for step in x:
            out_a = a.step(step[None])[0, :, :2]
            out_b = b.step(np.repeat(step[None], 2, axis=0))[1, :, :2]
            assert np.array_equal(out_a, out_b)


def test_the_network_has_the_discovered_weights():
    d = discover(ripples, INPUTS, OUTPUTS, SearchParams())
    p = network_params([d])
    n_in = d.n_inputs
    for s, t, w in zip(d.sources, d.targets, d.weights, strict=True):
        if s < n_in:
            assert p.w_in[0, t - n_in, s] == w
        else:
            assert p.w_rec[0, t - n_in, s - n_in] == w
    assert np.count_nonzero(p.w_in) + np.count_nonzero(p.w_rec) == d.n_connections
    assert not p.bias.any()


# --- MultiNEAT's ES-HyperNEAT, for the same CPPN function -------------------------------------


def ours_by_coordinates(d):
    coords = np.vstack([INPUTS, OUTPUTS, d.hidden]).tolist()
    return {
        (tuple(coords[s]), tuple(coords[t])): w
        for s, t, w in zip(d.sources, d.targets, d.weights, strict=True)
    }


def theirs_by_coordinates(cppn, links, max_depth=3):
    """MultiNEAT's connections on input → output paths, by their nodes' coordinates."""
    kept = on_paths(len(INPUTS), len(OUTPUTS), links)
    links = [(s, t, w) for s, t, w in links if s in kept and t in kept]
    place = identify(links, np.vstack([INPUTS, OUTPUTS]), cppn.mirror(), max_depth)
    assert set(place) >= kept  # every node placed, unambiguously
    return [((place[s], place[t]), w) for s, t, w in links], {place[i] for i in kept}


CASES = [
    ("gauss-sine", {}),
    ("gauss-sine", {"iteration_level": 2}),
    ("sigmoid-abs", {}),
    ("sigmoid-abs", {"iteration_level": 2, "BandThreshold": 0.2}),
    ("linear-gauss", {"InitialDepth": 2, "MaxDepth": 4, "DivisionThreshold": 0.01}),
    ("linear-gauss", {"iteration_level": 2, "VarianceThreshold": 0.01}),
]

OURS = {
    "InitialDepth": "initial_depth",
    "MaxDepth": "max_depth",
    "DivisionThreshold": "division_threshold",
    "VarianceThreshold": "variance_threshold",
    "BandThreshold": "band_threshold",
    "iteration_level": "iteration_level",
}


@pytest.mark.parametrize(("name", "params"), CASES)
def test_the_same_phenotype_as_multineat(name, params):
    pytest.importorskip("multineat")
    cppn = CPPNS[name]
    f = cppn.mirror()
    points = np.random.default_rng(1).uniform(-1, 1, (300, 4))
    assert np.array_equal(f(points), cppn.multineat_outputs(points))  # the same CPPN function

    coords, links = phenotype(cppn, INPUTS, OUTPUTS, **params)
    search_params = SearchParams(max_hidden=4096, **{OURS[k]: v for k, v in params.items()})
    ours = discover(f, INPUTS, OUTPUTS, search_params)
    assert ours.n_hidden > 0
    assert_same_phenotype(cppn, coords, links, ours, search_params.max_depth)


def assert_same_phenotype(cppn, coords, links, ours, max_depth=3):
    """MultiNEAT's phenotype (its ``coords`` and ``links``) is our ``ours``."""
    theirs, nodes = theirs_by_coordinates(cppn, links, max_depth)
    # the same hidden nodes, at the same coordinates
    fixed = set(map(tuple, np.vstack([INPUTS, OUTPUTS]).tolist()))
    assert nodes - fixed == set(map(tuple, ours.hidden.tolist()))
    # the same connections with the same weights, each once
    mine = ours_by_coordinates(ours)
    assert len(theirs) == len(mine) == len(dict(theirs))
    assert dict(theirs) == mine
    # MultiNEAT found as many nodes before pruning (it keeps them all as neurons)
    assert len(coords) - len(INPUTS) - len(OUTPUTS) == ours.found


def test_the_same_phenotype_as_multineat_with_leo():
    # random CPPNs with a weight output and a link-expression output: MultiNEAT's own step, or
    # a sigmoid that the threshold cuts anywhere
    pytest.importorskip("multineat")
    rng = np.random.default_rng(2)
    changed = kept = 0
    for case in range(80):
        step = case % 2 == 0
        cppn = random_cppn(rng, ("TANH", "UNSIGNED_STEP" if step else "SIGNED_SIGMOID"))
        f = cppn.mirror(0, 1)
        points = rng.uniform(-1, 1, (100, 4))
        for k in (0, 1):
            assert np.array_equal(f(points)[:, k], cppn.multineat_outputs(points, k))
        threshold = 0.1 if step else float(rng.uniform(0.0, 0.9))
        coords, links = phenotype(cppn, INPUTS, OUTPUTS, Leo=True, LeoThreshold=threshold)
        params = SearchParams(max_hidden=4096, leo=True, leo_threshold=threshold)
        ours = discover(f, INPUTS, OUTPUTS, params)
        assert_same_phenotype(cppn, coords, links, ours)
        without = discover(cppn.mirror(), INPUTS, OUTPUTS, SearchParams(max_hidden=4096))
        changed += (without.found, without.n_connections) != (ours.found, ours.n_connections)
        kept += ours.n_hidden > 0
    assert changed >= 30 and kept >= 5  # 43 and 9: the LEO mattered, and networks were found


def test_an_leo_that_always_or_never_expresses():
    on = discover(ripples, INPUTS, OUTPUTS)
    assert on.n_connections > 0

    def with_leo(value):
        return lambda c: np.column_stack([ripples(c), np.full(len(c), value)])

    every = discover(with_leo(1.0), INPUTS, OUTPUTS, SearchParams(leo=True))
    assert ours_by_coordinates(every) == ours_by_coordinates(on) and every.found == on.found
    never = discover(with_leo(0.1), INPUTS, OUTPUTS, SearchParams(leo=True))  # not above 0.1
    assert never.found == never.n_connections == 0
    nan = discover(with_leo(np.nan), INPUTS, OUTPUTS, SearchParams(leo=True, leo_threshold=0.0))
    assert nan.found == 0  # a non-finite LEO expresses nothing
    with pytest.raises(ValueError, match="leo_threshold must lie in"):
        SearchParams(leo=True, leo_threshold=1.0)


def test_a_second_iteration_needs_iterated_discovery():
    pytest.importorskip("multineat")
    cppn = CPPNS["gauss-sine"]
    one, _ = phenotype(cppn, INPUTS, OUTPUTS)
    two, _ = phenotype(cppn, INPUTS, OUTPUTS, iteration_level=2)
    ours = [
        discover(cppn.mirror(), INPUTS, OUTPUTS, SearchParams(iteration_level=k)) for k in (1, 2)
    ]
    assert len(one) < len(two) and ours[0].found < ours[1].found
    assert (len(one) - 5, len(two) - 5) == (ours[0].found, ours[1].found)


def test_multineat_searches_nodes_again_from_iteration_level_3():
    # documented difference: its set of unexplored nodes is never emptied, so from the third
    # iteration on it searches the first hidden nodes again and repeats their connections
    pytest.importorskip("multineat")
    cppn = CPPNS["gauss-sine"]
    _, links = phenotype(cppn, INPUTS, OUTPUTS, iteration_level=3)
    theirs, _ = theirs_by_coordinates(cppn, links)
    ours = ours_by_coordinates(
        discover(cppn.mirror(), INPUTS, OUTPUTS, SearchParams(iteration_level=3))
    )
    assert len(theirs) > len(ours)
    assert dict(theirs) == ours  # the same connections, some of theirs twice
