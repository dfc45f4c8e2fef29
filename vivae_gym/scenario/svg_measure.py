"""Bounding the walk before it starts: what expanding a document's ``<use>`` clones would cost,
measured on the reference graph without expanding them.

A clone bomb (ten clones of ten clones of ...) or a long chain of clones is refused in time
linear in the file, with the count it would reach; so is a reference loop.
"""

from __future__ import annotations

from dataclasses import dataclass

from .limits import MAX_DEPTH, MAX_ELEMENTS, MAX_SHAPES
from .svg_labels import CONTAINERS, SHAPES, Labels
from .svg_xml import split_tag

# Counts of the pre-walk measure saturate here: a clone bomb's count stays a small integer.
_SATURATED = 10**18


def _count(n: int) -> str:
    """A count for messages; a saturated one as a lower bound."""
    return f"more than {_SATURATED:.0e}" if n >= _SATURATED else str(n)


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


class Measure:
    """The measuring pass over one document."""

    def __init__(self, labels: Labels) -> None:
        self.labels = labels
        self.measured = 0  # elements the measuring walk looked at (a work bound for tests)

    def extent(self) -> Extent:
        """How many elements the walk will visit, how deep and how many outlines it will
        compute, ``<use>`` clones expanded, measured without expanding them.

        Each (element, reached through a <use>) is measured once, so a clone bomb costs time
        linear in the file, not in its expansion; the walk is iterative, so a long <use> chain
        cannot exhaust Python's stack. A <use> reference loop is refused here.
        """
        done: dict[tuple[int, bool], tuple[int, int, int, int]] = {}
        on_stack: set[tuple[int, bool]] = set()
        stack = [self.tally(self.labels.root, False)]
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
                    href = self.labels.use_href(use)
                    raise self.labels.attributes.fail(
                        f"{self.labels.attributes.describe(use)}: <use> reference loop through "
                        f"{href!r}"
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
        labels = self.labels
        tag, rendered = labels.rendered(element, via_use)
        is_root = element is labels.root and not via_use
        labelled = rendered and labels.label(element, is_root) is not None
        shape = rendered and tag in SHAPES
        pending = []
        if rendered and not shape:
            if tag == "use":
                target = labels.target(element)
                if target is not None:
                    pending.append((target, True))
            elif tag in CONTAINERS or tag == "symbol":
                pending.extend((child, False) for child in reversed(element))
        return _Tally(element, (id(element), via_use), pending, shape, labelled)

    def check(self, extent: Extent) -> None:
        """Refuse a document whose walk would exceed the limits, naming the value and limit."""
        if extent.depth > MAX_DEPTH:
            raise self.labels.attributes.fail(
                f"elements are nested {_count(extent.depth)} deep once <use> clones are "
                f"expanded (at most {MAX_DEPTH})"
            )
        if extent.elements > MAX_ELEMENTS:
            raise self.labels.attributes.fail(
                f"{_count(extent.elements)} elements once <use> clones are expanded "
                f"(at most {MAX_ELEMENTS})"
            )
        if extent.shapes > MAX_SHAPES:
            raise self.labels.attributes.fail(
                f"{_count(extent.shapes)} shapes in labelled elements, counting <use> clones "
                f"(at most {MAX_SHAPES})"
            )
