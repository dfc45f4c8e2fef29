"""A scenario as an Inkscape SVG that :func:`vivae_gym.load_scenario` reads back to it.

Generated scenarios (:mod:`vivae_gym.scenario.procedural`) are data; written out they open in
Inkscape like any drawn scenario, to look at, edit or share. Every outline is written as a path
of straight segments whose coordinates are the shortest decimal strings that read back to the
same floats (Python's ``repr``), under no transform, so the file paints the same friction raster
bit for bit. Start poses are 12 px squares centred on the pose under a rotation matrix; they
read back to within rounding of a few ulp. Each part is labelled as the reader wants it
(``inkscape:label``), in layers: Ground (surfaces, painting order), Obstacles (fixed and
movable obstacles, pucks), Robots (start poses, in order) and Centre lines.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .data import PART_LABELS, Scenario, Surface

#: Fill colours of the parts, as the bundled scenarios have them.
COLOURS = {
    "road": "#3c3c3c",
    "grass": "#4f9a2f",
    "sand": "#e3c77a",
    "water": "#3a78c9",
    "target": "#d9463e",
    "fixedobstacle": "#7a4a24",
    "obstacle": "#c98a3d",
    "puck": "#e9e9e9",
    "smallpuck": "#f2f2f2",
    "bigpuck": "#f2d13a",
    "robot": "#ffffff",
}
#: How a centre line is drawn: a dashed line, no fill.
CENTRE_LINE_STYLE = "fill:none;stroke:#ffd23f;stroke-width:1.5;stroke-dasharray:6,6"


def _number(value: float) -> str:
    """The shortest decimal string that reads back to ``value`` (``-0.0`` written ``0``)."""
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"cannot write a coordinate {value!r}")
    return "0" if value == 0 else repr(value)


def path_data(rings, close: bool = True) -> str:
    """Rings as path data: one subpath of straight segments per ring."""
    pieces = []
    for ring in rings:
        points = np.asarray(ring, dtype=np.float64).reshape(-1, 2)
        coords = [f"{_number(x)},{_number(y)}" for x, y in points]
        pieces.append("M " + " L ".join(coords) + (" Z" if close else ""))
    return " ".join(pieces)


class _Ids:
    """Element ids, unique in the document: a part's own if it has one, else kind-number."""

    def __init__(self) -> None:
        self.used: set[str] = set()

    def __call__(self, wanted: str, kind: str) -> str:
        ident = wanted if wanted and wanted not in self.used else ""
        number = len(self.used)
        while not ident or ident in self.used:
            number += 1
            ident = f"{kind}-{number}"
        self.used.add(ident)
        return ident


def _element(tag: str, ident: str, kind: str, attrs: dict[str, str], style: str = "") -> str:
    body = " ".join(f"{k}={quoteattr(v)}" for k, v in attrs.items())
    fill = style or f"fill:{COLOURS[kind]};stroke:none"
    label = PART_LABELS[kind]
    return f'    <{tag} id="{ident}" inkscape:label="{label}" style="{fill}" {body} />'


def _layer(ident: str, label: str, children: list[str]) -> list[str]:
    return [
        f'  <g inkscape:groupmode="layer" id="{ident}" inkscape:label="{label}">',
        *children,
        "  </g>",
    ]


def _surface(surface: Surface, ids: _Ids) -> list[str]:
    """A surface as one path, or a labelled group of one path per region (each its fill rule)."""
    ident = ids(surface.element_id, surface.kind)
    colour = COLOURS.get(surface.kind, "#888888")
    styles = [f"fill:{colour};stroke:none;fill-rule:{r.fill_rule}" for r in surface.regions]
    if len(surface.regions) == 1:
        attrs = {"d": path_data(surface.regions[0].rings)}
        return [_element("path", ident, surface.kind, attrs, styles[0])]
    children = [
        f'      <path id="{ids(f"{ident}-{k + 1}", surface.kind)}" style="{style}" '
        f'd="{path_data(region.rings)}" />'
        for k, (region, style) in enumerate(zip(surface.regions, styles, strict=True))
    ]
    return [
        f'    <g id="{ident}" inkscape:label="{PART_LABELS[surface.kind]}">',
        *children,
        "    </g>",
    ]


def scenario_to_svg(scenario: Scenario) -> str:
    """The scenario as an Inkscape SVG document (text)."""
    ids = _Ids()
    ground = [line for surface in scenario.surfaces for line in _surface(surface, ids)]
    things = [
        _element("path", ids(o.element_id, kind), kind, {"d": path_data(o.rings)})
        for o in scenario.obstacles
        for kind in ["obstacle" if o.movable else "fixedobstacle"]
    ]
    things += [
        _element(
            "circle",
            ids(p.element_id, p.kind),
            p.kind,
            {"cx": _number(p.x), "cy": _number(p.y), "r": _number(p.radius)},
        )
        for p in scenario.pucks
    ]
    robots = []
    for pose in scenario.robots:
        c, s = math.cos(pose.heading), math.sin(pose.heading)
        matrix = " ".join(map(_number, (c, s, -s, c, pose.x, pose.y)))
        attrs = {
            "x": "-6",
            "y": "-6",
            "width": "12",
            "height": "12",
            "transform": f"matrix({matrix})",
        }
        robots.append(
            _element(
                "rect",
                ids("", "robot"),
                "robot",
                attrs,
                "fill:#ffffff;stroke:#000000;stroke-width:1",
            )
        )
    lines = [
        _element(
            "path",
            ids("", "centre-line"),
            "centreline",
            {"d": path_data([line.points])},
            CENTRE_LINE_STYLE,
        )
        for line in scenario.centre_lines
    ]
    width, height = _number(scenario.width), _number(scenario.height)
    layers = _layer("layer-ground", "Ground", ground)
    for ident, label, children in (
        ("layer-obstacles", "Obstacles", things),
        ("layer-robots", "Robots", robots),
        ("layer-centre-lines", "Centre lines", lines),
    ):
        if children:
            layers += _layer(ident, label, children)
    return "\n".join(
        [
            '<?xml version="1.0" encoding="UTF-8" standalone="no"?>',
            f"<!-- ViVAE scenario {scenario.name!r}, written by vivae_gym.scenario.svg_writer. -->",
            "<svg",
            '   xmlns="http://www.w3.org/2000/svg"',
            '   xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape"',
            f'   width="{width}" height="{height}" viewBox="0 0 {width} {height}" version="1.1">',
            f"  <title>{_escape(scenario.name)}</title>",
            *layers,
            "</svg>",
            "",
        ]
    )


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def save_scenario(scenario: Scenario, path: str | os.PathLike[str]) -> Path:
    """Write the scenario as an SVG file (see :func:`scenario_to_svg`); returns the path."""
    path = Path(path)
    path.write_text(scenario_to_svg(scenario), encoding="utf-8")
    return path
