"""The scenario loader: labels, geometry, transforms, validation, and the scenario files."""

from __future__ import annotations

import math
import pickle
import re
import subprocess
import sys
import tracemalloc
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vivae_gym import scenario as scenario_module
from vivae_gym.raster import friction_raster
from vivae_gym.scenario import (
    NO_SURFACE,
    SCENARIOS,
    SURFACE_FRICTION,
    Scenario,
    ScenarioError,
    list_scenarios,
    load_scenario,
    parse_scenario,
)
from vivae_gym.scenario.svg_attributes import Attributes
from vivae_gym.scenario.svg_reader import SvgReader

#: The 14 scenario files of the original ViVAE (docs/fidelity.md#scenario-format), read from
#: shared/ if present.
ORIGINALS = [
    "arena1.svg", "arena2.svg", "minimal1.svg", "minimal2.svg", "minimal3.svg",
    "scenar1_01.svg", "scenar2_01.svg", "scenar3_01.svg", "scenario2.svg",
    "scenario2_resized.svg", "scenario2_retitled.svg", "scenario_moje.svg", "ushape.svg",
    "ushape2.svg",
]  # fmt: skip

ROBOT = '<rect id="bot" inkscape:label="Robot" x="4" y="4" width="12" height="12"/>'


def svg(body: str, *, robot: bool = True, size: str = 'width="100" height="80"') -> str:
    """A scenario document around ``body`` (with a robot at (10, 10) unless told otherwise)."""
    return (
        '<svg xmlns="http://www.w3.org/2000/svg" '
        'xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape" '
        f'xmlns:xlink="http://www.w3.org/1999/xlink" {size}>'
        f"{ROBOT if robot else ''}{body}</svg>"
    )


def load(body: str, **kwargs) -> Scenario:
    return parse_scenario(svg(body, **kwargs), "test.svg")


def refused(
    text: str | bytes, match: str, where: str = "test.svg", *, memory: bool = True
) -> ScenarioError:
    """Parse ``text``, expecting a ScenarioError naming the file and matching ``match``.

    Refusing costs work in proportion to the file, never to what it would expand to: the
    measuring pass looks at each element at most twice (as itself and as a <use> target), the
    walk visits no more elements than the file holds, and memory stays within a few times the
    file's size (checked unless ``memory`` is False: tracing allocations slows the parse).
    """
    readers = []
    init = SvgReader.__init__

    def spy(self, *args, **kwargs):
        init(self, *args, **kwargs)
        readers.append(self)

    if memory:
        tracemalloc.start()
    try:
        with mock.patch.object(SvgReader, "__init__", spy), pytest.raises(ScenarioError) as info:
            parse_scenario(text, where)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    message = str(info.value)
    assert message.startswith(f"{where}: "), message
    assert "\n" not in message, message
    assert re.search(match, message), message
    for reader in readers:
        elements = sum(1 for _ in reader.root.iter())
        assert reader.measuring.measured <= 2 * elements, (reader.measuring.measured, elements)
        assert reader.visits <= elements, (reader.visits, elements)
    assert peak <= MEMORY_BOUND + 16 * len(text), f"peak {peak / 2**20:.1f} MiB"
    return info.value


#: Memory any refusal may take besides 16 bytes per byte of the file: up to MAX_VERTICES
#: flattened vertices (2 float64 each, 32 MiB) and their lists.
MEMORY_BOUND = 64 * 2**20


# ------------------------------------------------------------------------------ registry


def test_list_scenarios_matches_the_registry_and_the_files():
    files = ["road", "arena", "oval", "paper", "convoy", "paper-starts"]
    assert list_scenarios() == [*files, "procedural"]  # and the generated tracks
    assert list(SCENARIOS) == files
    for name, path in SCENARIOS.items():
        assert path.is_file() and path.name == f"{name}.svg"


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_bundled_scenarios_load(name):
    s = load_scenario(name)
    assert s.name == name and s.source == str(SCENARIOS[name])
    assert s.robots and s.surfaces
    for pose in s.robots:
        assert 0 <= pose.x < s.width and 0 <= pose.y < s.height
    assert s.surfaces[0].kind == "grass"  # a grass background under everything
    assert (friction_raster(s) != NO_SURFACE).all()


def forward(pose, distance):
    return (
        pose.x + distance * math.sin(pose.heading),
        pose.y - distance * math.cos(pose.heading),
    )


def beside(pose, distance):
    """A point ``distance`` px to the robot's right (negative: left)."""
    return (
        pose.x + distance * math.cos(pose.heading),
        pose.y + distance * math.sin(pose.heading),
    )


@pytest.mark.parametrize("name", ["road", "oval", "arena", "convoy"])
def test_bundled_robots_start_on_the_road_facing_along_it(name):
    s = load_scenario(name)
    road = SURFACE_FRICTION["road"]
    for pose in s.robots:
        assert s.friction_at(pose.x, pose.y) == road
        for ahead in (10, 20, 30):  # the road goes on ahead ...
            assert s.friction_at(*forward(pose, ahead)) == road
        for side in (-30, 30):  # ... and is no wider than about 40 px across
            assert s.friction_at(*beside(pose, side)) != road


def test_road_scenario_is_the_papers_task():
    s = load_scenario("road")
    assert (s.width, s.height) == (640, 480)
    assert len(s.robots) == 1
    assert s.robots[0].heading == pytest.approx(math.pi / 2)  # a rotate(90): facing +x
    assert [x.kind for x in s.surfaces] == ["grass", "road"]
    road = s.surfaces[1]
    assert road.fill_rule == "evenodd" and len(road.rings) == 2  # a ring: outer and inner edge
    # 40 px wide, so the centre line is its area / 40: long enough for 1000 steps at full speed.
    assert (friction_raster(s) == 1.0).sum() / 40 >= 1200
    fixed = [o for o in s.obstacles if not o.movable]
    assert 2 <= len(fixed) <= 3 and len(s.obstacles) == len(fixed)
    for obstacle in fixed:  # each is beside the road or partly on it
        lo = np.min(np.concatenate(obstacle.rings), axis=0).astype(int) - 8
        hi = np.max(np.concatenate(obstacle.rings), axis=0).astype(int) + 8
        assert (friction_raster(s)[lo[1] : hi[1], lo[0] : hi[0]] == 1.0).any()
    # The road has curves: some road cells are not on the axis-aligned straights.
    assert any(len(ring) > 20 for ring in road.rings)


def test_paper_scenario_is_a_counter_clockwise_loop_with_a_gap():
    s = load_scenario("paper")
    assert (s.width, s.height) == (640, 480) and len(s.robots) == 1
    start = s.robots[0]
    assert start.heading == 0.0  # facing up
    road, grass = SURFACE_FRICTION["road"], SURFACE_FRICTION["grass"]
    assert s.friction_at(start.x, start.y) == grass  # it starts on grass ...
    assert s.friction_at(*forward(start, 25)) == road  # ... just below the road
    # Round the loop counter-clockwise: up the right side, west along the top, down the left,
    # east along the bottom, where a grass gap cuts the road.
    for x, y in [(570, 200), (400, 70), (140, 180), (200, 340), (450, 340)]:
        assert s.friction_at(x, y) == road, (x, y)
    assert s.friction_at(310, 340) == grass  # the gap
    assert s.friction_at(340, 200) == grass  # the infield
    fixed = [o for o in s.obstacles if not o.movable]
    assert len(fixed) == len(s.obstacles) == 3
    across_left_road = [o for o in fixed if np.ptp(np.concatenate(o.rings)[:, 0]) > 40]
    assert len(across_left_road) == 3  # 80 px wide blocks; two of them span the left road
    assert sum(np.concatenate(o.rings)[:, 0].min() < 120 for o in fixed) == 2


def test_paper_scenario_matches_the_originals_arena2(reference):
    ours = load_scenario("paper")
    theirs = load_scenario(reference / "scenarios" / "arena2.svg")
    assert (ours.width, ours.height) == (theirs.width, theirs.height)
    assert ours.robots == theirs.robots  # the start pose
    xs, ys = np.meshgrid(np.arange(0.5, 640, 4.0), np.arange(0.5, 480, 4.0))
    for x, y in zip(xs.ravel(), ys.ravel(), strict=True):
        assert ours.friction_at(x, y) == theirs.friction_at(x, y), (x, y)
    assert np.array_equal(friction_raster(ours), friction_raster(theirs))

    def boxes(s):
        return sorted(
            (o.movable, *np.concatenate(o.rings).min(axis=0), *np.concatenate(o.rings).max(axis=0))
            for o in s.obstacles
        )

    assert boxes(ours) == boxes(theirs)


