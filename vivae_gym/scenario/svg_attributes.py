"""Reading a scenario document's attributes strictly, each parsed once per element.

Lengths, transforms, viewBoxes and style properties are validated before use, so a bad file is
refused with a message naming the element (:meth:`Attributes.fail`); a ``<use>`` clone re-reads
nothing, since transforms and styles are cached per element.
"""

from __future__ import annotations

import math
import re
from typing import overload
from xml.etree.ElementTree import Element

import svgelements as se

from .data import ScenarioError
from .limits import MAX_COORDINATE
from .svg_xml import split_tag

# Number tokens: every quantifier is unambiguous, so no input makes the regex backtrack badly.
_NUMBER_RE = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
_UNITS = ("px", "mm", "cm", "in", "pt", "pc", "%")
_TRANSFORM_ITEM_RE = re.compile(r"\s*([A-Za-z]+)\s*\(([^()]*)\)\s*,?")
_MAX_ATTRIBUTE = 100  # characters of a length attribute
_MAX_TRANSFORM = 10_000  # characters of a transform attribute
_MAX_VIEWBOX = 400  # characters of a viewBox attribute
_TRANSFORM_ARITY = {
    "matrix": (6,),
    "translate": (1, 2),
    "scale": (1, 2),
    "rotate": (1, 3),
    "skewX": (1,),
    "skewY": (1,),
}


def number_list(text: str) -> list[float] | None:
    """The numbers of a comma- or space-separated list, or None if it holds anything else."""
    if set(_NUMBER_RE.sub(" ", text)) - set(" \t\r\n,"):
        return None
    return [float(v) for v in _NUMBER_RE.findall(text)]


class Attributes:
    """The attributes of one document's elements, and how messages about them are worded."""

    def __init__(self, where: str, lines: dict[Element, int]) -> None:
        self.where = where
        self.lines = lines
        # Parsed once per element, so that clones cost no re-parsing of long attributes.
        self.transforms: dict[Element, se.Matrix | None] = {}
        self.styles: dict[Element, dict[str, str]] = {}

    def fail(self, message: str) -> ScenarioError:
        """The error refusing the document: ``message`` after the document's name."""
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
        attribute = element.get(name)
        return attribute.strip() if attribute is not None else None

    @overload
    def number(
        self, element, name, where, *, default: float, relative=None, negative=False
    ) -> float: ...
    @overload
    def number(
        self, element, name, where, *, default: None = None, relative=None, negative=False
    ) -> float | None: ...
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
            kind, args = match.group(1), number_list(match.group(2))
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
        values = number_list(text) or []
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
            x, y, w, h = box
            text = se.Viewbox.viewbox_transform(0.0, 0.0, width, height, x, y, w, h, aspect)
            return se.Matrix(text) if text else se.Matrix()
        except Exception as exc:
            raise self.fail(f"{where}: cannot apply the viewBox ({exc})") from exc
