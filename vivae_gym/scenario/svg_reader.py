"""The SVG reader: walks a scenario document's element tree and builds its Scenario.

It validates every attribute it reads (lengths, transforms, viewBoxes, path data) strictly, so a
bad file is refused with a message naming the element, and counts the work against the limits of
:mod:`vivae_gym.scenario_limits` before doing it: the ``<use>`` clones' element visits, depth
and shapes are measured on the reference graph before any is expanded (:meth:`SvgReader.measure`).
Under ``rules="original"`` it reads as the Java loader did (see :func:`vivae_gym.load_scenario`).
Geometry goes through svgelements.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from xml.etree.ElementTree import Element

import numpy as np
import svgelements as se

from .data import (
    LABEL_ALIASES,
    ORIGINAL_LABELS,
    PART_LABELS,
    PUCK_RADIUS,
    SURFACE_FRICTION,
    Obstacle,
    Pose,
    Puck,
    Region,
    Scenario,
    ScenarioError,
    Surface,
)
from .geometry import apply_matrix, arc_pieces, bbox, clean_ring, curve_pieces, matrix_stretch
from .insideness import FILL_RULES, fill_cost
from .limits import (
    MAX_ARENA_SIDE,
    MAX_COORDINATE,
    MAX_DEPTH,
    MAX_ELEMENTS,
    MAX_PATH_DATA,
    MAX_RASTER_WORK,
    MAX_SHAPES,
    MAX_VERTICES,
    raster_size_error,
)
from .svg_xml import split_tag

#: Largest distance (px) between a curve and the line segments that replace it.
FLATTEN_TOLERANCE = 0.1
#: Tolerance for robots and pucks, whose only use is their bounding box.
BBOX_TOLERANCE = 1e-3

_INKSCAPE_NS = "http://www.inkscape.org/namespaces/inkscape"
_XLINK_NS = "http://www.w3.org/1999/xlink"
_LABEL = f"{{{_INKSCAPE_NS}}}label"
_GROUPMODE = f"{{{_INKSCAPE_NS}}}groupmode"

_SHAPES = frozenset({"rect", "circle", "ellipse", "polygon", "polyline", "path"})
_CONTAINERS = frozenset({"g", "a", "svg", "switch"})
# Never drawn directly (defs and resources), so neither they nor their content become parts.
_NOT_RENDERED = frozenset(
    "defs symbol clipPath mask marker pattern linearGradient radialGradient meshgradient filter "
    "style script title desc metadata font font-face cursor view animate animateMotion "
    "animateTransform set mpath solidcolor hatch".split()
)
# Number tokens: every quantifier is unambiguous, so no input makes the regex backtrack badly.
_NUMBER_RE = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
_UNITS = ("px", "mm", "cm", "in", "pt", "pc", "%")
_PATH_CHARS_RE = re.compile(r"[\sMmZzLlHhVvCcSsQqTtAa0-9eE.,+-]*")
_TRANSFORM_ITEM_RE = re.compile(r"\s*([A-Za-z]+)\s*\(([^()]*)\)\s*,?")
_MAX_ATTRIBUTE = 100  # characters of a length attribute
_MAX_TRANSFORM = 10_000  # characters of a transform attribute
_MAX_VIEWBOX = 400  # characters of a viewBox attribute
# Counts of the pre-walk measure saturate here: a clone bomb's count stays a small integer.
_SATURATED = 10**18
_TRANSFORM_ARITY = {
    "matrix": (6,),
    "translate": (1, 2),
    "scale": (1, 2),
    "rotate": (1, 3),
    "skewX": (1,),
    "skewY": (1,),
}

# Parts whose outline only gives a bounding box (its centre, a puck's size): flattened finely.
_BBOX_KINDS = frozenset({"robot", "puck", "smallpuck", "bigpuck"})


def _count(n: int) -> str:
    """A count for messages; a saturated one as a lower bound."""
    return f"more than {_SATURATED:.0e}" if n >= _SATURATED else str(n)


def _numbers(text: str) -> list[float] | None:
    """The numbers of a comma- or space-separated list, or None if it holds anything else."""
    if set(_NUMBER_RE.sub(" ", text)) - set(" \t\r\n,"):
        return None
    return [float(v) for v in _NUMBER_RE.findall(text)]


class _Name:
    """An element's name for messages, formatted only if a message needs it (walks are hot)."""

    __slots__ = ("reader", "element", "prefix", "label")

    def __init__(self, reader: SvgReader, element: Element, prefix: str, label: str | None):
        self.reader, self.element, self.prefix, self.label = reader, element, prefix, label

    def __str__(self) -> str:
        return self.reader.describe(self.element, self.prefix, self.label)