#: the paper loop's centre line, corner to corner in driving order (counter-clockwise)
PAPER_LOOP = [(570, 340), (570, 70), (140, 70), (140, 340)]


def on_side(pose, k):
    """Whether ``pose`` lies on side ``k`` of PAPER_LOOP (its sides are axis-aligned)."""
    (ax, ay), (bx, by) = PAPER_LOOP[k], PAPER_LOOP[(k + 1) % 4]
    x, y = pose.x, pose.y
    if ax == bx:
        return abs(x - ax) < 1e-9 and min(ay, by) <= y <= max(ay, by)
    return abs(y - ay) < 1e-9 and min(ax, bx) <= x <= max(ax, bx)


def test_paper_starts_is_paper_with_more_poses_on_its_loop():
    """Same arena and first pose as ``paper``; poses 1-14 lie on the loop's centre line, face
    along it (counter-clockwise), sit wholly on road with road ahead clear of the blocks, and
    go round the loop in order: 1-10 three a side but the left (one, below the blocks), 11-14
    one a side, 350 px of loop apart."""
    paper, starts = load_scenario("paper"), load_scenario("paper-starts")
    assert starts.robots[0] == paper.robots[0] and len(starts.robots) == 15
    assert (starts.width, starts.height) == (paper.width, paper.height)
    assert np.array_equal(friction_raster(starts), friction_raster(paper))
    assert [np.concatenate(o.rings).tolist() for o in starts.obstacles] == [
        np.concatenate(o.rings).tolist() for o in paper.obstacles
    ]
    road = SURFACE_FRICTION["road"]
    blocks = [np.concatenate(o.rings) for o in starts.obstacles]
    arcs = []
    for pose in starts.robots[1:]:
        side = next(k for k in range(4) if on_side(pose, k))
        (ax, ay), (bx, by) = PAPER_LOOP[side], PAPER_LOOP[(side + 1) % 4]
        along = np.array([bx - ax, by - ay], float) / math.hypot(bx - ax, by - ay)
        facing = np.array([math.sin(pose.heading), -math.cos(pose.heading)])
        assert facing == pytest.approx(along, abs=1e-12), pose
        arcs.append(side * 1000 + math.hypot(pose.x - ax, pose.y - ay))
        for dx in (-6, 6):  # the robot's square is on road ...
            for dy in (-6, 6):
                assert starts.friction_at(pose.x + dx, pose.y + dy) == road, pose
        for box in blocks:  # ... clear of the blocks by at least 2 px ...
            lo, hi = box.min(axis=0), box.max(axis=0)
            assert (
                pose.x + 8 <= lo[0]
                or pose.x - 8 >= hi[0]
                or pose.y + 8 <= lo[1]
                or pose.y - 8 >= hi[1]
            ), pose
            for ahead in range(6, 60):  # ... and with none in the 60 px of road ahead
                x, y = pose.x + ahead * facing[0], pose.y + ahead * facing[1]
                assert not (lo[0] <= x <= hi[0] and lo[1] <= y <= hi[1]), pose
    assert arcs[:10] == sorted(arcs[:10])  # 1-10 in driving order
    assert [int(a // 1000) for a in arcs[:10]] == [0, 0, 0, 1, 1, 1, 2, 3, 3, 3]
    assert [int(a // 1000) for a in arcs[10:]] == [0, 1, 2, 3]
    assert [a % 1000 for a in arcs[10:]] == [168.75, 268.75, 168.75, 268.75]  # 5/8 of a side


def test_arena_scenario_has_everything():
    s = load_scenario("arena")
    assert (s.width, s.height) == (800, 600)
    assert len(s.robots) >= 4
    assert {x.kind for x in s.surfaces} == set(SURFACE_FRICTION)
    assert any(o.movable for o in s.obstacles) and any(not o.movable for o in s.obstacles)
    assert {p.kind for p in s.pucks} >= {"smallpuck", "bigpuck"}
    frictions = set(np.unique(friction_raster(s)).tolist())
    assert frictions == set(SURFACE_FRICTION.values())


def test_oval_is_a_road_ring_on_grass():
    s = load_scenario("oval")
    assert [x.kind for x in s.surfaces] == ["grass", "road", "grass"]
    assert len(s.robots) == 1
    assert s.friction_at(320, 240) == 10.0  # the infield
    assert s.friction_at(320, 60) == 1.0  # top of the ring


def test_bundled_files_match_their_generator(tmp_path):
    readme = (SCENARIOS["road"].parent / "README.md").read_text(encoding="utf-8")
    script = re.search(r"```python\n(.*?)```", readme, re.S)
    assert script, "README.md has no generator script"
    (tmp_path / "make.py").write_text(script.group(1), encoding="utf-8")
    subprocess.run(
        [sys.executable, "make.py", str(tmp_path)], cwd=tmp_path, check=True, capture_output=True
    )
    for name, path in SCENARIOS.items():
        assert (tmp_path / f"{name}.svg").read_bytes() == path.read_bytes(), name


# ---------------------------------------------------------------------------- load_scenario


def test_load_scenario_accepts_names_paths_and_scenarios(tmp_path):
    s = load_scenario("oval")
    assert load_scenario(s) is s
    assert load_scenario(SCENARIOS["oval"]).robots == s.robots
    assert load_scenario(str(SCENARIOS["oval"])).robots == s.robots
    assert load_scenario("oval") is s  # cached: one scenario (and raster) shared by all envs
    with pytest.raises(TypeError, match="scenario must be"):
        load_scenario(3)


def test_load_scenario_sees_a_changed_file(tmp_path):
    path = tmp_path / "mine.svg"
    path.write_text(svg(""))
    first = load_scenario(path)
    assert first.name == "mine" and first.surfaces == ()
    path.write_text(svg('<rect inkscape:label="Road" width="50" height="50"/>  '))
    assert len(load_scenario(path).surfaces) == 1


def test_load_scenario_errors_name_the_file(tmp_path):
    with pytest.raises(ScenarioError, match=r"^nosuch: not a bundled scenario \(road, arena"):
        load_scenario("nosuch")
    missing = tmp_path / "missing.svg"
    with pytest.raises(ScenarioError, match=rf"^{re.escape(str(missing))}: cannot read"):
        load_scenario(missing)
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path)  # a directory
    empty = tmp_path / "empty.svg"
    empty.write_bytes(b"")
    with pytest.raises(ScenarioError, match=rf"^{re.escape(str(empty))}: the file is empty"):
        load_scenario(empty)
    truncated = tmp_path / "cut.svg"
    truncated.write_text(svg('<rect inkscape:label="Road" width="5" height="5"/>')[:150])
    with pytest.raises(ScenarioError, match=r"cut\.svg: not well-formed XML"):
        load_scenario(truncated)


def test_a_huge_file_is_refused_without_reading_it(tmp_path):
    path = tmp_path / "huge.svg"
    with open(path, "wb") as handle:
        handle.truncate(21 * 2**20)  # sparse: nothing is written

    def unread(*args, **kwargs):
        raise AssertionError("the file was opened")

    with mock.patch.object(scenario_module, "open", unread, create=True):
        with pytest.raises(ScenarioError, match="huge.svg: file is larger than 20 MiB"):
            load_scenario(path)


def test_scenarios_are_read_only_and_pickle():
    s = load_scenario("arena")
    with pytest.raises(ValueError):
        s.surfaces[0].rings[0][0, 0] = 5.0
    with pytest.raises(ValueError):
        s.obstacles[0].rings[0][0, 0] = 5.0
    copy = pickle.loads(pickle.dumps(s))
    assert copy.robots == s.robots and copy.pucks == s.pucks
    np.testing.assert_array_equal(friction_raster(copy), friction_raster(s))


# ------------------------------------------------------------------------------- labels


@pytest.mark.parametrize(
    "label, kind",
    [
        ("Road", "road"),
        ("road", "road"),
        ("ROAD", "road"),
        (" Grass ", "grass"),
        ("vivae.arena.parts.Sand", "sand"),
        ("Water", "water"),
        ("target", "target"),
    ],
)
def test_surface_labels_are_case_insensitive_and_dotted(label, kind):
    s = load(f'<rect id="r" inkscape:label="{label}" width="50" height="40"/>')
    (surface,) = s.surfaces
    assert surface.kind == kind and surface.friction == SURFACE_FRICTION[kind]
    assert surface.element_id == "r"


@pytest.mark.parametrize(
    "label, movable",
    [
        ("FixedObstacle", False),
        ("fixedobstacle", False),
        ("Fixed", False),
        ("fixed", False),
        ("Obstacle", True),
        ("OBSTACLE", True),
    ],
)
def test_obstacle_labels_and_the_fixed_alias(label, movable):
    (obstacle,) = load(
        f'<rect id="o" inkscape:label="{label}" x="20" y="20" width="10" height="5"/>'
    ).obstacles
    assert obstacle.movable is movable and obstacle.element_id == "o"
    np.testing.assert_array_equal(obstacle.rings[0], [[20, 20], [30, 20], [30, 25], [20, 25]])


@pytest.mark.parametrize(
    "label",
    [
        "Robot",
        "robot",
        "vivae.example.FRNNControlledRobot",
        "FRNNControlledRobot",
        "vivae.example.MyRobot",
        "myrobot",
    ],
)
def test_robot_labels_and_aliases(label):
    s = load(f'<rect inkscape:label="{label}" x="40" y="30" width="20" height="20"/>')
    assert s.robots[1].x == 50 and s.robots[1].y == 40


def test_robots_are_in_document_order():
    body = "".join(
        f'<rect inkscape:label="Robot" x="{x}" y="50" width="10" height="10"/>'
        for x in (70, 20, 45)
    )
    s = load(body, robot=False)
    assert [p.x for p in s.robots] == [75, 25, 50]


def test_unknown_label_names_the_label_the_element_and_the_allowed_labels():
    error = refused(
        svg('<rect id="rect12" inkscape:label="Roda" width="5" height="5"/>'),
        r"element 'rect12' \(Roda\) has an unknown label 'Roda'",
    )
    for allowed in scenario_module.PART_LABELS.values():
        assert allowed in str(error)
    # An unlabelled element without an id is named by its line.
    refused(
        svg('<g>\n<path inkscape:label="Puk" d="M 0 0 L 5 5 L 0 5 z"/></g>'),
        r"<path> element on line \d+ \(Puk\) has an unknown label",
    )


def test_layers_root_labels_and_unlabelled_shapes_are_not_parts():
    s = parse_scenario(
        '<svg xmlns="http://www.w3.org/2000/svg" '
        'xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape" width="100" height="80" '
        'inkscape:label="Pozadí">'
        '<g inkscape:groupmode="layer" inkscape:label="My layer">'
        f'{ROBOT}<rect width="100" height="80"/><text inkscape:label="" x="5">hi</text>'
        '<line x1="0" y1="0" x2="5" y2="5"/><image href="cat.png" width="5" height="5"/>'
        "</g></svg>",
        "t.svg",
    )
    assert s.surfaces == () and s.obstacles == () and len(s.robots) == 1


def test_a_labelled_unsupported_element_is_an_error():
    refused(
        svg('<text id="t1" inkscape:label="Road" x="5" y="5">road</text>'),
        r"element 't1' \(Road\): a <text> element cannot be a scenario part",
    )
    refused(
        svg('<line id="l1" inkscape:label="Fixed" x1="0" y1="0" x2="5" y2="5"/>'),
        r"element 'l1' \(Fixed\): a <line> element cannot",
    )
    refused(svg('<image id="i1" inkscape:label="Grass" width="5" height="5"/>'), r"<image>")


def test_hidden_and_defs_content_is_skipped():
    s = load(
        '<g style="display:none"><rect inkscape:label="Road" width="50" height="50"/></g>'
        '<rect inkscape:label="Sand" display="none" width="50" height="50"/>'
        '<defs><rect inkscape:label="Water" width="50" height="50"/></defs>'
        '<metadata><rect inkscape:label="Grass" width="5" height="5"/></metadata>'
    )
    assert s.surfaces == ()


# ------------------------------------------------------------------------------ geometry


def only_rings(s: Scenario) -> tuple[np.ndarray, ...]:
    (surface,) = s.surfaces
    return surface.rings


def test_rect_gives_four_corners_without_a_closing_vertex():
    (ring,) = only_rings(load('<rect inkscape:label="Road" x="1.5" y="2" width="3" height="4"/>'))
    assert ring.dtype == np.float64 and ring.shape == (4, 2)
    np.testing.assert_array_equal(ring, [[1.5, 2], [4.5, 2], [4.5, 6], [1.5, 6]])


@pytest.mark.parametrize("attrs", ['rx="5"', 'ry="5"', 'rx="5" ry="5"', 'rx="50" ry="5"'])
def test_rounded_rect_corners(attrs):
    s = load(f'<rect inkscape:label="Road" x="10" y="10" width="40" height="20" {attrs}/>')
    (ring,) = only_rings(s)
    assert len(ring) > 8
    assert s.friction_at(10.5, 10.5) == NO_SURFACE  # the corner is cut off
    assert s.friction_at(30, 10.01) == 1.0 and s.friction_at(10.01, 20) == 1.0
    np.testing.assert_allclose(ring.min(axis=0), [10, 10], atol=1e-9)
    np.testing.assert_allclose(ring.max(axis=0), [50, 30], atol=1e-9)


def test_circle_is_flattened_within_tolerance():
    s = load('<circle inkscape:label="Water" cx="50" cy="40" r="30"/>')
    (ring,) = only_rings(s)
    radii = np.hypot(ring[:, 0] - 50, ring[:, 1] - 40)
    np.testing.assert_allclose(radii, 30, atol=1e-9)  # vertices on the circle
    chord_mid = (ring + np.roll(ring, -1, axis=0)) / 2
    sagitta = 30 - np.hypot(chord_mid[:, 0] - 50, chord_mid[:, 1] - 40)
    assert sagitta.max() <= scenario_module.FLATTEN_TOLERANCE
    assert len(ring) < 100  # not absurdly fine either
    area = 0.5 * abs(
        np.dot(ring[:, 0], np.roll(ring[:, 1], -1)) - np.dot(ring[:, 1], np.roll(ring[:, 0], -1))
    )
    # Inscribed: the lost area is under the perimeter times the tolerance.
    assert 0 < math.pi * 900 - area <= 2 * math.pi * 30 * scenario_module.FLATTEN_TOLERANCE


def test_ellipse_polygon_polyline():
    s = load(
        '<ellipse inkscape:label="Sand" cx="50" cy="40" rx="30" ry="10"/>'
        '<polygon inkscape:label="Road" points="0,0 20,0 20,20"/>'
        '<polyline inkscape:label="Target" points="60 60,80 60 80-10e-1"/>'
    )
    ellipse, triangle, open_line = s.surfaces
    assert np.ptp(ellipse.rings[0][:, 0]) == pytest.approx(60) and np.ptp(
        ellipse.rings[0][:, 1]
    ) == pytest.approx(20)
    np.testing.assert_array_equal(triangle.rings[0], [[0, 0], [20, 0], [20, 20]])
    np.testing.assert_array_equal(open_line.rings[0], [[60, 60], [80, 60], [80, -1]])
    assert s.friction_at(15, 5) == 1.0 and s.friction_at(5, 15) == NO_SURFACE


def test_path_commands_curves_and_subpaths():
    d = (
        "M 10,10 h 20 v 10 H 10 Z "  # a rectangle
        "m 30,0 l 10,0 q 10,5 0,10 t 0,10 l -10,0 z "  # quadratic and smooth quadratic
        "M 70,10 C 80,0 90,20 95,10 S 90,30 70,30 Z "  # cubic and smooth cubic
        "M 10,50 a 10,10 0 1 1 20,0 A 10 5 30 0 1 10 50 z"  # arcs, one rotated
    )
    s = load(f'<path inkscape:label="Road" d="{d}"/>')
    rings = only_rings(s)
    assert len(rings) == 4
    np.testing.assert_array_equal(rings[0], [[10, 10], [30, 10], [30, 20], [10, 20]])
    assert all(len(r) > 8 for r in rings[1:])  # the curves were flattened
    assert s.friction_at(20, 15) == 1.0 and s.friction_at(80, 15) == 1.0
    assert s.friction_at(20, 45) == 1.0  # inside the big arc
    # The upper half circle of radius 10 about (20, 50) reaches y = 40.
    assert rings[3][:, 1].min() == pytest.approx(40, abs=0.1)


def test_drawing_on_after_a_close_starts_a_subpath_at_its_start():
    s = load('<path inkscape:label="Road" d="M 10 10 l 10 0 l 0 10 z l -5 0 l 0 -5 z"/>')
    first, second = only_rings(s)
    np.testing.assert_array_equal(second, [[10, 10], [5, 10], [5, 5]])


def test_degenerate_rings_are_dropped_and_zero_area_is_an_error():
    s = load(
        '<path inkscape:label="Road" d="M 0 0 L 10 0 L 20 0 Z M 5 5 L 5 5 Z '
        'M 0 20 L 10 20 L 10 30 L 10 30 L 0 20 Z"/>'
    )
    (ring,) = only_rings(s)
    np.testing.assert_array_equal(ring, [[0, 20], [10, 20], [10, 30]])
    for shape in (
        '<rect id="z" inkscape:label="Road" width="0" height="10"/>',
        '<path id="z" inkscape:label="Fixed" d="M 0 0 L 10 10 L 20 20 z"/>',
        '<circle id="z" inkscape:label="Sand" r="0"/>',
        '<g id="z" inkscape:label="Obstacle"></g>',
    ):
        refused(svg(shape), r"element 'z' \(\w+\) has zero area")


def test_painters_order_later_wins():
    s = load(
        '<rect inkscape:label="Road" width="100" height="80"/>'
        '<g inkscape:groupmode="layer"><rect inkscape:label="Grass" width="50" height="80"/></g>'
        '<rect inkscape:label="Sand" x="40" width="20" height="80"/>'
    )
    assert [x.kind for x in s.surfaces] == ["road", "grass", "sand"]
    assert s.friction_at(10, 5) == 10.0 and s.friction_at(45, 5) == 3.5
    assert s.friction_at(70, 5) == 1.0


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from(sorted(SURFACE_FRICTION)),
            st.integers(-10, 45),  # x
            st.integers(-10, 35),  # y
            st.integers(1, 30),  # width
            st.integers(1, 25),  # height
            st.integers(-6, 6),  # a layer's translate, x
            st.integers(-6, 6),  # ... and y
        ),
        min_size=1,
        max_size=6,
    )
)
def test_random_rects_in_shifted_layers_paint_in_document_order(rects):
    body = "".join(
        f'<g inkscape:groupmode="layer" transform="translate({dx} {dy})">'
        f'<rect inkscape:label="{kind}" x="{x}" y="{y}" width="{w}" height="{h}"/></g>'
        for kind, x, y, w, h, dx, dy in rects
    )
    s = load(body, size='width="50" height="40"')
    rows, cols = np.mgrid[0:40, 0:50]
    expected = np.full((40, 50), NO_SURFACE, dtype=np.float32)
    for kind, x, y, w, h, dx, dy in rects:
        x, y = x + dx, y + dy
        expected[(x <= cols) & (cols < x + w) & (y <= rows) & (rows < y + h)] = SURFACE_FRICTION[
            kind
        ]
    np.testing.assert_array_equal(friction_raster(s), expected)


