"""Progress along the road: each robot's net distance along its scenario's centre line.

Why: average speed, the paper's fitness, pays for speed anywhere, so evolution finds one fast
route rather than a controller that drives the road. Progress pays only for distance along a
road loop's centre line (:class:`vivae_gym.scenario.CentreLine`, whose docstring defines it):
a route that leaves the road, circles or drives backwards does not score.

The definition is :meth:`CentreLine.progress`: nearest-point projection, each move wrapped to
under half the loop, summed. Here it runs step by step over a batch: each robot keeps its
centre line (the scenario's nearest to where it was placed), its last arc position and its sum,
and one compiled call a step projects the positions after physics. It computes the same IEEE
operations in the same order as :meth:`CentreLine.project` on the same numbers
(:attr:`CentreLine.segments`), so an episode's sum is the bits of ``CentreLine.progress`` on
the episode's positions (``tests/vivae_gym/test_progress.py``).

Cost: the nearest point is the nearest over all segments, and a loop of hundreds of segments
projected for hundreds of robots would cost more than the step. So each centre line gets a grid
of buckets, built once a process: a cell lists the segments that can hold the nearest point of
a point in it (those within the nearest's distance of the cell's centre plus its diagonal),
nearest the centre first, each with a lower bound on its distance, so the search stops at the
first bound past the nearest found: one or two distances on the road. A point off the grid, or
past a full bucket, compares with every segment; ties go to the lowest index, as numpy's
argmin. Every numba function here inlines only what this file defines (the note on numba's
cache in :mod:`vivae_gym.kernels`).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from .scenario import CentreLine

#: cells along the longer side of a centre line's grid of buckets
GRID_CELLS = 128
#: fine cells along a side of a coarse cell (the build's first pass)
COARSE = 8
#: the grid reaches this share of the line's larger extent beyond its bounding box
MARGIN = 0.5
#: a bucket's most candidates (a point past them compares with every segment)
BUCKET = 16
#: px added to the bucket bound, far above the rounding of any distance compared
SLACK = 1e-6
#: columns of :attr:`Tables.segments`: start x, y, vector x, y, squared length, length, arc of
#: the start
SEGMENT_COLUMNS = 7


@dataclass(frozen=True, eq=False)
class Tables:
    """A scenario's centre lines as the kernels read them (the lines' rows concatenated).

    Attributes:
        segments: ``(S, 7)`` per segment (:data:`SEGMENT_COLUMNS`).
        grids: ``(L, 5)`` per line: its grid's origin x, y (px), cell size (px), its loop's
            length (px) and half of it.
        sizes: ``(L, 5)`` per line: its grid's columns and rows, its first cell in
            ``buckets``, its first segment and its last + 1.
        buckets: ``(cells, 2)`` each cell's first entry in ``candidates`` and their number.
        cut: ``(cells,)`` the bound of the first candidate a full bucket left out (inf: none).
        candidates: the cells' segments (indices into ``segments``), nearest the centre first.
        bounds: each candidate's lower bound on the distance to it of a point of its cell.
    """

    segments: np.ndarray
    grids: np.ndarray
    sizes: np.ndarray
    buckets: np.ndarray
    cut: np.ndarray
    candidates: np.ndarray
    bounds: np.ndarray

    def arguments(self) -> tuple[np.ndarray, ...]:
        """The arrays, in the kernels' order of arguments."""
        return (
            self.segments,
            self.grids,
            self.sizes,
            self.buckets,
            self.cut,
            self.candidates,
            self.bounds,
        )


def _segment_rows(line: CentreLine) -> np.ndarray:
    """A line's rows of :attr:`Tables.segments`: the numbers its ``project`` computes with."""
    starts, vectors, lengths, arcs = line.segments
    rows = np.empty((len(starts), SEGMENT_COLUMNS))
    rows[:, 0:2], rows[:, 2:4] = starts, vectors
    rows[:, 4], rows[:, 5], rows[:, 6] = lengths**2, lengths, arcs  # lengths**2 as project's
    return rows