@dataclass(eq=False)
class _Part:
    """A labelled element being collected: its outline regions and total transform."""

    kind: str
    label: str
    name: str  # how messages name it
    element_id: str
    matrix: se.Matrix
    regions: list[tuple[list[np.ndarray], str]] = field(default_factory=list)


@dataclass(frozen=True)
class Extent:
    """What the walk of a document will do, measured without expanding its ``<use>`` clones
    (counts saturate at 10**18)."""

    elements: int  # element visits, clones expanded
    depth: int  # deepest nesting, the root at 1, a <use> target one below its <use>
    shapes: int  # shapes whose outline a part needs, clones counted


class _Tally:
    """One element of the measuring walk: its pending children and its running totals."""

    __slots__ = (
        "element",
        "key",
        "pending",
        "elements",
        "depth",
        "shapes",
        "labelled_shapes",
        "labelled",
    )

    def __init__(self, element, key, pending, shape: bool, labelled: bool) -> None:
        self.element, self.key, self.pending, self.labelled = element, key, pending, labelled
        self.elements, self.depth = 1, 1
        self.shapes = int(shape)  # every shape in the subtree
        self.labelled_shapes = int(shape and labelled)  # those a part needs

    def add(self, child: tuple[int, int, int, int]) -> None:
        elements, depth, shapes, labelled_shapes = child
        self.elements = min(self.elements + elements, _SATURATED)
        self.depth = max(self.depth, depth + 1)
        self.shapes = min(self.shapes + shapes, _SATURATED)
        self.labelled_shapes = min(self.labelled_shapes + labelled_shapes, _SATURATED)

    def result(self) -> tuple[int, int, int, int]:
        # Inside a labelled element every shape is part of its outline.
        return (
            self.elements,
            self.depth,
            self.shapes,
            self.shapes if self.labelled else self.labelled_shapes,
        )


