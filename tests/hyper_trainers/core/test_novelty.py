"""Novelty, its archive and the objectives, on cases worked by hand."""

from __future__ import annotations

import json
import math

import hypothesis.strategies as st
import numpy as np
import pytest
from hypothesis import given, settings
from scipy.spatial.distance import cdist
from test_elite_archive import through_npz

from hyper_trainers.core import novelty as novelty_module
from hyper_trainers.core.novelty import (
    OBJECTIVES,
    NoveltyArchive,
    NoveltyConfig,
    local_competition,
    nearest,
    novelty,
)
from hyper_trainers.core.typed_config import ConfigError, from_dict

# Raw descriptors in ranges x ∈ [0, 10], y ∈ [0, 5]; scaled to the unit square they are
# A (0, 0), B (0.3, 0.4), C (0.6, 0), D (0.6, 0.8): the distances are 3-4-5 triangles,
# AB = BC = BD = 0.5, AC = 0.6, CD = 0.8, AD = 1.
RANGES = [(0.0, 10.0), (0.0, 5.0)]
POINTS = np.array([[0.0, 0.0], [3.0, 2.0], [6.0, 0.0], [6.0, 4.0]])
# E, archived, scaled (0, 1): AE = 1, BE = √0.45, CE = √1.36, DE = √0.4
ARCHIVED = np.array([[0.0, 5.0]])
EMPTY = np.empty((0, 2))


def test_novelty_of_four_points_by_hand():
    np.testing.assert_allclose(novelty(POINTS, EMPTY, 2, RANGES), [0.55, 0.5, 0.55, 0.65])
    np.testing.assert_allclose(novelty(POINTS, EMPTY, 1, RANGES), [0.5, 0.5, 0.5, 0.5])


def test_the_archive_counts_as_neighbours():
    np.testing.assert_allclose(
        novelty(POINTS, ARCHIVED, 2, RANGES), [0.55, 0.5, 0.55, (0.5 + math.sqrt(0.4)) / 2]
    )
    np.testing.assert_allclose(
        novelty(POINTS, ARCHIVED, 3, RANGES), [2.1 / 3, 0.5, 1.9 / 3, (1.3 + math.sqrt(0.4)) / 3]
    )


def test_k_beyond_the_population_and_archive_averages_over_all_others():
    expected = [
        (0.5 + 0.6 + 1 + 1) / 4,
        (0.5 * 3 + math.sqrt(0.45)) / 4,
        (0.5 + 0.6 + 0.8 + math.sqrt(1.36)) / 4,
        (0.5 + 0.8 + 1 + math.sqrt(0.4)) / 4,
    ]
    np.testing.assert_allclose(novelty(POINTS, ARCHIVED, 50, RANGES), expected)
    distances, neighbours = nearest(POINTS, ARCHIVED, 50, RANGES)
    assert distances.shape == neighbours.shape == (4, 4)


def test_a_lone_individual_has_novelty_zero():
    np.testing.assert_array_equal(novelty(POINTS[:1], EMPTY, 3, RANGES), [0.0])


def test_ties_in_distance_go_to_the_lower_row_and_duplicates_are_at_distance_zero():
    _, neighbours = nearest(POINTS, EMPTY, 3, RANGES)
    np.testing.assert_array_equal(neighbours[1], [0, 2, 3])  # A, C, D all at 0.5 from B
    twins = np.array([[1.0, 1.0], [1.0, 1.0], [9.0, 4.0]])
    np.testing.assert_allclose(novelty(twins, EMPTY, 1, RANGES)[:2], [0.0, 0.0])


def test_distances_are_measured_in_the_scaled_space():
    # the same scaled points in other units have the same novelty
    stretched = POINTS * [100.0, 0.01]
    ranges = [(0.0, 1000.0), (0.0, 0.05)]
    np.testing.assert_allclose(
        novelty(stretched, EMPTY, 2, ranges), novelty(POINTS, EMPTY, 2, RANGES)
    )


def test_chunked_distances_equal_the_whole_matrix(monkeypatch):
    rng = np.random.default_rng(3)
    population, archive = rng.random((37, 3)), rng.random((11, 3))
    ranges = [(0.0, 1.0)] * 3
    whole = cdist(population, np.concatenate([population, archive]))
    np.fill_diagonal(whole[:, :37], np.inf)
    expected = np.sort(whole, axis=1)[:, :5].mean(axis=1)
    monkeypatch.setattr(novelty_module, "CHUNK_FLOATS", 7)  # one row per chunk
    np.testing.assert_allclose(novelty(population, archive, 5, ranges), expected)


