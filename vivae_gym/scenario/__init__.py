"""Scenarios: arenas drawn in Inkscape, loaded into pure data (no pymunk, no pygame).

A scenario is an SVG file whose shapes are typed by their ``inkscape:label`` (the name shown in
Inkscape's *Layers and Objects* dialog): surfaces (``Road``, ``Grass``, ``Sand``, ``Water``,
``Target``) paint a friction onto the ground, ``FixedObstacle``/``Obstacle`` are solid polygons,
``Puck``/``SmallPuck``/``BigPuck`` movable discs and ``Robot`` a start pose. Labels are matched
case-insensitively; a dotted label uses its last part (``vivae.example.FRNNControlledRobot``), and
``FRNNControlledRobot``/``MyRobot`` mean ``Robot``, ``Fixed`` means ``FixedObstacle``.

Where this loader departs from the original Java one, on purpose (see ``docs/scenarios.md``):

* every SVG transform is applied (the original ignored them, which put the robots of
  ``minimal1.svg`` off the page and stacked the pucks of ``scenar3_01.svg``);
* surfaces paint in document order, the later one winning, instead of Java ``HashMap`` order;
* a puck sits at the centre of what is drawn, not at its bounding box's top-left corner;
* an unknown label is an error, not silently skipped.

``rules="original"`` reads a file as the Java loader did instead (transforms ignored, labels
exact class names, abstract and unknown ones skipped, pucks at their bounding box's corner), so
that an original file replays as it did in Java.

The file is parsed with defusedxml (no DTDs, entities or external references) under limits on
size, element count and nesting, so a hostile file fails fast with a :class:`ScenarioError`.
Geometry (path data, transforms, arcs and curves) goes through svgelements.

This package's root is the entry point: the bundled scenarios and the loader. The pieces live in
:mod:`~vivae_gym.scenario.data` (the data model), :mod:`~vivae_gym.scenario.insideness` (what is
inside an outline), :mod:`~vivae_gym.scenario.limits`, :mod:`~vivae_gym.scenario.geometry`, and
the SVG reader's stages (:mod:`~vivae_gym.scenario.svg_reader` lists them); the model, limits and
tolerances are also importable from here.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

from .centre_line import CentreLine
from .data import (
    LABEL_ALIASES,
    NO_SURFACE,
    ORIGINAL_LABELS,
    PART_LABELS,
    PUCK_RADIUS,
    SCENARIO_RULES,
    SURFACE_FRICTION,
    Obstacle,
    Pose,
    Puck,
    Region,
    Scenario,
    ScenarioError,
    Surface,
)
from .limits import (
    MAX_ARENA_CELLS,
    MAX_ARENA_SIDE,
    MAX_COORDINATE,
    MAX_CURVE_PIECES,
    MAX_DEPTH,
    MAX_ELEMENTS,
    MAX_FILE_BYTES,
    MAX_PATH_DATA,
    MAX_RASTER_BYTES,
    MAX_RASTER_WORK,
    MAX_SHAPES,
    MAX_VERTICES,
)
from .svg_reader import SvgReader
from .svg_shapes import BBOX_TOLERANCE, FLATTEN_TOLERANCE
from .svg_xml import parse_xml

__all__ = [
    "BBOX_TOLERANCE",
    "FLATTEN_TOLERANCE",
    "LABEL_ALIASES",
    "MAX_ARENA_CELLS",
    "MAX_ARENA_SIDE",
    "MAX_COORDINATE",
    "MAX_CURVE_PIECES",
    "MAX_DEPTH",
    "MAX_ELEMENTS",
    "MAX_FILE_BYTES",
    "MAX_PATH_DATA",
    "MAX_RASTER_BYTES",
    "MAX_RASTER_WORK",
    "MAX_SHAPES",
    "MAX_VERTICES",
    "NO_SURFACE",
    "ORIGINAL_LABELS",
    "PART_LABELS",
    "PROCEDURAL",
    "PUCK_RADIUS",
    "SCENARIOS",
    "SCENARIO_RULES",
    "SURFACE_FRICTION",
    "CentreLine",
    "Obstacle",
    "Pose",
    "Puck",
    "Region",
    "Scenario",
    "ScenarioError",
    "Surface",
    "list_scenarios",
    "load_scenario",
    "parse_scenario",
]

_BUNDLED = Path(__file__).resolve().parents[1] / "scenarios"
#: The bundled scenarios, name -> file. ``"road"`` is the environment's default.
SCENARIOS: dict[str, Path] = {
    "road": _BUNDLED / "road.svg",
    "arena": _BUNDLED / "arena.svg",
    "oval": _BUNDLED / "oval.svg",
    "paper": _BUNDLED / "paper.svg",
    "convoy": _BUNDLED / "convoy.svg",
    "paper-starts": _BUNDLED / "paper-starts.svg",
}


#: The name of the generated tracks (:mod:`vivae_gym.scenario.procedural`): the env takes
#: ``scenario="procedural"`` with ``track_seed``; :func:`load_scenario` gives track 0.
PROCEDURAL = "procedural"


def list_scenarios() -> list[str]:
    """Names of the bundled scenarios and ``"procedural"`` (generated tracks), accepted by
    :func:`load_scenario`."""
    return [*SCENARIOS, PROCEDURAL]


def check_rules(rules) -> str:
    """``rules`` if it is one of :data:`SCENARIO_RULES`, else a TypeError (not a string) or a
    ValueError (another string) naming them."""
    if isinstance(rules, str) and rules in SCENARIO_RULES:
        return rules
    error = ValueError if isinstance(rules, str) else TypeError
    raise error(
        f"scenario rules must be one of {', '.join(map(repr, SCENARIO_RULES))}, not {rules!r}"
    )


def load_scenario(source: str | os.PathLike[str] | Scenario, rules: str = "ours") -> Scenario:
    """Load a scenario: a bundled name (see :func:`list_scenarios`; ``"procedural"`` is the
    generated track of seed 0, :func:`vivae_gym.scenario.procedural.generate_track`), an SVG
    path, or a Scenario.

    Files are cached by path, modification time, size and rules, so repeated loads (one per env)
    share one read-only :class:`Scenario` and its raster.

    Args:
        source: the scenario; a Scenario is returned as it is, whatever ``rules``.
        rules: ``"ours"`` (the default) or ``"original"``: read the file as the original Java
            loader did (transforms ignored, labels case-sensitive class names, abstract
            ``Fixed``/``Puck`` and unknown labels skipped, pucks at their bounding box's top-left
            corner); see ``docs/scenarios.md``.

    Raises:
        ScenarioError: the file is missing, unreadable or not a valid scenario; the message
            starts with the path and names the problem.
        ValueError: ``rules`` is not one of :data:`SCENARIO_RULES`.
        TypeError: ``source`` or ``rules`` is of another type.
    """
    check_rules(rules)
    if isinstance(source, Scenario):
        return source
    if isinstance(source, str) and not source.strip():
        raise ScenarioError(
            f"scenario name is empty ({source!r}): give a bundled scenario "
            f"({', '.join(SCENARIOS)}) or the path of an SVG file"
        )
    if source == PROCEDURAL:
        from .procedural import generate_track  # scipy's interpolation, only when asked for

        return generate_track(0)
    if isinstance(source, str) and source in SCENARIOS:
        path, where = SCENARIOS[source], SCENARIOS[source].name
    elif isinstance(source, str | os.PathLike):
        path = Path(os.fspath(source))
        where = str(path)
        if not path.exists() and isinstance(source, str) and path.suffix == "":
            raise ScenarioError(
                f"{source}: not a bundled scenario ({', '.join(SCENARIOS)}) and no such file"
            )
    else:
        raise TypeError(
            f"scenario must be a name, a path or a Scenario, not {type(source).__name__}"
        )
    try:
        stat = path.stat()
    except OSError as exc:
        raise ScenarioError(f"{where}: cannot read the file ({exc.strerror or exc})") from exc
    return _load_file(str(path.resolve()), where, stat.st_mtime_ns, stat.st_size, rules)


@functools.lru_cache(maxsize=16)
def _load_file(path: str, where: str, mtime_ns: int, size: int, rules: str) -> Scenario:
    if size > MAX_FILE_BYTES:
        raise ScenarioError(f"{where}: file is larger than {MAX_FILE_BYTES // 2**20} MiB")
    try:
        with open(path, "rb") as handle:
            data = handle.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ScenarioError(f"{where}: cannot read the file ({exc.strerror or exc})") from exc
    return parse_scenario(data, where, name=Path(path).stem, source=path, rules=rules)


def parse_scenario(
    data: bytes | str,
    where: str = "<string>",
    *,
    name: str | None = None,
    source=None,
    rules: str = "ours",
) -> Scenario:
    """Build a scenario from SVG text (what :func:`load_scenario` does after reading the file).

    Args:
        data: the SVG document.
        where: how messages name the document (a file name or path).
        name: the scenario's name; defaults to ``where``'s stem.
        source: recorded as :attr:`Scenario.source`.
        rules: ``"ours"`` or ``"original"``, as for :func:`load_scenario`.
    """
    check_rules(rules)
    if isinstance(data, str):
        data = data.encode("utf-8")
    if len(data) > MAX_FILE_BYTES:
        raise ScenarioError(f"{where}: file is larger than {MAX_FILE_BYTES // 2**20} MiB")
    root, lines = parse_xml(data, where)
    reader = SvgReader(root, lines, where, rules)
    return reader.scenario(name if name is not None else Path(where).stem, source)