def test_fill_rule_from_attribute_style_and_inheritance():
    star = "M 50,5 L 76,75 L 8,32 L 92,32 L 24,75 Z"
    s = load(
        f'<path inkscape:label="Road" d="{star}"/>'
        f'<path inkscape:label="Road" fill-rule="evenodd" d="{star}"/>'
        f'<path inkscape:label="Road" style="fill:#000;fill-rule:evenodd" fill-rule="nonzero" '
        f'd="{star}"/>'
        f'<g style="fill-rule:evenodd"><path inkscape:label="Road" d="{star}"/></g>'
        f'<g fill-rule="evenodd"><path inkscape:label="Road" fill-rule="inherit" d="{star}"/></g>'
    )
    assert [x.fill_rule for x in s.surfaces] == ["nonzero"] + ["evenodd"] * 4
    assert s.surfaces[0].contains(50, 40) and not s.surfaces[1].contains(50, 40)


def test_labelled_group_is_one_union_and_labelled_children_are_parts_too():
    s = load(
        '<g id="grp" inkscape:label="Road" transform="translate(10,0)">'
        '<rect width="20" height="20"/>'
        '<rect id="kid" inkscape:label="road" x="10" y="10" width="20" height="20" '
        'style="fill-rule:evenodd"/>'
        '<path d="M 0 0 L 20 0 L 20 20 L 0 20 z M 5 5 L 5 15 L 15 15 L 15 5 z" '
        'fill-rule="evenodd" transform="translate(0,40)"/>'
        "</g>"
    )
    group, kid = s.surfaces
    assert group.element_id == "grp" and kid.element_id == "kid"
    assert len(group.regions) == 3 and len(kid.regions) == 1
    assert [r.fill_rule for r in group.regions] == ["nonzero", "evenodd", "evenodd"]
    assert len(group.rings) == 4
    # The union: inside either rect; the path's hole stays a hole.
    assert group.contains(12, 2) and group.contains(38, 28) and not group.contains(45, 5)
    assert group.contains(12, 42) and not group.contains(20, 50)
    assert s.friction_at(20, 50) == NO_SURFACE and s.friction_at(12, 42) == 1.0


