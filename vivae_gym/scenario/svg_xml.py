"""Bounded XML parsing: a scenario file as an element tree, refused early if hostile.

defusedxml forbids DTDs, entities and external references; the tree builder counts elements and
nesting as they arrive, so a huge or deep document stops the parser instead of being built.
"""

from __future__ import annotations

import functools
from typing import Any
from xml.etree.ElementTree import Element, ParseError, TreeBuilder

import defusedxml
import defusedxml.ElementTree as defused_et

from .data import ScenarioError
from .limits import MAX_DEPTH, MAX_ELEMENTS

_SVG_NS = "http://www.w3.org/2000/svg"


class _Limit(Exception):
    """Raised from inside the XML parser's callbacks to stop it early."""


class _LimitedTreeBuilder:
    """A tree builder that counts elements and depth as they arrive and records line numbers."""

    def __init__(self) -> None:
        self._builder = TreeBuilder()
        # set once the parser exists: its expat object gives line numbers (defusedxml is untyped)
        self.parser: Any = None
        self.lines: dict[Element, int] = {}
        self._depth = 0
        self._count = 0

    def start(self, tag, attrs):
        self._depth += 1
        self._count += 1
        if self._depth > MAX_DEPTH:
            raise _Limit(f"elements are nested more than {MAX_DEPTH} deep")
        if self._count > MAX_ELEMENTS:
            raise _Limit(f"more than {MAX_ELEMENTS} elements")
        element = self._builder.start(tag, attrs)
        self.lines[element] = self.parser.parser.CurrentLineNumber
        return element

    def end(self, tag):
        self._depth -= 1
        return self._builder.end(tag)

    def close(self):
        return self._builder.close()


def parse_xml(data: bytes, where: str) -> tuple[Element, dict[Element, int]]:
    """The document's root element, safely: no DTD, entities or external references."""
    if not data.strip():
        raise ScenarioError(f"{where}: the file is empty")
    target = _LimitedTreeBuilder()
    parser = defused_et.DefusedXMLParser(target=target, forbid_dtd=True)
    target.parser = parser
    try:
        parser.feed(data)
        root = parser.close()
    except _Limit as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    except defusedxml.DTDForbidden as exc:
        raise ScenarioError(
            f"{where}: DTDs (<!DOCTYPE ...>) are not allowed in scenario files; remove it"
        ) from exc
    except defusedxml.EntitiesForbidden as exc:
        raise ScenarioError(f"{where}: XML entity declarations are not allowed") from exc
    except defusedxml.ExternalReferenceForbidden as exc:
        raise ScenarioError(f"{where}: external references are not allowed") from exc
    except ParseError as exc:
        raise ScenarioError(f"{where}: not well-formed XML (truncated or corrupt?): {exc}") from exc
    except (ValueError, LookupError) as exc:  # e.g. an unknown encoding declaration
        raise ScenarioError(f"{where}: cannot parse the XML: {exc}") from exc
    namespace, tag = split_tag(root.tag)
    if tag != "svg" or namespace not in (_SVG_NS, ""):
        raise ScenarioError(f"{where}: the root element is <{tag}>, not an SVG <svg> element")
    return root, target.lines


@functools.lru_cache(maxsize=1024)
def split_tag(tag) -> tuple[str, str]:
    """An element tag's (namespace, local name); ``("?", "")`` for comments and the like."""
    if not isinstance(tag, str):  # comments or processing instructions
        return "?", ""
    if tag.startswith("{"):
        namespace, _, local = tag[1:].partition("}")
        return namespace, local
    return "", tag