@pytest.mark.parametrize(
    ("descriptors", "k", "ranges", "message"),
    [
        (POINTS, 0, RANGES, "k must be a positive integer"),
        (POINTS, 2.5, RANGES, "k must be a positive integer"),
        (POINTS[:, :1], 2, RANGES, "shape"),
        (np.array([[np.nan, 0.0]]), 2, RANGES, "finite"),
        (POINTS, 2, [(1.0, 1.0), (0.0, 1.0)], "low < high"),
    ],
)
def test_bad_input_is_one_clear_error(descriptors, k, ranges, message):
    with pytest.raises(ValueError, match=message):
        novelty(descriptors, EMPTY, k, ranges)


def test_local_competition_by_hand_with_nan_fitness():
    fitness = np.array([1.0, 3.0, 2.0, np.nan])
    # A's neighbours B, C beat it; B's (A, C on the tie with D) lose; C beats A; D (NaN) none
    np.testing.assert_array_equal(
        local_competition(POINTS, fitness, EMPTY, np.empty(0), 2, RANGES), [0, 2, 1, 0]
    )
    # with k = 3, B's neighbours are A, C, D: it beats all three, NaN included
    assert local_competition(POINTS, fitness, EMPTY, np.empty(0), 3, RANGES)[1] == 3
    # an equal fitness is not beaten; the archive's fitness counts (E is D's second neighbour)
    scores = local_competition(POINTS, [1.0, 1.0, 1.0, 5.0], ARCHIVED, [4.0], 2, RANGES)
    np.testing.assert_array_equal(scores, [0, 0, 0, 2])


def test_objectives_by_hand():
    fitness = np.array([0.0, 10.0, 5.0, np.nan])
    scores = np.array([1.0, 0.0, 0.5, 2.0])
    np.testing.assert_array_equal(OBJECTIVES["novelty"](fitness, scores, 0.3), scores)
    # fitness scaled [0, 1, 0.5, 0] (NaN worst), novelty scaled [0.5, 0, 0.25, 1]
    np.testing.assert_allclose(
        OBJECTIVES["fitness+novelty"](fitness, scores, 0.5), [0.25, 0.5, 0.375, 0.5]
    )
    np.testing.assert_allclose(OBJECTIVES["fitness+novelty"](fitness, scores, 0.0), [0, 1, 0.5, 0])
    constant = OBJECTIVES["fitness+novelty"](np.ones(3), np.ones(3), 0.5)
    np.testing.assert_array_equal(constant, [0.0, 0.0, 0.0])


def threshold_archive(**changes):
    base = {"threshold": 0.5, "window": 2, "raise_above": 1, "threshold_floor": 0.1}
    return NoveltyArchive(NoveltyConfig(**{**base, **changes}), dim=1)


def step(archive, scores, rng=None):
    scores = np.asarray(scores, dtype=float)
    column = scores[:, None]
    return archive.update(column, scores, scores, rng or np.random.default_rng(0))


def test_threshold_addition_and_its_dynamics():
    archive = threshold_archive()
    np.testing.assert_array_equal(step(archive, [0.4, 0.6, 0.5]), [False, True, False])
    assert archive.threshold == 0.5  # the window (2 generations) is not over
    step(archive, [0.7, 0.9])  # 3 added in the window: more than 1, raised by 20 %
    assert archive.threshold == pytest.approx(0.6) and len(archive) == 3
    step(archive, [0.1])
    step(archive, [0.2])  # a window with nothing added: lowered by 5 %
    assert archive.threshold == pytest.approx(0.57)
    step(archive, [0.1])
    step(archive, [0.9])  # one added: neither raised nor lowered
    assert archive.threshold == pytest.approx(0.57)
    np.testing.assert_allclose(archive.descriptors[:, 0], [0.6, 0.7, 0.9, 0.9])
    np.testing.assert_allclose(archive.fitness, [0.6, 0.7, 0.9, 0.9])


def test_the_threshold_never_falls_below_its_floor():
    archive = threshold_archive(window=1, threshold_floor=0.45)
    for _ in range(5):
        step(archive, [0.0])
    assert archive.threshold == 0.45