def test_group_of_obstacles_is_one_obstacle():
    s = load(
        '<g id="L" inkscape:label="FixedObstacle"><rect width="30" height="5"/>'
        '<rect width="5" height="30"/></g>'
    )
    (wall,) = s.obstacles
    assert wall.element_id == "L" and len(wall.rings) == 2 and not wall.movable


# --------------------------------------------------------------------------- transforms


def test_every_transform_is_applied():
    s = load(
        '<g transform="translate(10,20)"><g transform="scale(2)">'
        '<rect inkscape:label="Road" x="1" y="1" width="5" height="5" '
        'transform="matrix(1,0,0,1,2,3)"/></g></g>'
    )
    np.testing.assert_allclose(only_rings(s)[0], [[16, 28], [26, 28], [26, 38], [16, 38]])


@pytest.mark.parametrize(
    "transform, heading",
    [
        ("", 0.0),
        ("rotate(90 50 40)", math.pi / 2),
        ("rotate(-90, 50, 40)", -math.pi / 2),
        ("rotate(180 50 40)", math.pi),
        ("translate(50 40) rotate(45) translate(-50 -40)", math.pi / 4),
        ("translate(100, 0) scale(-1, 1)", 0.0),  # mirrored left-right: still facing up
        ("translate(0, 80) scale(1, -1)", math.pi),  # mirrored top-bottom: facing down
    ],
)
def test_robot_pose_is_the_transformed_bbox_centre_and_its_heading(transform, heading):
    s = load(
        f'<rect inkscape:label="Robot" x="44" y="34" width="12" height="12" '
        f'transform="{transform}"/>',
        robot=False,
    )
    (pose,) = s.robots
    assert (pose.x, pose.y) == pytest.approx((50, 40))
    assert math.remainder(pose.heading - heading, 2 * math.pi) == pytest.approx(0, abs=1e-12)
    assert -math.pi <= pose.heading <= math.pi


def test_heading_of_a_rotated_layer_and_group_robot():
    s = load(
        '<g transform="rotate(30 50 40)"><g inkscape:label="Robot" '
        'transform="rotate(60 50 40)"><rect x="45" y="35" width="10" height="10"/></g></g>',
        robot=False,
    )
    assert s.robots[0].heading == pytest.approx(math.pi / 2)
    assert (s.robots[0].x, s.robots[0].y) == pytest.approx((50, 40))


def test_viewbox_and_units_map_to_px():
    s = parse_scenario(
        '<svg xmlns="http://www.w3.org/2000/svg" '
        'xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape" '
        'width="100mm" height="50mm" viewBox="0 0 100 50">'
        '<rect inkscape:label="Robot" x="45" y="20" width="10" height="10"/>'
        '<rect inkscape:label="Road" x="10" y="0" width="10" height="50"/></svg>',
        "mm.svg",
    )
    px = 96 / 25.4
    assert (s.width, s.height) == pytest.approx((100 * px, 50 * px))
    assert (s.robots[0].x, s.robots[0].y) == pytest.approx((50 * px, 25 * px))
    assert s.friction_at(15 * px, 10) == 1.0 and s.friction_at(5 * px, 10) == NO_SURFACE
    doubled = parse_scenario(
        svg(
            '<rect inkscape:label="Robot" x="10" y="10" width="2" height="2"/>',
            robot=False,
            size='width="200" height="160" viewBox="0 0 100 80"',
        ),
        "v",
    )
    assert (doubled.width, doubled.robots[0].x, doubled.robots[0].y) == (200, 22, 22)


def test_size_from_viewbox_and_percentages():
    s = parse_scenario(svg("", size='viewBox="0 0 300 200"'), "v.svg")
    assert (s.width, s.height) == (300, 200)
    s = parse_scenario(svg("", size='width="100%" height="50%" viewBox="0 0 300 200"'), "v.svg")
    assert (s.width, s.height) == (300, 100)
    s = parse_scenario(svg("", size='width="640.5px" height="480"'), "v.svg")
    assert friction_raster(s).shape == (480, 641)


