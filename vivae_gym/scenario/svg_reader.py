"""The SVG reader: walks a scenario document in document order, collects its labelled parts and
builds its :class:`Scenario`, one stage per module:

1. :mod:`~vivae_gym.scenario.svg_xml` parses the file, bounded;
2. :mod:`~vivae_gym.scenario.svg_attributes` reads every attribute strictly, so a bad file is
   refused with a message naming the element;
3. :mod:`~vivae_gym.scenario.svg_labels` says what each element is (drawn or not, which part by
   its ``inkscape:label``, which element a ``<use>`` clones);
4. :mod:`~vivae_gym.scenario.svg_measure` measures the walk on the reference graph before any
   ``<use>`` clone is expanded, against the limits of :mod:`vivae_gym.scenario.limits`;
5. the walk (here) collects the parts, their outlines from :mod:`~vivae_gym.scenario.svg_shapes`
   (flattened, transformed);
6. :mod:`~vivae_gym.scenario.svg_build` builds the :class:`Scenario`.

Under ``rules="original"`` it reads as the Java loader did (see :func:`vivae_gym.load_scenario`).
"""

from __future__ import annotations

import math
from xml.etree.ElementTree import Element

import svgelements as se

from .data import NON_PHYSICAL, Scenario
from .insideness import FILL_RULES
from .limits import MAX_ARENA_SIDE, MAX_DEPTH, MAX_ELEMENTS, MAX_SHAPES, raster_size_error
from .svg_attributes import Attributes
from .svg_build import Document, Part, build
from .svg_labels import CONTAINERS, SHAPES, Labels
from .svg_measure import Measure
from .svg_shapes import Outlines
from .svg_xml import split_tag

# Parts whose outline only gives a bounding box (its centre, a puck's size): flattened finely.
_BBOX_KINDS = frozenset({"robot", "puck", "smallpuck", "bigpuck"})


class _Name:
    """An element's name for messages, formatted only if a message needs it (walks are hot)."""

    __slots__ = ("attributes", "element", "prefix", "label")

    def __init__(self, attributes: Attributes, element: Element, prefix: str, label: str | None):
        self.attributes, self.element, self.prefix, self.label = attributes, element, prefix, label

    def __str__(self) -> str:
        return self.attributes.describe(self.element, self.prefix, self.label)


