"""Historical markings: innovation numbers and node keys for structural mutations.

Identical structural mutations within one generation get the same numbers (Stanley &
Miikkulainen 2002, §3.2): linking the same node pair twice gives one innovation, splitting the
same connection twice gives one node and the same two new innovations. The caches are cleared
with :meth:`InnovationTracker.new_generation`; the counters never go back.
"""

from __future__ import annotations

from typing import Any


class InnovationTracker:
    """Hands out innovation numbers and node keys.

    Args:
        next_node: the first unused node key.
        next_innovation: the first unused innovation number.
    """

    def __init__(self, next_node: int, next_innovation: int) -> None:
        self.next_node = next_node
        self.next_innovation = next_innovation
        self._links: dict[tuple[int, int], int] = {}
        self._splits: dict[int, tuple[int, int, int]] = {}

    def new_generation(self) -> None:
        """Forget this generation's mutations (later ones get new numbers)."""
        self._links.clear()
        self._splits.clear()

    def link(self, source: int, target: int) -> int:
        """The innovation of a new link ``source → target``."""
        key = (source, target)
        innovation = self._links.get(key)
        if innovation is None:
            innovation = self._links[key] = self.next_innovation
            self.next_innovation += 1
        return innovation

    def split(self, innovation: int, source: int, target: int) -> tuple[int, int, int]:
        """(new node, innovation of source → node, innovation of node → target) for splitting
        connection ``innovation``."""
        found = self._splits.get(innovation)
        if found is None:
            node = self.next_node
            self.next_node += 1
            found = (node, self.link(source, node), self.link(node, target))
            self._splits[innovation] = found
        return found

    def state(self) -> dict[str, Any]:
        """JSON-able counters and caches (for an exact checkpoint taken mid-generation too)."""
        return {
            "next_node": self.next_node,
            "next_innovation": self.next_innovation,
            "links": [[s, t, i] for (s, t), i in self._links.items()],
            "splits": [[i, *v] for i, v in self._splits.items()],
        }

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> InnovationTracker:
        tracker = cls(int(state["next_node"]), int(state["next_innovation"]))
        tracker._links = {(int(s), int(t)): int(i) for s, t, i in state.get("links", [])}
        tracker._splits = {
            int(i): (int(n), int(a), int(b)) for i, n, a, b in state.get("splits", [])
        }
        return tracker