def test_use_clones_are_shifted_and_may_not_loop():
    s = load(
        '<defs><rect id="tile" inkscape:label="Sand" width="10" height="10"/>'
        '<symbol id="sym"><rect inkscape:label="Water" width="5" height="5"/></symbol></defs>'
        '<use id="u1" href="#tile" x="20" y="30"/>'
        '<use id="u2" xlink:href="#tile" transform="translate(50,0)"/>'
        '<use id="u3" href="#sym" x="70" y="70"/>'
    )
    sand1, sand2, water = s.surfaces
    np.testing.assert_allclose(sand1.rings[0].min(axis=0), [20, 30])
    np.testing.assert_allclose(sand2.rings[0].min(axis=0), [50, 0])
    np.testing.assert_allclose(water.rings[0].min(axis=0), [70, 70])
    assert sand1.element_id == "u1/tile" and sand2.element_id == "u2/tile"
    clone = load('<use href="#bot" x="50" y="20"/>')  # a clone of the robot is a robot
    assert [(p.x, p.y) for p in clone.robots] == [(10, 10), (60, 30)]


def test_nested_svg_viewport():
    s = load(
        '<svg x="20" y="10" width="40" height="40" viewBox="0 0 10 10">'
        '<rect inkscape:label="Road" width="10" height="5"/></svg>'
    )
    np.testing.assert_allclose(only_rings(s)[0], [[20, 10], [60, 10], [60, 30], [20, 30]])


# ----------------------------------------------------------------------------------- pucks


def test_pucks_sit_at_the_drawn_centre():
    s = load(
        '<circle id="s" inkscape:label="SmallPuck" cx="30" cy="20" r="9"/>'
        '<path id="b" inkscape:label="BigPuck" transform="translate(10,5)" '
        'd="M 70,40 A 10,10 0 1 1 50,40 A 10,10 0 1 1 70,40 z"/>'
        '<ellipse id="p" inkscape:label="Puck" cx="50" cy="60" rx="8" ry="12"/>'
    )
    small, big, plain = s.pucks
    assert (small.kind, small.x, small.y, small.radius) == ("smallpuck", 30, 20, 7.5)
    assert big.kind == "bigpuck" and big.radius == 22.5 and big.element_id == "b"
    assert (big.x, big.y) == pytest.approx((70, 45), abs=1e-3)
    assert plain.kind == "puck" and (plain.x, plain.y) == pytest.approx((50, 60))
    assert plain.radius == pytest.approx(10, abs=1e-3)  # half the mean side of 16 x 24


# ------------------------------------------------------------------------------ validation


@pytest.mark.parametrize(
    "body, match",
    [
        (
            '<rect id="rect12" inkscape:label="Road" width="nan" height="5"/>',
            r"element 'rect12' \(Road\): width 'nan' is not a finite number",
        ),
        ('<rect id="r" inkscape:label="Road" width="1e999" height="5"/>', "not a finite number"),
        ('<rect id="r" inkscape:label="Road" width="5em" height="5"/>', "not a finite number"),
        ('<rect id="r" inkscape:label="Road" width="3e7" height="5"/>', r"out of range"),
        ('<rect id="r" inkscape:label="Road" width="-5" height="5"/>', "width '-5' is negative"),
        ('<circle id="r" inkscape:label="Road" r="5" transform="scale(1e6)"/>', "out of range"),
        (
            '<rect id="r" inkscape:label="Road" width="5" height="5" transform="translate(1,x)"/>',
            "not a valid SVG transform",
        ),
        (
            '<rect id="r" inkscape:label="Road" width="5" height="5" transform="rotate(1,2)"/>',
            r"rotate\(\) takes 1 or 3 numbers, not 2",
        ),
        (
            '<rect id="r" inkscape:label="Road" width="5" height="5" transform="spin(3)"/>',
            "not a valid SVG transform",
        ),
        ('<path id="p" inkscape:label="Road" d="M 0 0 L 10 X"/>', "invalid character 'X'"),
        ('<path id="p" inkscape:label="Road" d="M 0 0 L 10"/>', "path data cannot be parsed"),
        (
            '<path id="p" inkscape:label="Road" d="M 0 0 L 9 9 e 2 2 L 3 3"/>',
            "cannot be parsed from position",
        ),
        ('<path id="p" inkscape:label="Road" d="L 0 0 L 9 9 L 0 9"/>', "must start with a moveto"),
        ('<polygon id="p" inkscape:label="Road" points="0,0 9,0 9"/>', "odd count"),
        ('<polygon id="p" inkscape:label="Road" points="0,0 9,0 nan,9"/>', "not a list of numbers"),
        (
            '<rect id="far" inkscape:label="Robot" x="200" width="5" height="5"/>',
            r"element 'far' \(Robot\) is outside the 100 x 80 arena",
        ),
        ('<use id="u" href="other.svg#road"/>', r"only references to elements of the same file"),
        ('<use id="u" href="#nothing"/>', "which is not in the file"),
        ('<use id="u"/>', "has no href"),
        ('<g id="a"><use href="#b"/></g><g id="b"><use href="#a"/></g>', "reference loop"),
        ('<use id="self" href="#self"/>', "reference loop"),
        (
            '<rect id="pk" inkscape:label="Puck" width="0" height="0"/>',
            r"'pk' \(Puck\) has no shape",
        ),
        (
            '<svg id="s" viewBox="0 0 0 5"><rect inkscape:label="Road" width="5" height="5"/>'
            "</svg>",
            "viewBox",
        ),
        (
            f'<svg id="s" viewBox="{"1 " * 300}"><rect inkscape:label="Road" width="5"/></svg>',
            r"element 's': viewBox is longer than 400 characters",
        ),
    ],
)
def test_invalid_elements_are_refused_with_a_clear_message(body, match):
    refused(svg(body), match)


@pytest.mark.parametrize(
    "size, match",
    [
        ("", "the arena size is missing"),
        ('width="0" height="10"', "must be positive"),
        ('width="-3" height="10"', "negative"),
        ('width="20000" height="10"', r"too large \(at most 16384 px a side\)"),
        (
            'width="5000" height="5000"',
            r"needs a raster of 25000000 cells, 405.3 MiB to paint \(17 bytes a cell\); "
            r"at most 16777216 cells, 272 MiB",
        ),
        ('width="abc" height="10"', "not a finite number"),
        ('width="100" height="80" viewBox="0 0 -1 5"', "viewBox"),
    ],
)
def test_bad_arena_sizes(size, match):
    refused(svg("", size=size), rf"the <svg> root: .*{match}")


@pytest.mark.parametrize("side", [16384, 10**6])
def test_a_huge_page_is_refused_before_its_raster_is_allocated(side):
    text = svg("", size=f'width="{side}" height="{side}"')
    if side > 16384:
        refused(text, r"too large \(at most 16384 px a side\)")
        return
    error = refused(text, "needs a raster")  # within MEMORY_BOUND: nothing was allocated
    assert str(error) == (
        f"test.svg: the <svg> root: the arena {side} x {side} px needs a raster of "
        f"{side * side} cells, 4352 MiB to paint (17 bytes a cell); at most 16777216 cells, "
        "272 MiB"
    )


def test_a_huge_hand_built_scenario_refuses_its_raster_before_allocating():
    from tests.vivae_gym.builders import scenario

    huge = scenario(12000, 12000, [(5, 5, 0)])
    tracemalloc.start()
    try:
        with pytest.raises(
            ScenarioError,
            match=r"^test: 12000 x 12000 px needs a raster of 144000000 cells, 2335 MiB",
        ):
            friction_raster(huge)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 2**20


def test_no_robot():
    refused(svg('<rect inkscape:label="Road" width="5" height="5"/>', robot=False), "no robot")


@pytest.mark.parametrize(
    "text, match",
    [
        ("", "the file is empty"),
        ("   \n", "the file is empty"),
        ("this is not xml", "not well-formed XML"),
        (svg("")[:-10], "not well-formed XML"),
        ("<html><body/></html>", r"the root element is <html>, not an SVG <svg>"),
        ('<svg xmlns="http://example.com/other"/>', "not an SVG"),
        (
            '<?xml version="1.0"?><!DOCTYPE svg [<!ENTITY lol "lol">'
            '<!ENTITY lol2 "&lol;&lol;&lol;">]><svg>&lol2;</svg>',
            "DTDs",
        ),
        (
            '<!DOCTYPE svg PUBLIC "-//W3C//DTD SVG 1.1//EN" '
            '"http://www.w3.org/Graphics/SVG/1.1/DTD/svg11.dtd"><svg/>',
            "DTDs",
        ),
        (
            '<?xml version="1.0"?><!DOCTYPE svg [<!ENTITY x SYSTEM "file:///etc/passwd">]><svg>&x;</svg>',
            "DTDs",
        ),
        ("<svg>&undeclared;</svg>", "not well-formed XML"),
    ],
)
def test_malformed_documents(text, match):
    refused(text, match)


