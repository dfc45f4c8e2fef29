"""MAP-Elites' archive: cells, batch insertion, scores, sampling, state, and pyribs's semantics."""

from __future__ import annotations

import io
import json

import hypothesis.strategies as st
import numpy as np
import pytest
from hypothesis import given, settings

from hyper_trainers.core.elite_archive import CVT, IMPROVED, NEW, NOT_ADDED, EliteArchive, Grid


def test_grid_cells_are_closed_at_the_top_and_clip_outside():
    grid = Grid([(0.0, 1.0), (-2.0, 2.0)], [4, 2])
    descriptors = np.array(
        [[0.0, -2.0], [1.0, 2.0], [0.25, 0.0], [0.2499999999, -0.1], [-5.0, 9.0], [1e30, -1e30]]
    )
    # row-major: cell = 2 · x-cell + y-cell; 0.25 is the second cell's lower edge (a rounding
    # error below it still counts, pyribs's epsilon); 1e30 is clipped, not wrapped around
    np.testing.assert_array_equal(grid.index_of(descriptors), [0, 7, 3, 2, 1, 6])


def archive_1d(offset=0.0):
    return EliteArchive.grid([(0.0, 1.0)], [4], qd_score_offset=offset)


def test_batch_insertion_keeps_the_best_per_cell_and_judges_status_before_the_batch():
    archive = archive_1d()
    status = archive.add([0, 1, 2, 3], [1.0, 3.0, 3.0, 2.0], [[0.1], [0.2], [0.15], [0.9]])
    np.testing.assert_array_equal(status, [NEW, NEW, NEW, NEW])
    elites = archive.elites()
    np.testing.assert_array_equal(elites.cells, [0, 3])
    np.testing.assert_array_equal(elites.ids, [1, 3])  # 3.0 twice in cell 0: the first wins
    np.testing.assert_array_equal(elites.fitness, [3.0, 2.0])
    np.testing.assert_array_equal(elites.descriptors, [[0.2], [0.9]])
    # a tie with the elite does not replace it; a strictly better one does
    status = archive.add([4, 5, 6], [3.0, 2.5, 4.0], [[0.05], [0.95], [0.5]])
    np.testing.assert_array_equal(status, [NOT_ADDED, IMPROVED, NEW])
    np.testing.assert_array_equal(archive.elites().ids, [1, 6, 5])


def test_scores_best_and_coverage():
    archive = archive_1d(offset=-10.0)
    assert archive.qd_score == 0.0 and archive.coverage == 0.0 and archive.best() is None
    archive.add([7, 8, 9], [-4.0, 1.5, 0.5], [[0.0], [0.5], [1.0]])
    assert archive.num_elites == 3 and archive.coverage == 0.75
    assert archive.qd_score == pytest.approx((-4 + 10) + (1.5 + 10) + (0.5 + 10))
    best = archive.best()
    assert best is not None and best.ids.tolist() == [8] and best.fitness.tolist() == [1.5]


def test_bad_batches_are_refused_and_nothing_is_inserted():
    archive = archive_1d()
    with pytest.raises(ValueError, match="finite"):
        archive.add([0, 1], [1.0, np.nan], [[0.1], [0.2]])
    with pytest.raises(ValueError, match="finite"):
        archive.add([0], [1.0], [[np.inf]])
    with pytest.raises(ValueError, match="one value per descriptor"):
        archive.add([0], [1.0, 2.0], [[0.1], [0.2]])
    with pytest.raises(ValueError, match="non-negative integers"):
        archive.add([-1], [1.0], [[0.1]])
    with pytest.raises(ValueError, match="shape"):
        archive.add([0], [1.0], [[0.1, 0.2]])
    assert archive.num_elites == 0
    with pytest.raises(ValueError, match="above the limit"):
        Grid([(0.0, 1.0)] * 3, [1000, 1000, 1000])
    with pytest.raises(ValueError, match="2 cell counts for 1 ranges"):
        Grid([(0.0, 1.0)], [2, 2])


