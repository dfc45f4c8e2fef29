"""The friction raster and point lookups: half-open insideness, fill rules, painter's order."""

from __future__ import annotations

import dataclasses
import math
import tracemalloc
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.vivae_gym.builders import rect
from vivae_gym import raster
from vivae_gym.raster import friction_raster
from vivae_gym.scenario import (
    NO_SURFACE,
    Pose,
    Region,
    Scenario,
    Surface,
    insideness,
    list_scenarios,
    load_scenario,
)
from vivae_gym.scenario.limits import RASTER_BYTES_PER_CELL


def scenario(width, height, *surfaces: Surface) -> Scenario:
    return Scenario("test", width, height, (Pose(1.0, 1.0),), tuple(surfaces))


def grid_lookup(s: Scenario) -> np.ndarray:
    """friction_at at every integer point of the raster, in raster layout."""
    rows, cols = np.mgrid[0 : friction_raster(s).shape[0], 0 : friction_raster(s).shape[1]]
    return s.friction_at(cols.astype(np.float64), rows.astype(np.float64))


# --------------------------------------------------------------------------- half-open rule


@pytest.mark.parametrize("x, y, w, h", [(2, 3, 5, 4), (2.5, 3.25, 5.5, 4.5), (0, 0, 10, 8)])
def test_rect_is_half_open_in_point_lookup(x, y, w, h):
    s = scenario(12, 10, Surface("road", 1.0, (rect(x, y, w, h),)))
    eps = 1e-9
    assert s.friction_at(x, y) == 1.0  # top-left corner is inside
    assert s.friction_at(x + w - eps, y + h - eps) == 1.0
    assert s.friction_at(x + w, y) == NO_SURFACE  # right edge is outside
    assert s.friction_at(x, y + h) == NO_SURFACE  # bottom edge is outside
    assert s.friction_at(x - eps, y) == NO_SURFACE
    assert s.friction_at(x, y - eps) == NO_SURFACE
    assert s.friction_at(x + w / 2, y + h - eps) == 1.0


@pytest.mark.parametrize("x, y, w, h", [(2, 3, 5, 4), (2.5, 3.25, 5.5, 4.5), (-3, -2, 8, 6)])
def test_rect_raster_cells_follow_the_half_open_rule(x, y, w, h):
    s = scenario(12, 10, Surface("road", 1.0, (rect(x, y, w, h),)))
    rows, cols = np.mgrid[0:10, 0:12]
    expected = (x <= cols) & (cols < x + w) & (y <= rows) & (rows < y + h)
    np.testing.assert_array_equal(friction_raster(s) == 1.0, expected)
    np.testing.assert_array_equal(friction_raster(s)[~expected], NO_SURFACE)


def test_ring_orientation_does_not_matter():
    forward = rect(1, 1, 4, 3)
    s1 = scenario(8, 6, Surface("road", 1.0, (forward,)))
    s2 = scenario(8, 6, Surface("road", 1.0, (forward[::-1],)))
    np.testing.assert_array_equal(friction_raster(s1), friction_raster(s2))
    assert (friction_raster(s1) == 1.0).sum() == 12


# --------------------------------------------------------------------------------- fill rules


def pentagram(cx, cy, r) -> np.ndarray:
    """A self-overlapping five-pointed star: its centre has winding number 2."""
    angles = -np.pi / 2 + np.arange(5) * 4 * np.pi / 5
    return np.column_stack((cx + r * np.cos(angles), cy + r * np.sin(angles)))


@pytest.mark.parametrize("fill_rule, centre_inside", [("nonzero", True), ("evenodd", False)])
def test_self_overlapping_star_respects_the_fill_rule(fill_rule, centre_inside):
    star = pentagram(50.3, 50.3, 40)
    s = scenario(101, 101, Surface("sand", 3.5, (star,), fill_rule))
    assert insideness.winding_at(s.surfaces[0].regions[0].edges, [50.3], [50.3])[0] in (2, -2)
    assert (s.friction_at(50.3, 50.3) == 3.5) == centre_inside
    assert bool(friction_raster(s)[50, 50] == 3.5) == centre_inside
    # A point in a tip has winding number 1: inside under both rules.
    assert s.friction_at(50.3, 14.0) == 3.5
    assert friction_raster(s)[14, 50] == 3.5
    np.testing.assert_array_equal(grid_lookup(s), friction_raster(s))


def test_star_evenodd_covers_less_than_nonzero():
    star = pentagram(30, 30, 25)
    nonzero = friction_raster(scenario(60, 60, Surface("sand", 3.5, (star,), "nonzero"))) == 3.5
    evenodd = friction_raster(scenario(60, 60, Surface("sand", 3.5, (star,), "evenodd"))) == 3.5
    assert evenodd.sum() < nonzero.sum()
    assert not (evenodd & ~nonzero).any()