def test_billion_laughs_is_refused_fast():
    entities = "".join(
        f'<!ENTITY l{i} "{"".join(f"&l{i - 1};" for _ in range(10))}">' for i in range(1, 10)
    )
    refused(
        f'<?xml version="1.0"?><!DOCTYPE svg [<!ENTITY l0 "lol">{entities}]><svg>&l9;</svg>', "DTDs"
    )


def test_quadratic_blowup_is_refused_fast():
    big = "x" * 100_000
    refused(f'<!DOCTYPE svg [<!ENTITY a "{big}">]><svg>{"&a;" * 10_000}</svg>', "DTDs")


def test_deep_nesting_is_refused_fast():
    depth = 200_000
    refused(svg("<g>" * depth + "</g>" * depth), "nested more than 100 deep")
    refused(svg("<g>" * 100 + "</g>" * 100), "nested more than 100 deep")  # 100 + the root
    assert load("<g>" * 99 + "</g>" * 99).robots  # just within the limit


def test_too_many_elements_is_refused_fast():
    refused(svg("<rect/>" * 100_001), "more than 100000 elements")


def test_too_many_shapes_is_refused_fast():
    body = '<g inkscape:label="Road">' + '<rect width="3" height="3"/>' * 10_001 + "</g>"
    refused(
        svg(body), r"10002 shapes in labelled elements, counting <use> clones \(at most 10000\)"
    )


def bomb_levels(prefix: str, levels: int, fan_out: int) -> str:
    """Groups ``{prefix}1`` ... each holding ``fan_out`` clones of the one before."""
    return "".join(
        f'<g id="{prefix}{i}">' + f'<use href="#{prefix}{i - 1}"/>' * fan_out + "</g>"
        for i in range(1, levels + 1)
    )


def expanded(levels: int, fan_out: int) -> int:
    """Elements visited from the top group of :func:`bomb_levels` on an empty ``<g>``."""
    size = 1
    for _ in range(levels):
        size = 1 + fan_out * (1 + size)
    return size


LEAF = '<rect id="a0" inkscape:label="Road" width="10" height="10"/>'
CHAIN = "".join(f'<g id="c{i}"><use href="#c{i + 1}"/></g>' for i in range(150))


@pytest.mark.parametrize(
    "body, match",
    [
        (  # 10**8 clones: root, robot, defs and the <use>, then the expansion
            f'<defs><g id="a0"/>{bomb_levels("a", 8, 10)}</defs><use href="#a8"/>',
            rf"^test.svg: {4 + expanded(8, 10)} elements once <use> clones are expanded "
            r"\(at most 100000\)$",
        ),
        (  # 10**30 clones: the count saturates instead of growing with the expansion
            f'<defs><g id="a0"/>{bomb_levels("a", 30, 10)}</defs><use href="#a30"/>',
            r"more than 1e\+18 elements once <use> clones are expanded",
        ),
        (  # 22**3 = 10648 clones of a road and the robot, in about 11 000 elements
            f"<defs>{LEAF}{bomb_levels('a', 3, 22)}</defs><use href='#a3'/>",
            r"10649 shapes in labelled elements, counting <use> clones \(at most 10000\)",
        ),
        (  # root, <use>, then 150 (g, use) pairs and the last g
            f'<defs>{CHAIN}<g id="c150"/></defs><use href="#c0"/>',
            r"elements are nested 303 deep once <use> clones are expanded \(at most 100\)",
        ),
        (
            '<g id="a"><use id="ua" href="#b"/></g><g id="b"><use href="#a"/></g>',
            r"element 'ua': <use> reference loop through '#b'",
        ),
        (
            f'<defs><g id="a0"><use href="#a9"/></g>{bomb_levels("a", 9, 10)}</defs>'
            '<use href="#a9"/>',
            "reference loop through",
        ),
    ],
    ids=["bomb", "saturated", "shapes", "chain", "loop", "loop-in-bomb"],
)
def test_use_structure_is_refused_before_it_is_expanded(body, match, monkeypatch):
    def walk(*args, **kwargs):
        raise AssertionError("the walk started")

    monkeypatch.setattr(SvgReader, "walk", walk)
    refused(svg(body), match)  # which also bounds the measuring work by the file's size


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_measure_is_what_the_walk_does(name, monkeypatch):
    seen = []
    real = SvgReader.scenario

    def scenario(self, *args):
        result = real(self, *args)
        seen.append((self.measuring.extent(), self.visits, self.shapes))
        return result

    monkeypatch.setattr(SvgReader, "scenario", scenario)
    parse_scenario(SCENARIOS[name].read_bytes(), name)
    ((extent, visits, shapes),) = seen
    assert extent.elements == visits > 1 and extent.shapes == shapes > 1
    assert 3 <= extent.depth <= 10


def test_clones_parse_each_attribute_once(monkeypatch):
    """A clone re-reads no long attribute: a transform or style is parsed once per element."""
    long_style = "fill:#000;" * 900 + "display:inline"
    body = (
        f'<defs><g id="a0"><rect inkscape:label="Road" width="1" height="1" '
        f'transform="{"translate(1,0) " * 600}" style="{long_style}"/></g>'
        f"{bomb_levels('a', 2, 30)}</defs><use href='#a2'/>"
    )
    parsed = []
    real = Attributes.parse_transform

    def parse_transform(self, element, where):
        parsed.append(element)
        return real(self, element, where)

    monkeypatch.setattr(Attributes, "parse_transform", parse_transform)
    s = load(body)
    assert len(s.surfaces) == 900  # the rect, visited 900 times ...
    assert len(parsed) == len({id(e) for e in parsed})  # ... and every transform parsed once
    np.testing.assert_allclose(s.surfaces[0].rings[0].min(axis=0), [600, 0])


def test_huge_path_data_is_refused_fast():
    refused(
        svg('<path inkscape:label="Road" d="M 0 0 ' + "L 1 1 " * 1_000_000 + 'z"/>'),
        "characters of path data",
    )
    refused(
        svg('<polygon inkscape:label="Road" points="' + "1,1 " * 200_000 + '"/>'),
        "characters of path data",
    )


def test_curves_too_fine_to_flatten_are_refused_fast():
    curves = "c 9e5 9e5 -9e5 9e5 1 1 " * 20_000
    # MAX_VERTICES bounds the work and the memory (2 float64 a vertex) by itself.
    refused(
        svg(f'<path inkscape:label="Road" d="M 0 0 {curves}"/>'),
        "more than 2000000 vertices",
        memory=False,
    )


def test_surfaces_too_costly_to_rasterise_are_refused_fast():
    zigzag = " ".join(f"{i % 1000},{16000 * (i % 2)}" for i in range(20_000))
    refused(
        svg(
            f'<polygon inkscape:label="Road" points="{zigzag}"/>',
            size='width="1024" height="16000"',
        ),
        "too complex to rasterise",
    )


def test_library_errors_are_wrapped():
    error = refused(svg('<path id="p" inkscape:label="Road" d="M 0 0 L 10"/>'), "cannot be parsed")
    assert error.__cause__ is not None  # the svgelements error, chained with `from`


# ------------------------------------------------------------------- the original scenarios


@pytest.mark.parametrize("name", ORIGINALS)
def test_every_original_scenario_loads(reference, name):
    s = load_scenario(reference / "scenarios" / name)
    assert s.name == Path(name).stem and s.robots
    for pose in s.robots:
        assert 0 <= pose.x < s.width and 0 <= pose.y < s.height


@pytest.fixture
def original(reference):
    """Load one of the original scenario files (the test skips when they are absent)."""
    return lambda name: load_scenario(reference / "scenarios" / name)


def kinds(s: Scenario) -> dict[str, int]:
    out: dict[str, int] = {}
    for surface in s.surfaces:
        out[surface.kind] = out.get(surface.kind, 0) + 1
    return out


def test_arena2_facts(original):
    s = original("arena2.svg")
    assert (s.width, s.height) == (640, 480)
    assert [(p.x, p.y, p.heading) for p in s.robots] == [(570, 440, 0)]
    assert kinds(s) == {"grass": 1, "road": 5}
    assert [o.movable for o in s.obstacles] == [False] * 3
    np.testing.assert_array_equal(
        s.obstacles[0].rings[0], [[90, 130], [170, 130], [170, 160], [90, 160]]
    )
    assert s.pucks == ()


