import json

import numpy as np
import pytest
from hypothesis import given, settings
from neat_testing import FUNCTIONS, evolved_genomes, genome

from hyper_trainers.neat.config import NEATConfig
from hyper_trainers.neat.genes import NodeKind
from hyper_trainers.neat.genome import Genome, pack, unpack
from hyper_trainers.neat.innovation import InnovationTracker
from hyper_trainers.neat.operators import (
    GenomeSpec,
    add_link,
    add_node,
    crossover,
    initial_genome,
    mutate_weights,
    toggle_enable,
)

SPEC = GenomeSpec(2, 1, FUNCTIONS, "sig", ("gauss",))


def test_initial_genome_links_inputs_and_bias_to_outputs_with_shared_innovations(rng):
    spec = GenomeSpec(3, 2, FUNCTIONS, "sig", FUNCTIONS)
    a, b = initial_genome(spec, NEATConfig(), rng), initial_genome(spec, NEATConfig(), rng)
    a.check()
    assert a.nodes.tolist() == [0, 1, 2, 3, 4, 5]
    assert [NodeKind(k) for k in a.kinds] == [NodeKind.INPUT] * 3 + [NodeKind.BIAS] + [
        NodeKind.OUTPUT
    ] * 2
    assert a.innovations.tolist() == list(range(8)) == b.innovations.tolist()
    assert set(zip(a.sources.tolist(), a.targets.tolist(), strict=True)) == {
        (s, t) for s in range(4) for t in (4, 5)
    }
    assert np.all(np.abs(a.weights) <= 3.0) and not np.array_equal(a.weights, b.weights)


def test_bad_genomes_are_refused():
    with pytest.raises(ValueError, match="targets"):
        genome([(0, 2, 0, 1.0)])
    with pytest.raises(ValueError, match="twice"):
        genome([(0, 0, 2, 1.0), (1, 0, 2, 1.0)])
    with pytest.raises(ValueError, match="unknown nodes"):
        genome([(0, 0, 9, 1.0)])
    with pytest.raises(ValueError, match="not in"):
        genome([], hidden=[(3, "tanh")])


def test_tracker_shares_numbers_within_a_generation_only():
    t = InnovationTracker(next_node=10, next_innovation=100)
    assert t.link(0, 5) == 100 and t.link(1, 5) == 101 and t.link(0, 5) == 100
    assert t.split(7, 0, 5) == (10, 102, 103) == t.split(7, 0, 5)
    assert t.split(8, 1, 5) == (11, 104, 105)
    t.new_generation()
    assert t.link(0, 5) == 106 and t.split(7, 0, 5) == (12, 107, 108)
    again = InnovationTracker.from_state(json.loads(json.dumps(t.state())))
    assert again.state() == t.state() and again.split(7, 0, 5) == (12, 107, 108)


def test_add_node_splits_a_link_and_identical_splits_share_markings(rng):
    g = genome([(0, 0, 3, 0.7), (1, 1, 3, -0.2, False)], n_inputs=2)
    tracker = InnovationTracker(4, 2)
    child = add_node(g, SPEC, tracker, rng)
    child.check()
    assert child.nodes.tolist() == [0, 1, 2, 3, 4]
    assert child.functions[child.activations[-1]] == "gauss"
    genes = {c.innovation: c for c in child.connection_genes()}
    assert not genes[0].enabled  # the only enabled link was split
    assert (genes[2].source, genes[2].target, genes[2].weight) == (0, 4, 1.0)
    assert (genes[3].source, genes[3].target, genes[3].weight) == (4, 3, 0.7)
    other = add_node(g, SPEC, tracker, np.random.default_rng(99))
    assert other.innovations.tolist() == child.innovations.tolist()
    assert other.nodes.tolist() == child.nodes.tolist()


def test_add_link_adds_one_new_pair_and_feed_forward_refuses_cycles(rng):
    # 0 -> 4 -> 3 (output) : hidden 4; a link 3 -> 4 would close a cycle
    g = genome([(0, 0, 4, 1.0), (1, 4, 3, 1.0)], hidden=[(4, "sig")], n_inputs=2)
    ff = NEATConfig(feed_forward=True, add_link_tries=200)
    tracker = InnovationTracker(5, 2)
    for seed in range(30):
        child = add_link(g, ff, tracker, np.random.default_rng(seed))
        child.check()
        assert child.topological_order()  # still acyclic
        assert child.n_connections in (2, 3)
    recurrent = NEATConfig(feed_forward=False, add_link_tries=200)
    pairs = set()
    for seed in range(60):
        child = add_link(g, recurrent, tracker, np.random.default_rng(seed))
        new = set(zip(child.sources.tolist(), child.targets.tolist(), strict=True)) - {
            (0, 4),
            (4, 3),
        }
        pairs |= new
    assert (3, 4) in pairs or (4, 4) in pairs  # recurrent links happen
    assert all(t in (3, 4) for _, t in pairs)  # never into an input or the bias


