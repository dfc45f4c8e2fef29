"""What each element of a scenario document is: drawn or not, a part (by its
``inkscape:label``) or not and of which kind, and which element a ``<use>`` clones.

The measuring pass (:mod:`vivae_gym.scenario.svg_measure`) and the walk
(:mod:`vivae_gym.scenario.svg_reader`) ask the same questions, so both ask them here.
"""

from __future__ import annotations

from xml.etree.ElementTree import Element

from .data import LABEL_ALIASES, ORIGINAL_LABELS, PART_LABELS
from .svg_attributes import Attributes
from .svg_xml import split_tag

_INKSCAPE_NS = "http://www.inkscape.org/namespaces/inkscape"
_XLINK_NS = "http://www.w3.org/1999/xlink"
_LABEL = f"{{{_INKSCAPE_NS}}}label"
_GROUPMODE = f"{{{_INKSCAPE_NS}}}groupmode"

#: The elements whose outline is a shape.
SHAPES = frozenset({"rect", "circle", "ellipse", "polygon", "polyline", "path"})
#: The elements whose children are drawn (besides ``<use>`` and a cloned ``<symbol>``).
CONTAINERS = frozenset({"g", "a", "svg", "switch"})
# Never drawn directly (defs and resources), so neither they nor their content become parts.
_NOT_RENDERED = frozenset(
    "defs symbol clipPath mask marker pattern linearGradient radialGradient meshgradient filter "
    "style script title desc metadata font font-face cursor view animate animateMotion "
    "animateTransform set mpath solidcolor hatch".split()
)


class Labels:
    """The document's elements by id, and what each of them is under the reading's rules."""

    def __init__(self, root: Element, attributes: Attributes, original: bool) -> None:
        self.root = root
        self.attributes = attributes
        #: The original's rules (see :data:`vivae_gym.scenario.SCENARIO_RULES`): transforms
        #: ignored, labels exact class names, abstract and unknown ones skipped.
        self.original = original
        self.ns = split_tag(root.tag)[0]
        self.ids: dict[str, Element] = {}
        for element in root.iter():
            ident = element.get("id")
            if ident is not None and isinstance(element.tag, str):
                self.ids.setdefault(ident, element)

    def rendered(self, element, via_use: bool) -> tuple[str, bool]:
        """The element's tag and whether it is drawn at all (in SVG, not in defs, not hidden)."""
        namespace, tag = split_tag(element.tag)
        if namespace != self.ns or (tag in _NOT_RENDERED and not (via_use and tag == "symbol")):
            return tag, False
        return tag, self.attributes.prop(element, "display") != "none"

    def label(self, element, is_root: bool) -> str | None:
        """The element's label if it makes it a part: not the root's nor a layer's; under the
        original's rules only the class names it knew (:data:`ORIGINAL_LABELS`), exactly."""
        if is_root or element.get(_GROUPMODE) == "layer":
            return None
        label = element.get(_LABEL)
        if self.original:
            return label if label in ORIGINAL_LABELS else None
        return label.strip() if label is not None and label.strip() else None

    def kind(self, label: str, name: object) -> str:
        """The part type (a key of :data:`PART_LABELS`) that ``label`` names; an unknown label is
        refused, ``name`` naming the element."""
        if self.original:
            return ORIGINAL_LABELS[label]
        key = label.rsplit(".", 1)[-1].strip().lower()
        key = LABEL_ALIASES.get(key, key)
        if key not in PART_LABELS:
            raise self.attributes.fail(
                f"{name} has an unknown label {label!r}; allowed labels (any case): "
                f"{', '.join(PART_LABELS.values())}; also Fixed (= FixedObstacle), "
                "FRNNControlledRobot and MyRobot (= Robot), CenterLine, and dotted names such as "
                "vivae.example.FRNNControlledRobot (the last part counts). Put decoration in "
                "a layer or leave it unlabelled"
            )
        return key

    def use_href(self, element) -> str:
        """A <use> element's reference, stripped: ``href`` (SVG 2), else ``xlink:href``; "" if
        it has none."""
        href = element.get("href")
        if href is None:
            href = element.get(f"{{{_XLINK_NS}}}href")
        return "" if href is None else href.strip()

    def target(self, element) -> Element | None:
        """The element a <use> refers to, or None (the walk names what is wrong)."""
        href = self.use_href(element)
        return self.ids.get(href[1:]) if href.startswith("#") else None