def test_sample_is_uniform_over_occupied_cells_and_seeded():
    archive = EliteArchive.grid([(0.0, 1.0), (0.0, 1.0)], [10, 10])
    with pytest.raises(ValueError, match="empty"):
        archive.sample(3, np.random.default_rng(0))
    archive.add([10, 20, 30], [1.0, 50.0, 2.0], [[0.05, 0.05], [0.5, 0.5], [0.95, 0.95]])
    drawn = archive.sample(3000, np.random.default_rng(4))
    again = archive.sample(3000, np.random.default_rng(4))
    np.testing.assert_array_equal(drawn.ids, again.ids)
    counts = np.array([np.sum(drawn.ids == i) for i in (10, 20, 30)])
    assert np.all(np.abs(counts - 1000) < 120)  # uniform, fitness aside: sd ≈ 26


def through_npz(arrays):
    """The arrays as a checkpoint's .npz gives them back."""
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    buffer.seek(0)
    with np.load(buffer, allow_pickle=False) as loaded:
        return {name: loaded[name] for name in loaded.files}


def round_trip(archive):
    state, arrays = archive.to_state()
    return EliteArchive.from_state(json.loads(json.dumps(state)), through_npz(arrays))


@pytest.mark.parametrize("kind", ["grid", "cvt"])
def test_state_round_trip_is_exact(kind):
    ranges = [(-1.0, 1.0), (0.0, 3.0)]
    rng = np.random.default_rng(2)
    if kind == "grid":
        archive = EliteArchive.grid(ranges, [5, 7], qd_score_offset=-1.0)
    else:
        archive = EliteArchive(CVT.fit(ranges, 12, rng, samples=2000), qd_score_offset=-1.0)
    rows = rng.uniform([-1.2, -0.2], [1.2, 3.2], (60, 2))
    archive.add(np.arange(60), rng.normal(size=60), rows)
    restored = round_trip(archive)
    for mine, theirs in zip(archive.elites(), restored.elites(), strict=True):
        np.testing.assert_array_equal(mine, theirs)
    assert restored.qd_score == archive.qd_score and restored.cells == archive.cells
    more = rng.uniform(-1, 3, (40, 2))
    fitness = rng.normal(size=40)
    np.testing.assert_array_equal(
        archive.add(np.arange(40), fitness, more), restored.add(np.arange(40), fitness, more)
    )
    np.testing.assert_array_equal(archive.elites().ids, restored.elites().ids)


def test_a_damaged_state_is_refused():
    archive = archive_1d()
    archive.add([0, 1], [1.0, 2.0], [[0.1], [0.9]])
    state, arrays = archive.to_state()
    with pytest.raises(ValueError, match="repeated"):
        EliteArchive.from_state(state, {**arrays, "cells": np.array([0, 0])})
    with pytest.raises(ValueError, match="differ in length"):
        EliteArchive.from_state(state, {**arrays, "ids": np.array([1])})
    with pytest.raises(ValueError, match="unknown tessellation"):
        EliteArchive.from_state({**state, "tessellation": {"kind": "hex"}}, arrays)
    with pytest.raises(ValueError, match="incomplete"):
        EliteArchive.from_state(state, {k: v for k, v in arrays.items() if k != "fitness"})


def test_cvt_centroids_are_seeded_and_cells_are_the_nearest_centroid():
    ranges = [(0.0, 10.0), (0.0, 1.0)]
    one = CVT.fit(ranges, 16, np.random.default_rng(9), samples=4000)
    two = CVT.fit(ranges, 16, np.random.default_rng(9), samples=4000)
    np.testing.assert_array_equal(one.centroids, two.centroids)
    assert np.all((one.centroids >= [0, 0]) & (one.centroids <= [10, 1]))
    # k-means spreads the cells: none empty of samples, none crowded
    points = np.random.default_rng(1).uniform([0, 0], [10, 1], (4000, 2))
    counts = np.bincount(one.index_of(points), minlength=16)
    assert counts.min() > 4000 / 16 / 3
    unit = (points - [0, 0]) / [10, 1]
    nearest = np.argmin(
        np.linalg.norm(unit[:, None] - one.centroids[None] / [10, 1], axis=2), axis=1
    )
    np.testing.assert_array_equal(one.index_of(points), nearest)