class SvgReader:
    """Walks the element tree in document order and collects the labelled parts."""

    def __init__(
        self, root: Element, lines: dict[Element, int], where: str, rules: str = "ours"
    ) -> None:
        self.root = root
        #: The original's rules (see :data:`vivae_gym.scenario.SCENARIO_RULES`): transforms
        #: ignored, labels exact class names, abstract and unknown ones skipped.
        self.original = rules == "original"
        self.attributes = Attributes(where, lines)
        self.labels = Labels(root, self.attributes, self.original)
        self.measuring = Measure(self.labels)
        self.parts: list[Part] = []
        self.visits = 0
        self.shapes = 0

    def scenario(self, name: str, source) -> Scenario:
        """Read the arena size, walk the document, and build the :class:`Scenario`."""
        root, where, attributes = self.root, "the <svg> root", self.attributes
        width, height, box = self.arena(where)
        # User-space size, for percentages inside the document.
        self.size = (box[2], box[3]) if box else (width, height)
        # Content goes through the viewBox first, then the root's own transform (SVG 2); the
        # original's rules ignore both, as every other transform.
        matrix = attributes.viewport(root, width, height, where)
        local = attributes.transform(root, where)
        matrix = matrix if local is None else matrix * local
        if self.original:
            matrix = se.Matrix()
        self.outlines = Outlines(attributes, self.size)
        # Clone bombs, deep chains, loops: refused before any expansion.
        self.measuring.check(self.measuring.extent())
        self.walk(root, matrix, "nonzero", 1, [], frozenset(), "", is_root=True)
        document = Document(name, source, width, height, self.original, attributes.fail)
        return build(self.parts, document)

    def arena(self, where: str) -> tuple[float, float, list[float] | None]:
        """The arena's width and height (px: the page) and the root's viewBox, refused if the
        size is missing, not positive, or too large to rasterise."""
        root, attributes = self.root, self.attributes
        box = attributes.viewbox(root, where)
        # The arena is the page in px; a percentage size is a share of the viewBox.
        width = attributes.number(root, "width", where, relative=box[2] if box else None)
        height = attributes.number(root, "height", where, relative=box[3] if box else None)
        if box is not None:
            width = box[2] if width is None else width
            height = box[3] if height is None else height
        if width is None or height is None:
            raise attributes.fail(f"{where}: the arena size is missing: set width and height (px)")
        if not (width > 0 and height > 0):
            raise attributes.fail(
                f"{where}: the arena size {width:g} x {height:g} must be positive"
            )
        if max(width, height) > MAX_ARENA_SIDE:
            raise attributes.fail(
                f"{where}: the arena {width:g} x {height:g} px is too large "
                f"(at most {MAX_ARENA_SIDE} px a side)"
            )
        too_big = raster_size_error(math.ceil(height), math.ceil(width))
        if too_big:
            raise attributes.fail(f"{where}: the arena {width:g} x {height:g} px {too_big}")
        return width, height, box

    def walk(
        self, element, matrix, rule, depth, groups, chain, prefix, *, is_root=False, via_use=False
    ) -> None:
        """Visit ``element`` and its subtree under transform ``matrix`` and fill rule ``rule``.

        ``groups`` are the labelled ancestors collecting their union outline, ``chain`` the
        <use> targets being expanded (to catch loops), ``prefix`` names <use> instances.
        """
        attributes, labels = self.attributes, self.labels
        self.count_visit(depth)
        tag, rendered = labels.rendered(element, via_use)
        if not rendered:
            return
        label = labels.label(element, is_root)
        name = _Name(attributes, element, prefix, label)
        kind = labels.kind(label, name) if label is not None else None
        fill_rule = attributes.prop(element, "fill-rule")
        rule = fill_rule if fill_rule in FILL_RULES else rule
        if tag in SHAPES:
            if kind is not None or groups:  # else decoration: no part needs its outline
                self.shape(element, tag, matrix, rule, groups, prefix, kind, label, name)
            return
        if tag not in CONTAINERS and tag not in ("use", "symbol"):
            if kind is not None:
                raise attributes.fail(
                    f"{name}: a <{tag}> element cannot be a scenario part; use a rect, circle, "
                    "ellipse, polygon, polyline, path, or a group of them"
                )
            return  # text, images, lines...: decoration
        matrix = attributes.compose(element, matrix, name)
        if tag == "svg" and not is_root:
            matrix = self.nested_viewport(element, matrix, name)
        inner, outer, part = groups, matrix, None
        if kind is not None:
            if self.original:  # the outline in the part's own coordinates
                matrix = se.Matrix()
            part = self.part(kind, label, name, element, prefix, matrix, [])
            self.parts.append(part)  # in document order: before its labelled children
            inner = [*groups, part]
        if tag == "use":
            self.expand_use(element, matrix, rule, depth, inner, chain, prefix, name)
        else:
            for child in element:
                self.walk(child, matrix, rule, depth + 1, inner, chain, prefix)
        if self.original and part is not None and groups:
            # The original collects each group's outline only into the nearest labelled group,
            # which takes it with the transforms in between.
            groups[-1].regions.extend(
                (self.outlines.placed(rings, outer, name), rule) for rings, rule in part.regions
            )

    def count_visit(self, depth) -> None:
        """Count a visit, refused past :data:`MAX_ELEMENTS` visits (``<use>`` clones expanded)
        or :data:`MAX_DEPTH` levels."""
        self.visits += 1
        if self.visits > MAX_ELEMENTS:
            raise self.attributes.fail(
                f"more than {MAX_ELEMENTS} elements once <use> clones are expanded"
            )
        if depth > MAX_DEPTH:
            raise self.attributes.fail(
                f"elements are nested more than {MAX_DEPTH} deep (through <use>)"
            )

    def shape(self, element, tag, matrix, rule, groups, prefix, kind, label, name) -> None:
        """A shape's outline, for its part (``kind``, if labelled) and its labelled groups."""
        attributes = self.attributes
        self.shapes += 1
        if self.shapes > MAX_SHAPES:
            raise attributes.fail(
                f"more than {MAX_SHAPES} shapes in labelled elements (counting <use> clones)"
            )
        matrix = attributes.compose(element, matrix, name)
        fine = kind in _BBOX_KINDS or any(g.kind in _BBOX_KINDS for g in groups)
        if self.original and kind is not None:
            # The part's own outline ignores its transforms; its group's has them.
            region = (self.outlines.shape_rings(element, tag, se.Matrix(), fine, name), rule)
            if groups:
                rings = self.outlines.shape_rings(element, tag, matrix, fine, name)
                groups[-1].regions.append((rings, rule))
            self.parts.append(self.part(kind, label, name, element, prefix, se.Matrix(), [region]))
            return
        region = (self.outlines.shape_rings(element, tag, matrix, fine, name), rule)
        if kind not in NON_PHYSICAL:  # a centre line adds nothing to a labelled group's outline
            for group in groups[-1:] if self.original else groups:
                group.regions.append(region)
        if kind is not None:
            self.parts.append(self.part(kind, label, name, element, prefix, matrix, [region]))

    def nested_viewport(self, element, matrix, name):
        """A nested ``<svg>``'s transform: its viewport at (x, y), then ``matrix``."""
        attributes = self.attributes
        x = attributes.number(element, "x", name, default=0.0, negative=True)
        y = attributes.number(element, "y", name, default=0.0, negative=True)
        w = attributes.number(element, "width", name, default=self.size[0], relative=self.size[0])
        h = attributes.number(element, "height", name, default=self.size[1], relative=self.size[1])
        return attributes.viewport(element, w, h, name) * se.Matrix.translate(x, y) * matrix

    def expand_use(self, element, matrix, rule, depth, groups, chain, prefix, name) -> None:
        """Walk a <use> element's target as if it were its child, shifted by (x, y)."""
        attributes, labels = self.attributes, self.labels
        href = labels.use_href(element)
        if not href:
            raise attributes.fail(f"{name}: <use> has no href")
        if not href.startswith("#"):
            raise attributes.fail(
                f"{name}: <use> refers to {href!r}; only references to elements of the same "
                "file ('#id') are allowed"
            )
        target = labels.ids.get(href[1:])
        if target is None:
            raise attributes.fail(f"{name}: <use> refers to {href!r}, which is not in the file")
        if target in chain:
            raise attributes.fail(f"{name}: <use> reference loop through {href!r}")
        x = attributes.number(element, "x", name, default=0.0, negative=True)
        y = attributes.number(element, "y", name, default=0.0, negative=True)
        if x or y:
            matrix = se.Matrix.translate(x, y) * matrix
        target_tag = split_tag(target.tag)[1]
        if target_tag in ("symbol", "svg"):
            w = attributes.number(element, "width", name, default=None, relative=self.size[0])
            h = attributes.number(element, "height", name, default=None, relative=self.size[1])
            if w is not None and h is not None and target.get("viewBox") is not None:
                matrix = attributes.viewport(target, w, h, name) * matrix
        ident = element.get("id")
        self.walk(
            target,
            matrix,
            rule,
            depth + 1,
            groups,
            chain | {target},
            f"{prefix}{ident}/" if ident else prefix,
            via_use=True,
        )

    def part(self, kind, label, name, element, prefix, matrix, regions) -> Part:
        """A part of ``kind``, named in messages by ``name``; its id has its <use> prefix."""
        ident = element.get("id")
        element_id = f"{prefix}{ident}" if ident else ""
        return Part(kind, label, str(name), element_id, matrix, regions)