class SvgReader:
    """Walks the element tree in document order and collects the labelled parts."""

    def __init__(
        self, root: Element, lines: dict[Element, int], where: str, rules: str = "ours"
    ) -> None:
        self.root = root
        #: The original's rules (see :data:`vivae_gym.scenario.SCENARIO_RULES`): transforms
        #: ignored, labels exact class names, abstract and unknown ones skipped.
        self.original = rules == "original"
        self.lines = lines
        self.where = where
        self.ns = split_tag(root.tag)[0]
        self.ids: dict[str, Element] = {}
        for element in root.iter():
            ident = element.get("id")
            if ident is not None and isinstance(element.tag, str):
                self.ids.setdefault(ident, element)
        self.parts: list[_Part] = []
        self.visits = 0
        self.shapes = 0
        self.vertices = 0
        self.path_data = 0
        self.path_cache: dict[Element, se.Path] = {}
        # Parsed once per element, so that clones cost no re-parsing of long attributes.
        self.transforms: dict[Element, se.Matrix | None] = {}
        self.styles: dict[Element, dict[str, str]] = {}
        self.measured = 0  # elements the measuring walk looked at (a work bound for tests)

    # -------------------------------------------------------------------------------- helpers
    def fail(self, message: str) -> ScenarioError:
        return ScenarioError(f"{self.where}: {message}")

    def describe(self, element: Element, prefix: str = "", label: str | None = None) -> str:
        """How messages name an element: by id, else by tag and line, with its label."""
        ident = element.get("id")
        tag = split_tag(element.tag)[1]
        text = f"element '{prefix}{ident}'" if ident else f"<{tag}> element on line "
        if not ident:
            text += str(self.lines.get(element, "?"))
        return f"{text} ({label})" if label else text

    def prop(self, element: Element, name: str) -> str | None:
        """A presentation property: the ``style`` declaration, else the attribute."""
        style = self.styles.get(element)
        if style is None:
            style = {}
            for declaration in (element.get("style") or "").split(";"):
                key, _, value = declaration.partition(":")
                style.setdefault(key.strip(), value.replace("!important", "").strip())
            self.styles[element] = style
        if name in style:
            return style[name]
        value = element.get(name)
        return value.strip() if value is not None else None

    def number(self, element, name, where, *, default=None, relative=None, negative=False):
        """A length attribute in px (units px, mm, cm, in, pt, pc, or % of ``relative``)."""
        text = element.get(name)
        if text is None or (text.strip() == "auto" and default is not None):
            return default
        number, unit = text.strip(), ""
        if number[-1:].isalpha() or number[-1:] == "%":
            for suffix in _UNITS:
                if number.endswith(suffix):
                    number, unit = number[: -len(suffix)].rstrip(), suffix
                    break
        if len(number) > _MAX_ATTRIBUTE or _NUMBER_RE.fullmatch(number) is None:
            raise self.fail(
                f"{where}: {name} {text[:_MAX_ATTRIBUTE]!r} is not a finite number "
                f"(units allowed: {', '.join(_UNITS)})"
            )
        if unit == "%":
            if relative is None:
                raise self.fail(f"{where}: {name} {text!r}: a percentage is not allowed here")
            value = float(number) / 100.0 * relative
        else:
            value = float(se.Length(number + unit).value(ppi=96.0))
        if not math.isfinite(value):
            raise self.fail(f"{where}: {name} {text!r} is not a finite number")
        if abs(value) > MAX_COORDINATE:
            raise self.fail(f"{where}: {name} {text!r} is out of range (|v| > {MAX_COORDINATE:g})")
        if value < 0 and not negative:
            raise self.fail(f"{where}: {name} {text!r} is negative")
        return value

    def transform(self, element: Element, where) -> se.Matrix | None:
        """The element's ``transform`` attribute, validated strictly, as a matrix (parsed once
        per element: clones share it)."""
        if element in self.transforms:
            return self.transforms[element]
        self.transforms[element] = matrix = self.parse_transform(element, where)
        return matrix

    def parse_transform(self, element: Element, where) -> se.Matrix | None:
        text = element.get("transform")
        if text is None or not text.strip():
            return None
        if len(text) > _MAX_TRANSFORM:
            raise self.fail(f"{where}: transform is longer than {_MAX_TRANSFORM} characters")
        position = 0
        # Anchored matches one after the other (a search could backtrack quadratically).
        while (match := _TRANSFORM_ITEM_RE.match(text, position)) is not None:
            if match.end() == position:
                break
            position = match.end()
            kind, args = match.group(1), _numbers(match.group(2))
            if kind not in _TRANSFORM_ARITY or args is None:
                raise self.fail(f"{where}: transform {text[:80]!r} is not a valid SVG transform")
            if len(args) not in _TRANSFORM_ARITY[kind]:
                raise self.fail(
                    f"{where}: transform {text[:80]!r}: {kind}() takes "
                    f"{' or '.join(map(str, _TRANSFORM_ARITY[kind]))} numbers, not {len(args)}"
                )
        if text[position:].strip():
            raise self.fail(f"{where}: transform {text[:80]!r} is not a valid SVG transform")
        try:
            matrix = se.Matrix(text)
        except Exception as exc:  # svgelements raises assorted errors on odd input
            raise self.fail(f"{where}: transform {text[:80]!r} cannot be parsed: {exc}") from exc
        values = (matrix.a, matrix.b, matrix.c, matrix.d, matrix.e, matrix.f)
        if not all(math.isfinite(v) and abs(v) <= MAX_COORDINATE for v in values):
            raise self.fail(f"{where}: transform {text[:80]!r} is not finite or out of range")
        return matrix

    def compose(self, element: Element, matrix: se.Matrix, where) -> se.Matrix:
        """The total transform of ``element`` inside a parent with total transform ``matrix``."""
        local = self.transform(element, where)
        return matrix if local is None else local * matrix

    def viewbox(self, element: Element, where) -> list[float] | None:
        """The element's ``viewBox`` (min-x, min-y, width, height), validated, or None."""
        text = element.get("viewBox")
        if text is None:
            return None
        if len(text) > _MAX_VIEWBOX:
            raise self.fail(f"{where}: viewBox is longer than {_MAX_VIEWBOX} characters")
        values = _numbers(text) or []
        if (
            len(values) != 4
            or not all(math.isfinite(v) and abs(v) <= MAX_COORDINATE for v in values)
            or values[2] <= 0
            or values[3] <= 0
        ):
            raise self.fail(
                f"{where}: viewBox {text[:80]!r} must be four numbers with width, height > 0"
            )
        return values

    def viewport(self, element, width, height, where) -> se.Matrix:
        """The viewBox-to-viewport transform of an <svg> or <symbol> of the given size."""
        box = self.viewbox(element, where)
        if box is None:
            return se.Matrix()
        aspect = (element.get("preserveAspectRatio") or "xMidYMid meet").strip()
        try:
            text = se.Viewbox.viewbox_transform(0.0, 0.0, width, height, *box, aspect)
            return se.Matrix(text) if text else se.Matrix()
        except Exception as exc:
            raise self.fail(f"{where}: cannot apply the viewBox ({exc})") from exc

    # ---------------------------------------------------------------------------- the walk
    def scenario(self, name: str, source) -> Scenario:
        """Read the arena size, walk the document, and build the :class:`Scenario`."""
        root, where = self.root, "the <svg> root"
        box = self.viewbox(root, where)
        # The arena is the page in px; a percentage size is a share of the viewBox.
        width = self.number(root, "width", where, relative=box[2] if box else None)
        height = self.number(root, "height", where, relative=box[3] if box else None)
        if box is not None:
            width = box[2] if width is None else width
            height = box[3] if height is None else height
        if width is None or height is None:
            raise self.fail(f"{where}: the arena size is missing: set width and height (px)")
        if not (width > 0 and height > 0):
            raise self.fail(f"{where}: the arena size {width:g} x {height:g} must be positive")
        if max(width, height) > MAX_ARENA_SIDE:
            raise self.fail(
                f"{where}: the arena {width:g} x {height:g} px is too large "
                f"(at most {MAX_ARENA_SIDE} px a side)"
            )
        too_big = raster_size_error(math.ceil(height), math.ceil(width))
        if too_big:
            raise self.fail(f"{where}: the arena {width:g} x {height:g} px {too_big}")
        # User-space size, for percentages inside the document.
        self.size = (box[2], box[3]) if box else (width, height)
        # Content goes through the viewBox first, then the root's own transform (SVG 2); the
        # original's rules ignore both, as every other transform.
        matrix = self.viewport(root, width, height, where)
        local = self.transform(root, where)
        matrix = matrix if local is None else matrix * local
        if self.original:
            matrix = se.Matrix()
        self.check_extent(self.measure())  # clone bombs, deep chains, loops: before any expansion
        self.walk(root, matrix, "nonzero", 1, [], frozenset(), "", is_root=True)
        return self.build(name, source, width, height)

    def check_extent(self, extent: Extent) -> None:
        """Refuse a document whose walk would exceed the limits, naming the value and limit."""
        if extent.depth > MAX_DEPTH:
            raise self.fail(
                f"elements are nested {_count(extent.depth)} deep once <use> clones are "
                f"expanded (at most {MAX_DEPTH})"
            )
        if extent.elements > MAX_ELEMENTS:
            raise self.fail(
                f"{_count(extent.elements)} elements once <use> clones are expanded "
                f"(at most {MAX_ELEMENTS})"
            )
        if extent.shapes > MAX_SHAPES:
            raise self.fail(
                f"{_count(extent.shapes)} shapes in labelled elements, counting <use> clones "
                f"(at most {MAX_SHAPES})"
            )

    def rendered(self, element, via_use: bool) -> tuple[str, bool]:
        """The element's tag and whether it is drawn at all (in SVG, not in defs, not hidden)."""
        namespace, tag = split_tag(element.tag)
        if namespace != self.ns or (tag in _NOT_RENDERED and not (via_use and tag == "symbol")):
            return tag, False
        return tag, self.prop(element, "display") != "none"

    def target(self, element) -> Element | None:
        """The element a <use> refers to, or None (the walk names what is wrong)."""
        href = self.use_href(element)
        return self.ids.get(href[1:]) if href.startswith("#") else None

    def measure(self) -> Extent:
        """How many elements the walk will visit, how deep and how many outlines it will
        compute, ``<use>`` clones expanded, measured without expanding them.

        Each (element, reached through a <use>) is measured once, so a clone bomb costs time
        linear in the file, not in its expansion; the walk is iterative, so a long <use> chain
        cannot exhaust Python's stack. A <use> reference loop is refused here.
        """
        done: dict[tuple[int, bool], tuple[int, int, int, int]] = {}
        on_stack: set[tuple[int, bool]] = set()
        stack = [self.tally(self.root, False)]
        on_stack.add(stack[0].key)
        while True:
            tally = stack[-1]
            if tally.pending:
                child, via_use = tally.pending.pop()
                key = (id(child), via_use)
                if key in done:
                    tally.add(done[key])
                elif key in on_stack:  # a cycle, closed through some <use> on the stack
                    loop = next(t for t in stack if t.key == key)
                    use = next(
                        t.element
                        for t in stack[stack.index(loop) :]
                        if split_tag(t.element.tag)[1] == "use"
                    )
                    raise self.fail(
                        f"{self.describe(use)}: <use> reference loop through {self.use_href(use)!r}"
                    )
                else:
                    stack.append(self.tally(child, via_use))
                    on_stack.add(key)
                continue
            stack.pop()
            on_stack.discard(tally.key)
            done[tally.key] = tally.result()
            if not stack:
                elements, depth, _, needed = done[tally.key]
                return Extent(elements, depth, needed)
            stack[-1].add(done[tally.key])

    def tally(self, element, via_use: bool) -> _Tally:
        """The measuring walk's record of ``element``, with the children the walk enters."""
        self.measured += 1
        tag, rendered = self.rendered(element, via_use)
        is_root = element is self.root and not via_use
        labelled = rendered and self.label(element, is_root) is not None
        shape = rendered and tag in _SHAPES
        pending = []
        if rendered and not shape:
            if tag == "use":
                target = self.target(element)
                if target is not None:
                    pending.append((target, True))
            elif tag in _CONTAINERS or tag == "symbol":
                pending.extend((child, False) for child in reversed(element))
        return _Tally(element, (id(element), via_use), pending, shape, labelled)

    def label(self, element, is_root: bool) -> str | None:
        """The element's label if it makes it a part: not the root's nor a layer's; under the
        original's rules only the class names it knew (:data:`ORIGINAL_LABELS`), exactly."""
        if is_root or element.get(_GROUPMODE) == "layer":
            return None
        label = element.get(_LABEL)
        if self.original:
            return label if label in ORIGINAL_LABELS else None
        return label.strip() if label is not None and label.strip() else None

    def walk(
        self, element, matrix, rule, depth, groups, chain, prefix, *, is_root=False, via_use=False
    ) -> None:
        """Visit ``element`` and its subtree under transform ``matrix`` and fill rule ``rule``.

        ``groups`` are the labelled ancestors collecting their union outline, ``chain`` the
        <use> targets being expanded (to catch loops), ``prefix`` names <use> instances.
        """
        self.visits += 1
        if self.visits > MAX_ELEMENTS:
            raise self.fail(f"more than {MAX_ELEMENTS} elements once <use> clones are expanded")
        if depth > MAX_DEPTH:
            raise self.fail(f"elements are nested more than {MAX_DEPTH} deep (through <use>)")
        tag, rendered = self.rendered(element, via_use)
        if not rendered:
            return
        label = self.label(element, is_root)
        name = _Name(self, element, prefix, label)
        kind = self.kind(label, name) if label is not None else None
        fill_rule = self.prop(element, "fill-rule")
        rule = fill_rule if fill_rule in FILL_RULES else rule
        if tag in _SHAPES:
            if kind is None and not groups:
                return  # decoration: no part needs its outline
            self.shapes += 1
            if self.shapes > MAX_SHAPES:
                raise self.fail(
                    f"more than {MAX_SHAPES} shapes in labelled elements (counting <use> clones)"
                )
            matrix = self.compose(element, matrix, name)
            fine = kind in _BBOX_KINDS or any(g.kind in _BBOX_KINDS for g in groups)
            if self.original and kind is not None:
                # The part's own outline ignores its transforms; its group's has them.
                region = (self.shape_rings(element, tag, se.Matrix(), fine, name), rule)
                if groups:
                    rings = self.shape_rings(element, tag, matrix, fine, name)
                    groups[-1].regions.append((rings, rule))
                self.parts.append(
                    self.part(kind, label, name, element, prefix, se.Matrix(), [region])
                )
                return
            region = (self.shape_rings(element, tag, matrix, fine, name), rule)
            for group in groups[-1:] if self.original else groups:
                group.regions.append(region)
            if kind is not None:
                self.parts.append(self.part(kind, label, name, element, prefix, matrix, [region]))
            return
        if tag not in _CONTAINERS and tag not in ("use", "symbol"):
            if kind is not None:
                raise self.fail(
                    f"{name}: a <{tag}> element cannot be a scenario part; use a rect, circle, "
                    "ellipse, polygon, polyline, path, or a group of them"
                )
            return  # text, images, lines...: decoration
        matrix = self.compose(element, matrix, name)
        if tag == "svg" and not is_root:
            x = self.number(element, "x", name, default=0.0, negative=True)
            y = self.number(element, "y", name, default=0.0, negative=True)
            w = self.number(element, "width", name, default=self.size[0], relative=self.size[0])
            h = self.number(element, "height", name, default=self.size[1], relative=self.size[1])
            matrix = self.viewport(element, w, h, name) * se.Matrix.translate(x, y) * matrix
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
                (self.placed(rings, outer, name), rule) for rings, rule in part.regions
            )

    def use_href(self, element) -> str:
        """A <use> element's reference, stripped: ``href`` (SVG 2), else ``xlink:href``; "" if
        it has none."""
        href = element.get("href")
        if href is None:
            href = element.get(f"{{{_XLINK_NS}}}href")
        return "" if href is None else href.strip()

    def expand_use(self, element, matrix, rule, depth, groups, chain, prefix, name) -> None:
        """Walk a <use> element's target as if it were its child, shifted by (x, y)."""
        href = self.use_href(element)
        if not href:
            raise self.fail(f"{name}: <use> has no href")
        if not href.startswith("#"):
            raise self.fail(
                f"{name}: <use> refers to {href!r}; only references to elements of the same "
                "file ('#id') are allowed"
            )
        target = self.ids.get(href[1:])
        if target is None:
            raise self.fail(f"{name}: <use> refers to {href!r}, which is not in the file")
        if target in chain:
            raise self.fail(f"{name}: <use> reference loop through {href!r}")
        x = self.number(element, "x", name, default=0.0, negative=True)
        y = self.number(element, "y", name, default=0.0, negative=True)
        if x or y:
            matrix = se.Matrix.translate(x, y) * matrix
        target_tag = split_tag(target.tag)[1]
        if target_tag in ("symbol", "svg"):
            w = self.number(element, "width", name, default=None, relative=self.size[0])
            h = self.number(element, "height", name, default=None, relative=self.size[1])
            if w is not None and h is not None and target.get("viewBox") is not None:
                matrix = self.viewport(target, w, h, name) * matrix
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

    def kind(self, label: str, name: str) -> str:
        if self.original:
            return ORIGINAL_LABELS[label]
        key = label.rsplit(".", 1)[-1].strip().lower()
        key = LABEL_ALIASES.get(key, key)
        if key not in PART_LABELS:
            raise self.fail(
                f"{name} has an unknown label {label!r}; allowed labels (any case): "
                f"{', '.join(PART_LABELS.values())}; also Fixed (= FixedObstacle), "
                "FRNNControlledRobot and MyRobot (= Robot), and dotted names such as "
                "vivae.example.FRNNControlledRobot (the last part counts). Put decoration in "
                "a layer or leave it unlabelled"
            )
        return key

    def part(self, kind, label, name, element, prefix, matrix, regions) -> _Part:
        ident = element.get("id")
        element_id = f"{prefix}{ident}" if ident else ""
        return _Part(kind, label, str(name), element_id, matrix, regions)

    # ------------------------------------------------------------------------- shapes
    def shape_rings(self, element, tag, matrix, fine, name) -> list[np.ndarray]:
        """The element's outline as transformed, flattened rings (raw: may be degenerate)."""
        tolerance = BBOX_TOLERANCE if fine else FLATTEN_TOLERANCE
        stretch = matrix_stretch(matrix)
        local_tolerance = tolerance / stretch if stretch > 0 else math.inf
        return self.placed(self.local_rings(element, tag, local_tolerance, name), matrix, name)

    def placed(self, rings, matrix, name) -> list[np.ndarray]:
        """Rings mapped by ``matrix``, refused if a coordinate is not finite or out of range."""
        rings = [apply_matrix(matrix, r) for r in rings]
        for ring in rings:
            if not np.all(np.isfinite(ring)) or (
                len(ring) and np.max(np.abs(ring)) > MAX_COORDINATE
            ):
                raise self.fail(
                    f"{name}: coordinates are not finite or out of range (|v| > "
                    f"{MAX_COORDINATE:g} px) once transforms are applied"
                )
        return rings

    def local_rings(self, element, tag, tolerance, name) -> list[np.ndarray]:
        """The element's outline in its own coordinates, curves flattened to ``tolerance``."""
        size_x, size_y = self.size
        diagonal = math.hypot(size_x, size_y) / math.sqrt(2.0)
        if tag == "rect":
            x = self.number(element, "x", name, default=0.0, relative=size_x, negative=True)
            y = self.number(element, "y", name, default=0.0, relative=size_y, negative=True)
            w = self.number(element, "width", name, default=0.0, relative=size_x)
            h = self.number(element, "height", name, default=0.0, relative=size_y)
            rx = self.number(element, "rx", name, default=-1.0, relative=size_x)
            ry = self.number(element, "ry", name, default=-1.0, relative=size_y)
            rx, ry = (ry if rx < 0 else rx), (rx if ry < 0 else ry)  # one given: both equal
            rx, ry = min(max(rx, 0.0), w / 2), min(max(ry, 0.0), h / 2)
            if w == 0 or h == 0:
                return []
            if rx == 0 or ry == 0:
                corners = [[x, y], [x + w, y], [x + w, y + h], [x, y + h]]
                return [np.array(corners, dtype=np.float64)]
            return self.flatten(se.Rect(x, y, w, h, rx, ry).segments(), tolerance)
        if tag == "circle":
            cx = self.number(element, "cx", name, default=0.0, relative=size_x, negative=True)
            cy = self.number(element, "cy", name, default=0.0, relative=size_y, negative=True)
            r = self.number(element, "r", name, default=0.0, relative=diagonal)
            return self.ellipse(cx, cy, r, r, tolerance)
        if tag == "ellipse":
            cx = self.number(element, "cx", name, default=0.0, relative=size_x, negative=True)
            cy = self.number(element, "cy", name, default=0.0, relative=size_y, negative=True)
            rx = self.number(element, "rx", name, default=-1.0, relative=size_x)
            ry = self.number(element, "ry", name, default=-1.0, relative=size_y)
            rx, ry = (ry if rx < 0 else rx), (rx if ry < 0 else ry)
            return self.ellipse(cx, cy, rx, ry, tolerance)
        if tag in ("polygon", "polyline"):
            text = element.get("points") or ""
            self.count_path_data(len(text))
            numbers = _numbers(text)
            if numbers is None:
                raise self.fail(f"{name}: points {text[:40]!r} are not a list of numbers")
            values = np.array(numbers, dtype=np.float64)
            if len(values) % 2:
                raise self.fail(f"{name}: points has an odd count of numbers ({len(values)})")
            self.count_vertices(len(values) // 2)
            return [values.reshape(-1, 2)] if len(values) else []
        return self.flatten(self.path(element, name), tolerance)

    def ellipse(self, cx, cy, rx, ry, tolerance) -> list[np.ndarray]:
        """A circle or ellipse as one ring, from (cx + rx, cy) clockwise on screen like SVG's."""
        if rx <= 0 or ry <= 0:
            return []
        # A multiple of 4, so the vertices include the extreme points: an exact bounding box.
        pieces = 4 * math.ceil(arc_pieces(max(rx, ry), math.tau, tolerance) / 4)
        self.count_vertices(pieces)
        angle = np.linspace(0.0, math.tau, pieces, endpoint=False)
        return [np.column_stack((cx + rx * np.cos(angle), cy + ry * np.sin(angle)))]

    def path(self, element, name) -> se.Path:
        """The element's parsed path data (cached: <use> clones share it)."""
        cached = self.path_cache.get(element)
        if cached is not None:
            return cached
        data = element.get("d") or ""
        self.count_path_data(len(data))
        stripped = data.strip()
        if stripped:
            bad = _PATH_CHARS_RE.match(data).end()
            if bad < len(data):
                raise self.fail(
                    f"{name}: path data has an invalid character {data[bad]!r} at position {bad}"
                )
            if stripped[0] not in "Mm":
                raise self.fail(f"{name}: path data must start with a moveto (M or m)")
        path, lexer = se.Path(), se.SVGLexicalParser()
        try:
            lexer.parse(path, stripped)
        except Exception as exc:  # svgelements raises bare ValueErrors (and others) on bad data
            raise self.fail(f"{name}: path data cannot be parsed ({data[:60]!r})") from exc
        if stripped[lexer.pos :].strip(" \t\r\n,"):  # svgelements stops quietly at junk
            raise self.fail(
                f"{name}: path data cannot be parsed from position {lexer.pos} "
                f"({stripped[lexer.pos : lexer.pos + 30]!r})"
            )
        self.path_cache[element] = path
        return path

    def count_path_data(self, count: int) -> None:
        self.path_data += count
        if self.path_data > MAX_PATH_DATA:
            raise self.fail(f"more than {MAX_PATH_DATA} characters of path data in total")

    def count_vertices(self, count: int) -> None:
        self.vertices += count
        if self.vertices > MAX_VERTICES:
            raise self.fail(f"more than {MAX_VERTICES} vertices once curves are flattened")

    def flatten(self, segments, tolerance: float) -> list[np.ndarray]:
        """Subpaths as vertex arrays: line ends kept, curves replaced by line segments."""
        rings: list[np.ndarray] = []
        chunks: list[np.ndarray] = []  # flattened curves, in order with the line ends
        points: list[tuple[float, float]] = []  # line ends since the last chunk
        started = False

        def flush() -> None:
            if points:
                self.count_vertices(len(points))
                chunks.append(np.array(points, dtype=np.float64))
                points.clear()

        def close() -> None:
            flush()
            if chunks:
                rings.append(np.concatenate(chunks))
                chunks.clear()

        for segment in segments:
            if isinstance(segment, se.Move):
                close()
                points.append((segment.end.x, segment.end.y))
                started = True
            elif isinstance(segment, se.Close):
                close()
                started = False
            else:
                start, end = segment.start, segment.end
                if not started:  # drawing on after a close: a new subpath from there
                    points.append((start.x, start.y))
                    started = True
                pieces = 1
                if not isinstance(segment, se.Line) and not (
                    isinstance(segment, se.Arc)
                    and (start == end or segment.rx == 0 or segment.ry == 0)
                ):
                    pieces = curve_pieces(segment, tolerance)
                if pieces > 1:
                    self.count_vertices(pieces)  # before the work, to bound it
                    flush()
                    inner = segment.npoint(np.linspace(0.0, 1.0, pieces + 1)[1:-1])
                    chunks.append(np.asarray(inner, dtype=np.float64).reshape(-1, 2))
                points.append((end.x, end.y))
        close()
        return rings

    # ------------------------------------------------------------------------ building
    def build(self, name: str, source, width: float, height: float) -> Scenario:
        robots, surfaces, obstacles, pucks = [], [], [], []
        for part in self.parts:
            if part.kind in SURFACE_FRICTION or part.kind in ("fixedobstacle", "obstacle"):
                regions = []
                for rings, rule in part.regions:
                    cleaned = [c for c in map(clean_ring, rings) if c is not None]
                    if cleaned:
                        regions.append(Region(tuple(cleaned), rule))
                if not regions:
                    raise self.fail(f"{part.name} has zero area")
                rings = tuple(r for region in regions for r in region.rings)
                if part.kind in SURFACE_FRICTION:
                    rules = {region.fill_rule for region in regions}
                    surfaces.append(
                        Surface(
                            kind=part.kind,
                            friction=SURFACE_FRICTION[part.kind],
                            rings=rings,
                            fill_rule=rules.pop() if len(rules) == 1 else "nonzero",
                            element_id=part.element_id,
                            regions=tuple(regions),
                        )
                    )
                else:
                    obstacles.append(Obstacle(part.kind == "obstacle", rings, part.element_id))
                continue
            box = bbox([r for rings, _ in part.regions for r in rings])
            if box is None:
                raise self.fail(f"{part.name} has no shape")
            x, y = (box[0] + box[2]) / 2.0, (box[1] + box[3]) / 2.0
            if part.kind == "robot":
                # The original let a robot start off the page (minimal1.svg's, transforms
                # ignored); the simulation cannot, under either rules.
                if not (0.0 <= x < width and 0.0 <= y < height):
                    raise self.fail(
                        f"{part.name} is outside the {width:g} x {height:g} arena: its centre "
                        f"is at ({x:.6g}, {y:.6g}) "
                        + (
                            "with transforms ignored (the original's rules)"
                            if self.original
                            else "once transforms are applied"
                        )
                    )
                m = part.matrix
                # Heading: where the element's own "up" axis (0, -1) points after transforms.
                heading = math.atan2(-m.c, m.d) if (m.c or m.d) else 0.0
                robots.append(Pose(x, y, heading + 0.0))
            else:
                radius = PUCK_RADIUS.get(part.kind, (box[2] - box[0] + box[3] - box[1]) / 4.0)
                if radius <= 0:
                    raise self.fail(f"{part.name} has zero size")
                if self.original:  # the original's puck centre: the bounding box's top left
                    x, y = box[0], box[1]
                pucks.append(Puck(x, y, radius, part.kind, part.element_id))
        if not robots:
            raise self.fail(
                "no robot: label at least one element 'Robot' (its centre is the start pose)"
                + (
                    "; under the original's rules labels are case-sensitive class names: "
                    "Robot, vivae.example.FRNNControlledRobot or vivae.example.MyRobot"
                    if self.original
                    else ""
                )
            )
        cost = sum(
            fill_cost(region.edges, math.ceil(height), math.ceil(width))
            for surface in surfaces
            for region in surface.regions
        )
        if cost > MAX_RASTER_WORK:
            raise self.fail(
                f"the surfaces are too complex to rasterise (about {cost:.3g} steps, at most "
                f"{MAX_RASTER_WORK:.3g}: fewer, smaller or simpler surfaces)"
            )
        return Scenario(
            name=name,
            width=float(width),
            height=float(height),
            robots=tuple(robots),
            surfaces=tuple(surfaces),
            obstacles=tuple(obstacles),
            pucks=tuple(pucks),
            source=None if source is None else str(source),
        )