def test_arena1_facts_and_painters_order(original):
    s = original("arena1.svg")
    expected = [570, 440, 140.68, 334.70, 310, 410]
    assert [v for p in s.robots for v in (p.x, p.y)] == pytest.approx(expected, abs=0.01)
    assert [o.movable for o in s.obstacles] == [False, False, False, True]
    (puck,) = s.pucks
    assert puck.kind == "smallpuck" and puck.radius == 7.5
    assert (puck.x, puck.y) == pytest.approx((570, 400), abs=0.01)  # the original: (560, 390)
    # Roads are drawn after the grass, so they win (Java 8+ HashMap order had grass on top).
    assert s.friction_at(570, 200) == 1.0 and s.friction_at(300, 200) == 10.0


def test_minimal1_robots_are_inside_once_transforms_are_applied(original):
    s = original("minimal1.svg")
    expected = [81.06, 197.76, 201.43, 128.38]
    assert [v for p in s.robots for v in (p.x, p.y)] == pytest.approx(expected, abs=0.01)
    # Its grass layer is shifted off the page by the same translate(0,-260): as Inkscape shows.
    assert (friction_raster(s) == NO_SURFACE).all()


def test_scenar3_01_pucks_are_no_longer_stacked(original):
    s = original("scenar3_01.svg")
    assert len(s.robots) == 20 and len(s.pucks) == 5
    assert [o.movable for o in s.obstacles].count(False) == 40
    assert [o.movable for o in s.obstacles].count(True) == 15
    assert kinds(s) == {"grass": 1, "road": 5}  # the <a> wrapper counts as a road too
    centres = np.array([(p.x, p.y) for p in s.pucks])
    gaps = np.hypot(*(centres[:, None] - centres[None]).transpose(2, 0, 1))
    assert gaps[~np.eye(5, dtype=bool)].min() > 50
    assert all(p.kind == "bigpuck" and p.radius == 22.5 for p in s.pucks)


@pytest.mark.parametrize(
    "name",
    ["scenario2.svg", "scenario2_resized.svg", "scenario2_retitled.svg", "scenario_moje.svg"],
)
def test_scenario2_family_including_lower_case_labels(original, name):
    s = original(name)
    assert kinds(s) == {"grass": 1, "water": 1, "sand": 1, "road": 9}  # the group and 8 rects
    assert len(s.robots) == (8 if name == "scenario_moje.svg" else 6)
    assert len(s.pucks) == 4
    movable = [o.movable for o in s.obstacles]
    assert movable.count(True) == 15
    assert movable.count(False) == (13 if name == "scenario_moje.svg" else 15)
    road_group = next(x for x in s.surfaces if x.element_id == "g3304")
    assert len(road_group.regions) == 5


def test_scenario2_pucks_keep_their_drawn_size_unless_big(original):
    plain = original("scenario2.svg").pucks
    assert {p.kind for p in plain} == {"puck"}
    assert [p.radius for p in plain] == pytest.approx([10.03, 10.73, 11.2, 10.26], abs=0.01)
    assert {p.radius for p in original("scenario2_retitled.svg").pucks} == {22.5}


def test_ushape_files_and_the_myrobot_alias(original):
    assert [(p.x, p.y) for p in original("ushape2.svg").robots] == [(100, 372)]
    # ushape's layers are translate(-55,0): applied, the robot is where Inkscape shows it.
    assert [(p.x, p.y) for p in original("ushape.svg").robots] == [(105, 370)]
    (u,) = original("ushape2.svg").obstacles
    assert not u.movable and len(u.rings) == 1 and len(u.rings[0]) >= 8  # the concave U


def test_minimal3_and_scenar_files(original):
    s = original("minimal3.svg")
    assert [(p.x, p.y) for p in s.robots] == [(45, 190), (215, 70)]
    assert kinds(s) == {"grass": 1, "road": 1, "sand": 1}
    assert len(original("scenar2_01.svg").robots) == 10
    assert kinds(original("scenar2_01.svg")) == {"grass": 1, "road": 5}
    assert len(original("scenar1_01.svg").robots) == 2


# ---------------------------------------------------------------- the original's own rules


def original_rules(body: str, **kwargs) -> Scenario:
    return parse_scenario(svg(body, **kwargs), "test.svg", rules="original")


def test_rules_are_validated_and_cached_apart(tmp_path):
    for bad, error in (
        ("java", ValueError),
        ("Original", ValueError),
        (None, TypeError),
        (1, TypeError),
    ):
        with pytest.raises(error, match=r"scenario rules must be one of 'ours', 'original', not"):
            load_scenario("road", rules=bad)
    path = tmp_path / "shifted.svg"
    path.write_text(
        svg('<rect inkscape:label="Road" transform="translate(10,0)" width="5" height="5"/>')
    )
    ours, theirs = load_scenario(path), load_scenario(path, rules="original")
    assert ours.surfaces[0].rings[0][0, 0] == 10 and theirs.surfaces[0].rings[0][0, 0] == 0
    assert load_scenario(path, rules="original") is theirs and load_scenario(path) is ours


def test_original_rules_ignore_every_transform():
    body = (
        '<g inkscape:groupmode="layer" transform="translate(0,-260)">'  # minimal1's layers
        '<rect id="r" inkscape:label="Road" x="1" y="2" width="3" height="4" '
        'transform="translate(50,0)"/>'
        '<rect inkscape:label="Robot" x="40" y="30" width="12" height="12" '
        'transform="rotate(90 46 36) translate(0,270)"/></g>'
    )
    s = original_rules(body, size='width="100" height="80" viewBox="0 0 50 40"')
    np.testing.assert_array_equal(s.surfaces[0].rings[0], [[1, 2], [4, 2], [4, 6], [1, 6]])
    assert s.robots[1] == scenario_module.Pose(46.0, 36.0, 0.0)  # θ = 0: facing up


def test_original_rules_apply_a_labelled_groups_inner_transforms_only():
    s = original_rules(
        '<g transform="translate(1000,1000)">'
        '<g id="grp" inkscape:label="Road" transform="translate(30,0)">'
        '<rect width="10" height="10" transform="translate(0,20)"/>'
        '<g transform="translate(5,0)"><rect id="kid" inkscape:label="Sand" width="4" '
        'height="4" transform="translate(0,40)"/></g></g></g>'
    )
    group, kid = s.surfaces
    assert group.element_id == "grp" and kid.element_id == "kid"
    # The group: its children's transforms (and the <g> between), not its own nor above it.
    np.testing.assert_array_equal(group.rings[0], [[0, 20], [10, 20], [10, 30], [0, 30]])
    np.testing.assert_array_equal(group.rings[1], [[5, 40], [9, 40], [9, 44], [5, 44]])
    # The labelled child on its own: no transform at all.
    np.testing.assert_array_equal(kid.rings[0], [[0, 0], [4, 0], [4, 4], [0, 4]])


@pytest.mark.parametrize(
    "label, kind",
    [
        ("Road", "road"),
        ("vivae.arena.parts.Grass", "grass"),
        ("FixedObstacle", "fixedobstacle"),
        ("Obstacle", "obstacle"),
        ("road", None),  # case-sensitive class names
        ("ROAD", None),
        (" Road", None),
        ("Fixed", None),  # abstract classes
        ("Puck", None),
        ("vivae.arena.parts.Puck", None),
        ("Roda", None),  # unknown: skipped, not an error
        ("vivae.example.Road", None),
    ],
)
def test_original_rules_take_labels_as_exact_class_names(label, kind):
    s = original_rules(f'<rect id="x" inkscape:label="{label}" width="10" height="10"/>')
    parts = [x.kind for x in s.surfaces] + [
        "obstacle" if o.movable else "fixedobstacle" for o in s.obstacles
    ]
    assert parts == ([kind] if kind else [])


@pytest.mark.parametrize(
    "label, robot",
    [
        ("Robot", True),
        ("vivae.example.FRNNControlledRobot", True),
        ("vivae.example.MyRobot", True),
        ("vivae.arena.parts.Robot", True),
        ("FRNNControlledRobot", False),  # vivae.arena.parts.FRNNControlledRobot: no such class
        ("MyRobot", False),
        ("robot", False),
    ],
)
def test_original_rules_robot_labels(label, robot):
    s = original_rules(f'<rect inkscape:label="{label}" x="40" y="30" width="20" height="20"/>')
    assert [(p.x, p.y) for p in s.robots] == [(10, 10)] + ([(50, 40)] if robot else [])


