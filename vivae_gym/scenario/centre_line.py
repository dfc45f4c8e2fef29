"""A road loop's centre line: a closed polyline in driving order, and progress along it.

Progress is what says whether a controller drives the road or remembers a route: each position
is projected on its nearest point of the centre line, and the moves of that point between steps
are summed, each taken the shorter way round the loop (so crossing the start line counts as
going on, not as a lap back), positive in driving direction. The sum depends only on where the
robot is, lap for lap: driving back and forth adds nothing, a loop over the grass that comes
back to the road adds nothing, driving backwards counts against it, and a cut across the
infield counts the arc between where it left the loop and where it rejoined it.

Pure numpy: the scenario data holds these (:attr:`vivae_gym.scenario.Scenario.centre_lines`),
the env reports progress from them, and the study's behaviour measures read them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: positions projected on the centre line at once (bounds the projection's memory)
CHUNK = 4096


@dataclass(frozen=True, eq=False)
class CentreLine:
    """A closed polyline in driving order (px): a road loop's centre line, or a route.

    Attributes:
        points: ``(n, 2)`` vertices; the last joins the first.
    """

    points: np.ndarray
    _segments: np.ndarray = field(init=False, repr=False, compare=False)
    _lengths: np.ndarray = field(init=False, repr=False, compare=False)
    _arc: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        points = np.array(self.points, dtype=np.float64).reshape(-1, 2)
        ends = np.roll(points, -1, axis=0)
        lengths = np.hypot(*(ends - points).T)
        if len(points) < 3 or not np.all(np.isfinite(points)) or not np.all(lengths > 0):
            raise ValueError("a loop needs 3 or more finite points, each apart from the next")
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "_segments", ends - points)
        object.__setattr__(self, "_lengths", lengths)
        object.__setattr__(self, "_arc", np.concatenate([[0.0], np.cumsum(lengths)[:-1]]))

    @property
    def length(self) -> float:
        """Its length, px."""
        return float(self._lengths.sum())

    @property
    def segments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """What :meth:`project` measures on, per segment: its start point and vector (px),
        its length and the arc position of its start (px); copies, so that a compiled
        projection (:mod:`vivae_gym.progress`) reads the very numbers this one does."""
        return self.points.copy(), self._segments.copy(), self._lengths.copy(), self._arc.copy()

    def project(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each position's nearest point on the loop: its arc position in [0, length) and its
        distance, px (``positions``: ``(T, 2)``)."""
        xy = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        arc, distance = np.empty(len(xy)), np.empty(len(xy))
        a, d, lengths = self.points, self._segments, self._lengths
        for lo in range(0, len(xy), CHUNK):
            part = xy[lo : lo + CHUNK, None, :] - a[None]  # (T, n, 2)
            t = np.clip((part * d).sum(axis=2) / lengths**2, 0.0, 1.0)
            gap = np.hypot(*(part - t[..., None] * d).transpose(2, 0, 1))
            k = gap.argmin(axis=1)
            rows = np.arange(len(k))
            arc[lo : lo + CHUNK] = (self._arc[k] + t[rows, k] * lengths[k]) % self.length
            distance[lo : lo + CHUNK] = gap[rows, k]
        return arc, distance

    def point_at(self, arc: float) -> np.ndarray:
        """The point at arc position ``arc`` (px, taken round the loop)."""
        arc = float(arc) % self.length
        k = int(np.searchsorted(self._arc, arc, side="right")) - 1
        return self.points[k] + (arc - self._arc[k]) / self._lengths[k] * self._segments[k]

    def progress(self, positions: np.ndarray) -> np.ndarray:
        """Progress round the loop at each position, px, from 0 at the first: the moves of
        the nearest point, each wrapped to less than half the loop, summed."""
        arc, _ = self.project(positions)
        half = self.length / 2
        moves = (np.diff(arc) + half) % self.length - half
        return np.concatenate([[0.0], np.cumsum(moves)])