def pyribs_archives(kind):
    """(ours, pyribs's) archive of the same cells; the CVT's ranges are square, where distances
    scaled to the ranges (ours) and raw (pyribs's) pick the same nearest centroid."""
    ribs = pytest.importorskip("ribs.archives")
    if kind == "grid":
        ranges, dims = [(-1.0, 1.0), (0.0, 2.0)], [8, 5]
        theirs = ribs.GridArchive(solution_dim=3, dims=dims, ranges=ranges, qd_score_offset=-3.0)
        return EliteArchive.grid(ranges, dims, qd_score_offset=-3.0), theirs
    ranges = [(-1.0, 1.0), (0.0, 2.0)]
    cvt = CVT.fit(ranges, 40, np.random.default_rng(5), samples=5000)
    theirs = ribs.CVTArchive(
        solution_dim=3, centroids=cvt.centroids, ranges=ranges, qd_score_offset=-3.0
    )
    return EliteArchive(cvt, qd_score_offset=-3.0), theirs


@pytest.mark.parametrize("kind", ["grid", "cvt"])
def test_same_elites_as_pyribs(kind):
    ours, theirs = pyribs_archives(kind)
    rng = np.random.default_rng(11)
    solutions = []  # the genotype store: direct-encoding-like vectors, indexed by id
    for _ in range(30):
        batch = rng.normal(size=(50, 3))
        fitness = rng.integers(-2, 4, 50).astype(float)  # few values: ties within and across
        descriptors = rng.uniform([-1.3, -0.3], [1.3, 2.3], (50, 2))  # some outside the ranges
        # on the bounds, on cell edges, and a rounding error below an edge (pyribs's epsilon)
        descriptors[:4] = [[1.0, 2.0], [-1.0, 0.0], [0.25, 0.8], [-0.75 - 1e-12, 0.4 - 1e-12]]
        ids = np.arange(len(solutions), len(solutions) + 50)
        solutions.extend(batch)
        status = ours.add(ids, fitness, descriptors)
        np.testing.assert_array_equal(status, theirs.add(batch, fitness, descriptors)["status"])
    data = theirs.data()
    order = np.argsort(data["index"])
    elites = ours.elites()
    np.testing.assert_array_equal(elites.cells, data["index"][order])
    np.testing.assert_array_equal(elites.fitness, data["objective"][order])
    np.testing.assert_array_equal(elites.descriptors, data["measures"][order])
    np.testing.assert_array_equal(np.array(solutions)[elites.ids], data["solution"][order])
    assert ours.qd_score == pytest.approx(float(theirs.stats.qd_score), abs=1e-9)
    assert ours.coverage == pytest.approx(float(theirs.stats.coverage))
    assert ours.num_elites == theirs.stats.num_elites
    best = ours.best()
    assert best is not None and best.fitness[0] == theirs.stats.obj_max


def test_an_empty_archive_round_trips():
    archive = EliteArchive.grid([(0.0, 1.0)], [3])
    restored = round_trip(archive)
    assert restored.num_elites == 0 and restored.cells == 3


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), batches=st.integers(1, 5), size=st.integers(1, 30))
def test_a_batch_keeps_what_inserting_one_by_one_keeps(seed, batches, size):
    """The batch rule (fittest per cell, first on a tie, strictly better than the elite) is
    what inserting the candidates one at a time, in batch order, keeps."""
    rng = np.random.default_rng(seed)
    batched = EliteArchive.grid([(0.0, 1.0), (0.0, 1.0)], [3, 2])
    single = EliteArchive.grid([(0.0, 1.0), (0.0, 1.0)], [3, 2])
    for b in range(batches):
        ids = np.arange(b * size, (b + 1) * size)
        fitness = rng.integers(0, 3, size).astype(float)
        descriptors = rng.uniform(-0.2, 1.2, (size, 2))
        batched.add(ids, fitness, descriptors)
        for i in range(size):
            single.add(ids[i : i + 1], fitness[i : i + 1], descriptors[i : i + 1])
    for mine, theirs in zip(batched.elites(), single.elites(), strict=True):
        np.testing.assert_array_equal(mine, theirs)