def test_original_rules_skip_an_unknown_group_but_not_its_labelled_children():
    s = original_rules(
        '<g inkscape:label="Fixed"><rect inkscape:label="Road" width="10" height="10"/>'
        '<rect width="50" height="50"/></g>'
    )
    assert [x.kind for x in s.surfaces] == ["road"] and s.obstacles == ()
    refused(
        svg('<rect id="r" inkscape:label="road" width="5" height="5"/>', robot=False), "no robot"
    )
    with pytest.raises(ScenarioError, match=r"no robot: .*under the original's rules labels are"):
        parse_scenario(svg("", robot=False), "test.svg", rules="original")


def test_original_rules_put_pucks_at_their_bounding_boxs_top_left():
    s = original_rules(
        '<circle inkscape:label="SmallPuck" cx="30" cy="20" r="9"/>'
        '<circle inkscape:label="BigPuck" cx="60" cy="40" r="20" transform="translate(5,5)"/>'
        '<circle inkscape:label="Puck" cx="60" cy="40" r="20"/>'
    )
    assert [(p.kind, p.x, p.y, p.radius) for p in s.pucks] == [
        ("smallpuck", pytest.approx(21), pytest.approx(11), 7.5),
        ("bigpuck", pytest.approx(40), pytest.approx(20), 22.5),
    ]


def test_original_rules_on_scenario2(reference):
    """The original built every part but the 15 ``Fixed`` and 4 ``Puck`` (abstract classes,
    docs/fidelity.md#scenario-format); no transforms, so what is built sits where ours puts it."""
    path = reference / "scenarios" / "scenario2.svg"
    theirs, ours = load_scenario(path, rules="original"), load_scenario(path)
    assert kinds(theirs) == {"grass": 1, "water": 1, "sand": 1, "road": 9}
    assert len(theirs.robots) == 6 and theirs.robots == ours.robots
    assert all(p.heading == 0 for p in theirs.robots)
    assert [o.movable for o in theirs.obstacles] == [True] * 15  # 7 rects and 8 paths
    assert sum(not o.movable for o in ours.obstacles) == 15  # ours reads Fixed as FixedObstacle
    assert theirs.pucks == () and len(ours.pucks) == 4
    movable = [o for o in ours.obstacles if o.movable]
    for a, b in zip(theirs.obstacles, movable, strict=True):
        assert a.element_id == b.element_id
        for ra, rb in zip(a.rings, b.rings, strict=True):
            np.testing.assert_array_equal(ra, rb)
    np.testing.assert_array_equal(friction_raster(theirs), friction_raster(ours))


@pytest.mark.parametrize(
    "name, robots",
    [
        ("ushape.svg", [(160, 370)]),  # its layers' translate(-55,0) ignored
        ("arena1.svg", [(570, 440), (140.68, 334.70), (310, 410)]),
    ],
)
def test_original_rules_robots_as_semantics_lists_them(reference, name, robots):
    s = load_scenario(reference / "scenarios" / name, rules="original")
    assert [v for p in s.robots for v in (p.x, p.y)] == pytest.approx(np.ravel(robots), abs=0.01)


def test_original_rules_on_the_other_originals(reference):
    arena1 = load_scenario(reference / "scenarios" / "arena1.svg", rules="original")
    ((puck),) = arena1.pucks
    assert (puck.x, puck.y) == pytest.approx((560, 390), abs=0.01)  # as the original put it
    scenar3 = load_scenario(reference / "scenarios" / "scenar3_01.svg", rules="original")
    assert len({(p.x, p.y) for p in scenar3.pucks}) == 1 and len(scenar3.pucks) == 5  # stacked
    # minimal1's robots start off the page with its layers' translate ignored: the original let
    # them; the simulation cannot, so they are refused with where they would be.
    with pytest.raises(ScenarioError, match=r"is at \(81.06.*, 457.7.*\) with transforms ignored"):
        load_scenario(reference / "scenarios" / "minimal1.svg", rules="original")
    for name in ("scenario2_resized.svg", "scenario2_retitled.svg"):  # all lower case: no robot
        with pytest.raises(ScenarioError, match="no robot"):
            load_scenario(reference / "scenarios" / name, rules="original")


def test_env_keyword_passes_the_rules_through(tmp_path):
    import gymnasium

    import vivae_gym  # noqa: F401  (registers the envs)

    path = tmp_path / "shifted.svg"
    shifted_robot = f'<g transform="translate(30,0)">{ROBOT}</g>'
    path.write_text(
        svg(f'<rect inkscape:label="Grass" width="100" height="80"/>{shifted_robot}', robot=False)
    )
    env = gymnasium.make("ViVAE-Road-v0", scenario=str(path), scenario_rules="original")
    assert env.unwrapped.scenario.robots[0].x == 10
    assert gymnasium.make("ViVAE-Road-v0", scenario=str(path)).unwrapped.scenario.robots[0].x == 40
    vector = vivae_gym.ViVAEVectorEnv(2, scenario=str(path), scenario_rules="original")
    assert vector.scenario.robots[0].x == 10
    with pytest.raises(ValueError, match="scenario rules must be one of"):
        gymnasium.make("ViVAE-Road-v0", scenario_rules="java")


# ------------------------------------------------------------------------------ centre lines

LOOP = '<path id="loop" inkscape:label="CentreLine" d="M 10,10 L 90,10 L 90,70 L 10,70 Z"/>'


def test_a_centre_line_is_read_in_the_order_drawn():
    for body in (
        LOOP,
        '<polyline inkscape:label="CentreLine" points="10,10 90,10 90,70 10,70"/>',
        '<polygon inkscape:label="centerline" points="10,10 90,10 90,70 10,70 10,10"/>',
        '<g inkscape:label="CentreLine"><path d="M 10,10 L 90,10 L 90,70 L 10,70"/></g>',
    ):
        (line,) = load(body).centre_lines
        np.testing.assert_array_equal(line.points, [[10, 10], [90, 10], [90, 70], [10, 70]])
        assert line.length == 280.0
    ellipse = load('<ellipse inkscape:label="CentreLine" cx="50" cy="40" rx="30" ry="20"/>')
    (line,) = ellipse.centre_lines
    assert line.points[0].tolist() == [80.0, 40.0] and line.points[1][1] > 40  # clockwise
    assert len(load(LOOP + LOOP.replace('id="loop"', 'id="other"')).centre_lines) == 2


def test_a_centre_line_is_not_physical():
    road = '<rect inkscape:label="Grass" width="100" height="80"/><rect inkscape:label="Road" x="5" y="5" width="90" height="20"/>'  # noqa: E501
    plain, lined = load(road), load(road + LOOP)
    np.testing.assert_array_equal(friction_raster(plain), friction_raster(lined))
    assert lined.surfaces[1].rings[0].tolist() == plain.surfaces[1].rings[0].tolist()
    assert not lined.obstacles and lined.robots == plain.robots
    # inside a labelled group it adds nothing to the group's outline
    grouped = load(f'<g inkscape:label="Road"><rect x="5" y="5" width="90" height="20"/>{LOOP}</g>')
    assert len(grouped.surfaces[0].rings) == 1 and len(grouped.centre_lines) == 1
    # the original had no such label: its loader skips it, as any label it did not know
    assert parse_scenario(svg(LOOP), "test.svg", rules="original").centre_lines == ()


def test_a_centre_line_of_fewer_than_three_points_is_refused():
    refused(
        svg('<polyline id="cl" inkscape:label="CentreLine" points="10,10 90,10 10,10"/>'),
        "3 or more distinct points",
    )


@pytest.mark.parametrize("name", ["road", "oval", "paper", "paper-starts", "convoy"])
def test_a_bundled_loop_has_its_centre_line_on_its_road(name):
    s = load_scenario(name)
    (line,) = s.centre_lines
    arc = np.arange(0.0, line.length, 0.5)
    points = np.array([line.point_at(a) for a in arc])
    on_road = np.asarray(s.friction_at(points[:, 0], points[:, 1])) == SURFACE_FRICTION["road"]
    if name.startswith("paper"):  # all but the 60 px gap of the bottom side
        assert np.array_equal(arc[~on_road], np.arange(1110.0, 1170.0, 0.5))
    else:
        assert on_road.all()
    for pose in s.robots:  # the poses on road lie on it, facing along it
        if s.friction_at(pose.x, pose.y) != SURFACE_FRICTION["road"]:
            continue
        at, distance = line.project(np.array([[pose.x, pose.y]]))
        assert distance[0] < 1.0
        ahead = line.point_at(at[0] + 5.0) - line.point_at(at[0])
        along = math.atan2(ahead[0], -ahead[1])
        assert abs((pose.heading - along + math.pi) % math.tau - math.pi) < 0.2, (name, pose)