def _gaps(xy: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """``(M, S)`` distances of ``xy`` (``(M, 2)``) to each segment (building the buckets
    only: their bound has :data:`SLACK` for the rounding)."""
    part = xy[:, None, :] - segments[None, :, 0:2]
    d = segments[None, :, 2:4]
    t = np.clip((part * d).sum(axis=2) / segments[None, :, 4], 0.0, 1.0)
    return np.hypot(*(part - t[..., None] * d).transpose(2, 0, 1))


def _buckets(segments: np.ndarray) -> tuple[np.ndarray, ...]:
    """One line's grid (origin x, y, cell size, columns, rows) and its buckets
    (:func:`_fill_buckets`): coarse cells of :data:`COARSE` × :data:`COARSE` cells choose
    among all segments first (numpy), their cells among the coarse cell's choice."""
    lo, hi = segments[:, 0:2].min(axis=0), segments[:, 0:2].max(axis=0)
    reach = MARGIN * float((hi - lo).max())
    lo, hi = lo - reach, hi + reach
    cell = float((hi - lo).max()) / GRID_CELLS
    cols, rows = (np.ceil((hi - lo) / cell).astype(np.int64) + 1).tolist()
    big = cell * COARSE
    ccols, crows = -(-cols // COARSE), -(-rows // COARSE)
    centres = lo + (np.stack(np.meshgrid(np.arange(ccols), np.arange(crows)), -1) + 0.5) * big
    gaps = _gaps(centres.reshape(-1, 2), segments)
    choice = gaps <= gaps.min(axis=1, keepdims=True) + big * math.sqrt(2) + SLACK
    buckets, cut = np.zeros((cols * rows, 2), np.int64), np.zeros(cols * rows)
    candidates = np.zeros(cols * rows * BUCKET, np.int64)
    bounds = np.zeros(cols * rows * BUCKET)
    used = _fill_buckets(segments, choice, lo, cell, cols, rows, buckets, cut, candidates, bounds)
    grid = np.array([lo[0], lo[1], cell, cols, rows])
    return grid, buckets, cut, candidates[:used].copy(), bounds[:used].copy()


@njit(cache=True, nogil=True)
def _fill_buckets(
    segments: np.ndarray,
    choice: np.ndarray,
    lo: np.ndarray,
    cell: float,
    cols: int,
    rows: int,
    buckets: np.ndarray,
    cut: np.ndarray,
    candidates: np.ndarray,
    bounds: np.ndarray,
) -> int:
    """Each cell's bucket: the segments of its coarse cell's ``choice`` (a mask per coarse
    cell, row-major) within the nearest one's distance of the cell's centre plus the cell's
    diagonal, nearest first, at most :data:`BUCKET` (``buckets``: where they start, how
    many). A candidate's bound is its distance to the centre less half the diagonal and
    :data:`SLACK`, below the distance to it of any point of the cell, so once a bound passes
    the nearest distance found no later candidate is nearer; ``cut`` is the bound of the
    first left out (inf: none was), past which every segment is. Returns the entries written."""
    half_diagonal = cell * math.sqrt(2.0) / 2.0
    ccols = (cols + COARSE - 1) // COARSE
    gaps, kept = np.empty(segments.shape[0]), np.empty(segments.shape[0], np.int64)
    used = 0
    for coarse in range(choice.shape[0]):
        chosen = np.flatnonzero(choice[coarse])
        cy, cx = divmod(coarse, ccols)
        for row in range(cy * COARSE, min(rows, (cy + 1) * COARSE)):
            for col in range(cx * COARSE, min(cols, (cx + 1) * COARSE)):
                x, y = lo[0] + (col + 0.5) * cell, lo[1] + (row + 0.5) * cell
                nearest = math.inf
                for j in range(chosen.shape[0]):
                    gaps[j] = _gap(x, y, segments, chosen[j])[0]
                    nearest = min(nearest, gaps[j])
                n = 0
                for j in range(chosen.shape[0]):
                    if gaps[j] <= nearest + 2.0 * half_diagonal + SLACK:
                        kept[n], gaps[n] = chosen[j], gaps[j]
                        n += 1
                for i in range(min(n, BUCKET + 1)):  # selection sort of the nearest
                    m = i
                    for j in range(i + 1, n):
                        if gaps[j] < gaps[m]:
                            m = j
                    gaps[i], gaps[m] = gaps[m], gaps[i]
                    kept[i], kept[m] = kept[m], kept[i]
                c = row * cols + col
                buckets[c, 0], buckets[c, 1] = used, min(n, BUCKET)
                cut[c] = gaps[BUCKET] - half_diagonal - SLACK if n > BUCKET else math.inf
                for i in range(min(n, BUCKET)):
                    candidates[used] = kept[i]
                    bounds[used] = gaps[i] - half_diagonal - SLACK
                    used += 1
    return used


#: the rows and buckets of each centre line built (by its points' bytes), a few kept: a
#: scenario's lines are shared by its envs, and a copied env's lines are equal ones
_BUILT: dict[bytes, tuple[np.ndarray, ...]] = {}
KEEP_BUILT = 16


def _built(line: CentreLine) -> tuple[np.ndarray, ...]:
    """``line``'s rows (:func:`_segment_rows`), grid and buckets (:func:`_buckets`)."""
    key = hashlib.sha256(line.points.tobytes()).digest()
    if key not in _BUILT:
        if len(_BUILT) >= KEEP_BUILT:
            del _BUILT[next(iter(_BUILT))]
        rows = _segment_rows(line)
        _BUILT[key] = (rows, *_buckets(rows))
    return _BUILT[key]


def tables(lines: Sequence[CentreLine]) -> Tables:
    """The kernels' :class:`Tables` of ``lines``."""
    parts: dict[str, list[np.ndarray]] = {
        "segments": [],
        "sizes": [],
        "buckets": [],
        "cut": [],
        "candidates": [],
        "bounds": [],
    }
    grids = []
    segments = cells = entries = 0
    for line in lines:
        rows, grid, buckets, cut, candidates, bounds = _built(line)
        grids.append([grid[0], grid[1], grid[2], line.length, line.length / 2])
        shape = [int(grid[3]), int(grid[4]), cells, segments, segments + len(rows)]
        parts["sizes"].append(np.array(shape, dtype=np.int64))
        parts["segments"].append(rows)
        parts["buckets"].append(buckets + [entries, 0])
        parts["cut"].append(cut)
        parts["candidates"].append(candidates + segments)
        parts["bounds"].append(bounds)
        segments, cells, entries = segments + len(rows), cells + len(cut), entries + len(bounds)
    joined = {key: np.concatenate(arrays) for key, arrays in parts.items() if key != "sizes"}
    return Tables(grids=np.array(grids, dtype=np.float64), sizes=np.stack(parts["sizes"]), **joined)


@njit(cache=True, nogil=True)
def _gap(x: float, y: float, segments: np.ndarray, k: int) -> tuple[float, float]:
    """Distance of (x, y) to segment ``k`` and where its nearest point lies on it (0..1):
    :meth:`CentreLine.project`'s operations, in its order."""
    px, py = x - segments[k, 0], y - segments[k, 1]
    dx, dy = segments[k, 2], segments[k, 3]
    t = (px * dx + py * dy) / segments[k, 4]
    if t < 0.0:  # np.clip(t, 0, 1), NaN kept
        t = 0.0
    elif t > 1.0:
        t = 1.0
    return math.hypot(px - t * dx, py - t * dy), t


@njit(cache=True, nogil=True)
def _project(
    x: float,
    y: float,
    line: int,
    segments: np.ndarray,
    grids: np.ndarray,
    sizes: np.ndarray,
    buckets: np.ndarray,
    cut: np.ndarray,
    candidates: np.ndarray,
    bounds: np.ndarray,
) -> tuple[float, float]:
    """(x, y)'s arc position on ``line`` (px, in [0, length)) and its distance to it (px), at
    the first of its nearest segments: among its cell's candidates, or all of the line's off
    the grid and past a full bucket."""
    ox, oy, cell, length = grids[line, 0], grids[line, 1], grids[line, 2], grids[line, 3]
    cols, rows = sizes[line, 0], sizes[line, 1]
    fx, fy = (x - ox) / cell, (y - oy) / cell
    best, along, k = math.inf, 0.0, -1
    everything = True
    if fx >= 0.0 and fy >= 0.0 and fx < cols and fy < rows:  # False for NaN
        c = sizes[line, 2] + int(fy) * cols + int(fx)
        for j in range(buckets[c, 0], buckets[c, 0] + buckets[c, 1]):
            if bounds[j] > best:  # this one and every later one is farther
                break
            s = candidates[j]
            gap, t = _gap(x, y, segments, s)
            if k < 0 or gap < best or (gap == best and s < k):
                best, along, k = gap, t, s
        everything = cut[c] <= best
    if everything:
        for s in range(sizes[line, 3], sizes[line, 4]):
            gap, t = _gap(x, y, segments, s)
            if k < 0 or gap < best or (gap == best and s < k):
                best, along, k = gap, t, s
    return (segments[k, 6] + along * segments[k, 5]) % length, best


@njit(cache=True, nogil=True)
def _place(
    position: np.ndarray,
    robots: np.ndarray,
    choose: bool,
    line: np.ndarray,
    arc: np.ndarray,
    total: np.ndarray,
    segments: np.ndarray,
    grids: np.ndarray,
    sizes: np.ndarray,
    buckets: np.ndarray,
    cut: np.ndarray,
    candidates: np.ndarray,
    bounds: np.ndarray,
) -> None:
    """Put ``robots`` at the arc position of where they are; ``choose``: on their nearest
    line (the first of equally near ones), their progress back to 0."""
    tables = (segments, grids, sizes, buckets, cut, candidates, bounds)
    for r in robots:
        x, y = position[r, 0], position[r, 1]
        if not choose:
            arc[r] = _project(x, y, line[r], *tables)[0]
            continue
        best = math.inf
        for candidate in range(grids.shape[0]):
            a, gap = _project(x, y, candidate, *tables)
            if candidate == 0 or gap < best:
                best, line[r], arc[r] = gap, candidate, a
        total[r] = 0.0


@njit(cache=True, nogil=True)
def _advance(
    position: np.ndarray,
    line: np.ndarray,
    arc: np.ndarray,
    total: np.ndarray,
    segments: np.ndarray,
    grids: np.ndarray,
    sizes: np.ndarray,
    buckets: np.ndarray,
    cut: np.ndarray,
    candidates: np.ndarray,
    bounds: np.ndarray,
) -> None:
    """Each robot's move along its line since its last arc position, wrapped to under half
    the loop (:meth:`CentreLine.progress`'s operations), added to ``total``."""
    tables = (segments, grids, sizes, buckets, cut, candidates, bounds)
    for r in range(line.shape[0]):
        on = line[r]
        a = _project(position[r, 0], position[r, 1], on, *tables)[0]
        length, half = grids[on, 3], grids[on, 4]
        total[r] += (a - arc[r] + half) % length - half
        arc[r] = a


class Progress:
    """Each robot's net progress (px) along its centre line, stepped with the batch.

    Args:
        lines: the scenario's centre lines (at least one).
        num_envs: robots in the batch.
    """

    def __init__(self, lines: Sequence[CentreLine], num_envs: int) -> None:
        if not lines:
            raise ValueError("progress needs a centre line")
        self.lines = tuple(lines)
        self.tables = tables(self.lines)
        #: each robot's centre line (an index of the scenario's), chosen where it was placed
        self.line = np.zeros(num_envs, dtype=np.int64)
        #: each robot's arc position on its line at its last step, px
        self.arc = np.zeros(num_envs)
        #: each robot's net progress since it was placed, px
        self.total = np.zeros(num_envs)

    def __getstate__(self) -> dict[str, object]:
        """The robots' numbers and the lines; the tables are rebuilt (or found built)."""
        state = self.__dict__.copy()
        del state["tables"]
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self.tables = tables(self.lines)

    def start(self, position: np.ndarray, robots: np.ndarray) -> None:
        """``robots`` were just placed at ``position`` (local px, ``(bodies, 2)``): each takes
        its nearest centre line, from 0."""
        robots = np.asarray(robots, dtype=np.int64)
        _place(position, robots, True, self.line, self.arc, self.total, *self.tables.arguments())

    def move(self, position: np.ndarray, robots: np.ndarray) -> None:
        """``robots`` were put elsewhere by hand (a teleport): they go on from there, the jump
        not counted."""
        robots = np.asarray(robots, dtype=np.int64)
        _place(position, robots, False, self.line, self.arc, self.total, *self.tables.arguments())

    def advance(self, position: np.ndarray) -> None:
        """Add every robot's move along its line since the last step (``position``: the
        local positions after physics, robots first)."""
        _advance(position, self.line, self.arc, self.total, *self.tables.arguments())