@pytest.mark.parametrize(
    "reverse_hole, fill_rule, hole_filled",
    [
        (False, "evenodd", False),
        (False, "nonzero", True),  # same orientation: winding 2 inside the hole
        (True, "nonzero", False),
        (True, "evenodd", False),
    ],
)
def test_holes(reverse_hole, fill_rule, hole_filled):
    hole = rect(4, 4, 4, 4)
    rings = (rect(0, 0, 12, 12), hole[::-1] if reverse_hole else hole)
    s = scenario(12, 12, Surface("water", 6.5, rings, fill_rule))
    assert bool(friction_raster(s)[6, 6] == 6.5) == hole_filled
    assert friction_raster(s)[1, 1] == 6.5
    np.testing.assert_array_equal(grid_lookup(s), friction_raster(s))


def test_unknown_fill_rule_is_rejected():
    with pytest.raises(ValueError, match="fill_rule"):
        Region((rect(0, 0, 1, 1),), "winding")


# --------------------------------------------------------------------------- painter's order


def test_later_surface_wins_and_undrawn_cells_are_no_surface():
    s = scenario(
        20,
        10,
        Surface("grass", 10.0, (rect(0, 0, 15, 10),)),
        Surface("road", 1.0, (rect(5, 2, 5, 3),)),
        Surface("target", 0.5, (rect(8, 0, 4, 4),)),
    )
    assert s.friction_at(1, 1) == 10.0
    assert s.friction_at(6, 3) == 1.0
    assert s.friction_at(9, 3) == 0.5  # topmost of three
    assert s.friction_at(16, 5) == NO_SURFACE
    r = friction_raster(s)
    assert r[3, 9] == 0.5 and r[3, 6] == 1.0 and r[5, 16] == NO_SURFACE
    np.testing.assert_array_equal(grid_lookup(s), friction_raster(s))


def test_friction_at_shapes_and_types():
    s = scenario(10, 10, Surface("road", 1.0, (rect(0, 0, 5, 10),)))
    value = s.friction_at(1.0, 1.0)
    assert isinstance(value, float) and value == 1.0
    assert s.friction_at(np.float64(7.0), 1) == NO_SURFACE
    out = s.friction_at(np.array([[1.0, 6.0, 4.999]]), np.array([[2.0], [3.0]]))
    assert out.shape == (2, 3) and out.dtype == np.float64
    np.testing.assert_array_equal(out, [[1, -1, 1], [1, -1, 1]])
    assert s.friction_at(np.zeros(0), np.zeros(0)).shape == (0,)
    assert s.friction_at(np.nan, 1.0) == NO_SURFACE
    assert s.friction_at(1e300, -1e300) == NO_SURFACE


def test_raster_shape_dtype_and_read_only():
    s = scenario(10.5, 7.2, Surface("road", 1.0, (rect(0, 0, 20, 20),)))
    r = friction_raster(s)
    assert r.shape == (8, 11) and r.dtype == np.float32
    assert friction_raster(s) is r  # cached
    with pytest.raises(ValueError):
        r[0, 0] = 3.0
    assert (r == 1.0).all()


def test_empty_scenario_raster_is_all_no_surface():
    s = scenario(5, 4)
    assert (friction_raster(s) == NO_SURFACE).all() and friction_raster(s).shape == (4, 5)
    assert s.friction_at(1, 1) == NO_SURFACE


def test_edge_table_drops_horizontal_edges_and_keeps_bbox():
    table = insideness.EdgeTable.from_rings([rect(1, 2, 3, 4)])
    assert len(table) == 2
    assert table.bbox == (1.0, 2.0, 4.0, 6.0)
    assert sorted(table.sign.tolist()) == [-1, 1]
    assert len(insideness.EdgeTable.from_rings([])) == 0


# ------------------------------------------------------------- random polygons (hypothesis)

coordinate = st.integers(-15, 75)
ring_strategy = st.lists(st.tuples(coordinate, coordinate), min_size=3, max_size=10)


def exact_winding(rings, px: Fraction, py: Fraction) -> tuple[int, bool]:
    """Winding number in exact arithmetic, and whether the point lies on a counted crossing."""
    winding, on_crossing = 0, False
    for ring in rings:
        for (x0, y0), (x1, y1) in zip(ring, ring[1:] + ring[:1], strict=True):
            if y0 == y1 or not (min(y0, y1) <= py < max(y0, y1)):
                continue
            xc = x0 + (py - y0) * Fraction(x1 - x0, y1 - y0)
            on_crossing |= xc == px
            if xc > px:
                winding += 1 if y1 > y0 else -1
    return winding, on_crossing


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    rings=st.lists(ring_strategy, min_size=1, max_size=3),
    fill_rule=st.sampled_from(insideness.FILL_RULES),
    shift=st.tuples(st.sampled_from([0.0, 0.5, 0.25, -0.75]), st.sampled_from([0.0, 0.5])),
)
def test_raster_equals_point_lookup_on_random_polygons(rings, fill_rule, shift):
    arrays = [np.array(r, dtype=np.float64) + shift for r in rings]
    s = scenario(60, 50, Surface("road", 1.0, tuple(arrays), fill_rule))
    np.testing.assert_array_equal(grid_lookup(s), friction_raster(s))