def test_weight_mutation_perturbs_replaces_and_clamps(rng):
    g = genome([(0, 0, 2, 2.9), (1, 1, 2, -1.0)])
    config = NEATConfig(weight_perturb_power=0.5, weight_replace_probability=0.0)
    for _ in range(50):
        child = mutate_weights(g, config, rng)
        assert np.all(np.abs(child.weights - g.weights) <= 0.5 + 1e-12)
        assert np.all(np.abs(child.weights) <= 3.0)
    replaced = mutate_weights(g, NEATConfig(weight_replace_probability=1.0), rng)
    assert np.all(np.abs(replaced.weights - g.weights) > 0)
    flipped = toggle_enable(g, rng)
    assert (flipped.enabled != g.enabled).sum() == 1


def test_crossover_aligns_by_innovation():
    fit = genome(
        [(0, 0, 2, 1.0), (2, 1, 2, 2.0), (5, 0, 3, 3.0), (6, 3, 2, 4.0)], hidden=[(3, "sig")]
    )
    weak = genome([(0, 0, 2, -1.0), (3, 1, 2, -3.0)])
    config = NEATConfig(disabled_inherit_probability=0.0)
    took_other = 0
    for seed in range(40):
        child = crossover(fit, 2.0, weak, 1.0, config, np.random.default_rng(seed))
        child.check()
        # the fitter parent's genes exactly: matching 0 from either, disjoint 2, excess 5, 6
        assert child.innovations.tolist() == [0, 2, 5, 6]
        assert child.weights[1:].tolist() == [2.0, 3.0, 4.0]
        assert child.weights[0] in (1.0, -1.0)
        took_other += child.weights[0] == -1.0
    assert 5 < took_other < 35
    swapped = crossover(weak, 1.0, fit, 2.0, config, np.random.default_rng(0))
    assert swapped.innovations.tolist() == [0, 2, 5, 6]


def test_crossover_disables_genes_disabled_in_either_parent_with_the_set_probability():
    a = genome([(0, 0, 2, 1.0, False), (1, 1, 2, 1.0)])
    b = genome([(0, 0, 2, 1.0), (1, 1, 2, 1.0)])
    off = [
        not crossover(a, 1.0, b, 1.0, NEATConfig(), np.random.default_rng(s)).enabled[0]
        for s in range(400)
    ]
    assert 0.68 < np.mean(off) < 0.82  # Stanley's 75 %
    always = crossover(
        a, 1.0, b, 1.0, NEATConfig(disabled_inherit_probability=1.0), np.random.default_rng(1)
    )
    assert always.enabled.tolist() == [False, True]


def test_crossover_on_equal_fitness_prefers_the_smaller_genome():
    small = genome([(0, 0, 2, 1.0)])
    big = genome([(0, 0, 2, 1.0), (4, 1, 2, 1.0)])
    child = crossover(big, 1.0, small, 1.0, NEATConfig(), np.random.default_rng(0))
    assert child.innovations.tolist() == [0]


@settings(max_examples=40, deadline=None)
@given(evolved_genomes(feed_forward=True))
def test_mutated_feed_forward_genomes_stay_valid_and_acyclic(g):
    g.check()
    order = g.topological_order()
    assert set(order) == set(g.nodes[g.kinds >= NodeKind.OUTPUT].tolist())


@settings(max_examples=30, deadline=None)
@given(evolved_genomes(feed_forward=False))
def test_genomes_round_trip_through_json_and_arrays(g):
    g.check()
    again = Genome.from_json(json.loads(json.dumps(g.to_json())), g.functions)
    for name in ("nodes", "kinds", "activations", "innovations", "weights", "enabled"):
        assert np.array_equal(getattr(again, name), getattr(g, name))
    packed = unpack(pack([g, g], "x_"), "x_", g.functions)
    assert all(np.array_equal(p.weights, g.weights) for p in packed)
