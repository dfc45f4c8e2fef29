import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from neat_testing import evolved, genome

from hyper_trainers.algorithms.hyperneat import HyperNEATConfig
from hyper_trainers.neat.distance import Coefficients, GenePool, distance, distances

TABLE_1 = Coefficients.from_config(HyperNEATConfig())


def test_table_1_coefficients():
    assert TABLE_1 == Coefficients(2.0, 2.0, 0.5, 1.0, 20)


def test_hand_computed_distance_with_the_activation_term():
    # a: innovations 0 1 3 4 ; b: 0 1 2 3 5 6 (sig = code 0, gauss = code 1)
    a = genome(
        [(0, 0, 2, 1.0), (1, 1, 2, 2.0, False), (3, 0, 3, 0.5), (4, 3, 2, -1.0)],
        hidden=[(3, "gauss")],
    )
    b = genome(
        [
            (0, 0, 2, 0.0),
            (1, 1, 2, 2.5),
            (2, 1, 3, 1.0),
            (3, 0, 3, 1.5),
            (5, 0, 4, 1.0),
            (6, 4, 2, 1.0),
        ],
        hidden=[(3, "sig"), (4, "sig")],
    )
    # matching 0, 1, 3: |Δw| = 1, 0.5, 1 → W̄ = 2.5/3 (a disabled gene still matches)
    # excess: b's 5, 6 (beyond a's max 4) → E = 2; disjoint: a's 4, b's 2 → D = 2
    # A: gene 3 ends in node 3, gauss in a and sig in b → A = 1; N = 1 (fewer than 20 genes)
    expected = 2.0 * 2 + 2.0 * 2 + 0.5 * (2.5 / 3) + 1.0 * 1
    assert distance(a, b, TABLE_1) == pytest.approx(expected)
    assert distance(b, a, TABLE_1) == pytest.approx(expected)
    assert distance(a, a, TABLE_1) == 0.0


def test_large_genomes_normalise_by_the_larger_gene_count():
    a = genome([(i, 0, 2, 0.0) for i in range(1)] + [(i, 1, 2, 0.0) for i in range(1, 2)])
    conns = [(0, 0, 2, 0.0), (1, 1, 2, 0.0)]
    hidden = [(10 + i, "sig") for i in range(12)]
    extra = [(100 + 2 * i, 0, 10 + i, 0.0) for i in range(12)]
    extra += [(101 + 2 * i, 10 + i, 2, 0.0) for i in range(12)]
    b = genome(conns + extra, hidden=hidden)  # 26 genes, 24 excess
    assert distance(a, b, TABLE_1) == pytest.approx(2.0 * 24 / 26)
    assert distance(a, b, Coefficients(2.0, 2.0, 0.5, 1.0, 30)) == pytest.approx(2.0 * 24)


def test_empty_genomes():
    empty = genome([])
    full = genome([(0, 0, 2, 1.0), (3, 1, 2, 1.0)])
    assert distance(empty, full, TABLE_1) == distance(full, empty, TABLE_1) == 4.0
    assert distance(empty, empty, TABLE_1) == 0.0


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(0, 10_000), min_size=1, max_size=6), st.integers(0, 10_000))
def test_vectorised_distances_equal_pairwise_ones(seeds, ref):
    genomes = [evolved(s, s % 25, True) for s in seeds]
    reference = evolved(ref, ref % 25, True)
    many = distances(reference, GenePool(genomes), TABLE_1)
    assert many == pytest.approx([distance(reference, g, TABLE_1) for g in genomes])
    assert many == pytest.approx([distance(g, reference, TABLE_1) for g in genomes])
    assert np.all(many >= 0)