def test_capacity_keeps_the_newest():
    archive = threshold_archive(capacity=3, threshold=0.1)
    step(archive, [1.0, 2.0])
    step(archive, [3.0, 4.0])
    np.testing.assert_array_equal(archive.descriptors[:, 0], [2.0, 3.0, 4.0])


def test_random_addition_is_the_seeded_generator_s():
    config = NoveltyConfig(addition="random", probability=0.3)
    masks = []
    for seed in (7, 7, 8):
        archive = NoveltyArchive(config, dim=1)
        masks.append(step(archive, np.linspace(0, 1, 400), np.random.default_rng(seed)))
    np.testing.assert_array_equal(masks[0], masks[1])
    assert not np.array_equal(masks[0], masks[2])
    assert 0.2 < masks[0].mean() < 0.4  # about the probability: 400 draws, sd 0.023


def test_state_round_trip_is_exact_and_resumes_the_same():
    config = NoveltyConfig(addition="random", probability=0.5, capacity=50)
    archive = NoveltyArchive(config, dim=2)
    rng = np.random.default_rng(1)
    data = rng.random((30, 2))
    archive.update(data, data[:, 0], data[:, 1], rng)
    state, arrays = archive.to_state()
    restored = NoveltyArchive.from_state(json.loads(json.dumps(state)), through_npz(arrays))
    np.testing.assert_array_equal(restored.descriptors, archive.descriptors)
    np.testing.assert_array_equal(restored.fitness, archive.fitness)
    assert restored.to_state()[0] == state
    more = rng.random((20, 2))
    twin = np.random.default_rng(5)
    a = archive.update(more, more[:, 0], more[:, 1], np.random.default_rng(5))
    b = restored.update(more, more[:, 0], more[:, 1], twin)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(restored.descriptors, archive.descriptors)


def test_threshold_state_round_trip_keeps_the_window_counters():
    archive = threshold_archive()
    step(archive, [0.9, 0.8])  # mid-window: two added, one generation counted
    restored = NoveltyArchive.from_state(*archive.to_state())
    step(archive, [0.1])
    step(restored, [0.1])
    assert restored.threshold == archive.threshold == pytest.approx(0.6)


def test_a_damaged_state_is_refused():
    state, arrays = threshold_archive().to_state()
    with pytest.raises(ValueError, match="incomplete"):
        NoveltyArchive.from_state({k: v for k, v in state.items() if k != "dim"}, arrays)
    with pytest.raises(ValueError, match="do not match"):
        NoveltyArchive.from_state(state, {"descriptors": np.zeros((2, 1)), "fitness": np.zeros(1)})


def test_config_rejects_unknown_keys_and_bad_values():
    with pytest.raises(ConfigError, match="unknown key"):
        from_dict(NoveltyConfig, {"kk": 3})
    with pytest.raises(ConfigError, match="lower_factor"):
        NoveltyConfig(lower_factor=1.5)
    with pytest.raises(ConfigError, match="addition"):
        from_dict(NoveltyConfig, {"addition": "sometimes"})


def test_the_weight_is_a_share():
    with pytest.raises(ValueError, match="weight"):
        OBJECTIVES["fitness+novelty"](np.ones(2), np.ones(2), 1.5)


@settings(max_examples=40, deadline=None)
@given(
    population=st.integers(1, 12),
    archived=st.integers(0, 6),
    dim=st.integers(1, 3),
    k=st.integers(1, 20),
    seed=st.integers(0, 2**32 - 1),
)
def test_nearest_and_novelty_agree_with_the_whole_distance_matrix(
    population, archived, dim, k, seed
):
    rng = np.random.default_rng(seed)
    low = rng.uniform(-5, 0, dim)
    high = low + rng.uniform(0.5, 10, dim)
    points = rng.uniform(low, high, (population + archived, dim))
    points[rng.random(len(points)) < 0.2] = points[0]  # twins: ties at distance 0
    unit = (points - low) / (high - low)
    whole = cdist(unit[:population], unit)
    np.fill_diagonal(whole[:, :population], np.inf)
    width = min(k, population + archived - 1)
    distances, _ = nearest(points[:population], points[population:], k, np.c_[low, high])
    np.testing.assert_allclose(distances, np.sort(whole, axis=1)[:, :width], atol=1e-12)
    expected = np.sort(whole, axis=1)[:, :width].mean(axis=1) if width else np.zeros(population)
    scores = novelty(points[:population], points[population:], k, np.c_[low, high])
    np.testing.assert_allclose(scores, expected, atol=1e-12)