@settings(max_examples=150, deadline=None)
@given(
    rings=st.lists(ring_strategy, min_size=1, max_size=3),
    fill_rule=st.sampled_from(insideness.FILL_RULES),
    points=st.lists(st.tuples(st.integers(-80, 320), st.integers(-80, 320)), max_size=40),
)
def test_point_lookup_matches_exact_arithmetic(rings, fill_rule, points):
    table = insideness.EdgeTable.from_rings([np.array(r, dtype=np.float64) for r in rings])
    qx = np.array([p[0] / 4 for p in points], dtype=np.float64)  # quarter-px points
    qy = np.array([p[1] / 4 for p in points], dtype=np.float64)
    got = insideness.covers(table, fill_rule, qx, qy)
    for (ix, iy), inside in zip(points, got, strict=True):
        winding, ambiguous = exact_winding(rings, Fraction(ix, 4), Fraction(iy, 4))
        if ambiguous:  # exactly on a slanted edge: rounding may go either way
            continue
        assert inside == (winding != 0 if fill_rule == "nonzero" else winding % 2 == 1)


# ------------------------------------------------------------------------------ scenarios


@pytest.mark.parametrize("name", list_scenarios())
def test_bundled_raster_equals_point_lookup(name):
    s = load_scenario(name)
    np.testing.assert_array_equal(grid_lookup(s), friction_raster(s))


def test_original_rasters_equal_point_lookup(reference):
    paths = sorted((reference / "scenarios").glob("*.svg"))
    assert len(paths) == 14
    for path in paths:
        s = load_scenario(path)
        np.testing.assert_array_equal(grid_lookup(s), friction_raster(s), err_msg=path.name)


def test_arena2_road_cells_are_half_open(reference):
    s = load_scenario(reference / "scenarios" / "arena2.svg")
    r = friction_raster(s)
    # Road rect (550, 90, 40, 330) over grass: columns 550..589, rows 90..419.
    assert r[200, 550] == 1.0 and r[200, 589] == 1.0
    assert r[200, 549] == 10.0 and r[200, 590] == 10.0
    assert r[419, 570] == 1.0 and r[420, 570] == 10.0
    assert s.friction_at(589.999, 200) == 1.0 and s.friction_at(590.0, 200) == 10.0
    assert r[440, 570] == 10.0  # the robot starts on grass, below the road's end


# ------------------------------------------------------------------------------ work bounds


def painted_with_work(s: Scenario) -> tuple[np.ndarray, int, int]:
    """``s``'s raster, the crossings the fill computed and the peak memory it took.

    Timings are in ``benchmarks/env_throughput.py``; a unit test bounds the work instead, which a
    slower machine does not change.
    """
    counted = []
    real = insideness._crossing_x

    def crossing_x(x0, y0, slope, py):
        counted.append(np.size(py))
        return real(x0, y0, slope, py)

    def point_test(*args):
        raise AssertionError("the raster ran the point test (cells x edges)")

    layers = s.friction_layers  # the edge tables, built before measuring
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(insideness, "_crossing_x", crossing_x)
        patch.setattr(insideness, "winding_at", point_test)
        tracemalloc.start()
        try:
            cells = raster.paint(layers, math.ceil(s.height), math.ceil(s.width), NO_SURFACE)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
    return cells, sum(counted), peak


def crossings(s: Scenario) -> int:
    """Rows crossed by each edge inside the page: what a scanline fill must compute."""
    height = math.ceil(s.height)
    return sum(
        int((np.ceil(t.yhi).clip(0, height) - np.ceil(t.ylo).clip(0, height)).sum())
        for t, _, _ in s.friction_layers
    )


def test_raster_640x480_is_one_crossing_per_edge_row_and_a_few_bytes_a_cell():
    s = dataclasses.replace(load_scenario("road"))  # a copy: no cached raster
    cells, work, peak = painted_with_work(s)
    np.testing.assert_array_equal(cells, friction_raster(load_scenario("road")))
    assert work == crossings(s) < 10 * 480  # not cells x edges
    assert peak <= RASTER_BYTES_PER_CELL * cells.size


def test_raster_4096_square_with_curved_surfaces_bounds_its_work_and_memory():
    rng = np.random.default_rng(3)
    angles = np.linspace(0, 2 * np.pi, 4000, endpoint=False)
    surfaces = [Surface("grass", 10.0, (rect(0, 0, 4096, 4096),))]
    for _ in range(12):
        cx, cy, r = rng.uniform(200, 3900), rng.uniform(200, 3900), rng.uniform(100, 1500)
        ring = np.column_stack((cx + r * np.cos(angles), cy + r * np.sin(angles)))
        surfaces.append(Surface("road", 1.0, (ring,), "evenodd"))
    s = scenario(4096, 4096, *surfaces)
    cells, work, peak = painted_with_work(s)
    edges = sum(len(t) for t, _, _ in s.friction_layers)
    assert work == crossings(s) < cells.size * edges / 1000
    # The raster, one layer's window of counts, windings and mask, and one block of crossings.
    assert peak <= RASTER_BYTES_PER_CELL * cells.size + 64 * insideness._BLOCK
    assert (cells == 1.0).any() and (cells == 10.0).any()
