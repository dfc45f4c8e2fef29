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
first bound past the nearest found: one or two distances on the road, a ``hypot`` only where
the squared distance does not rule a segment out. A cell's list is one block of memory, so a
robot's projection reads a few cache lines. A point off the grid, or past a full bucket,
compares with every segment; ties go to the lowest index, as numpy's argmin. Every numba
function here inlines only what this file defines (the note on numba's cache in
:mod:`vivae_gym.kernels`).
"""

from __future__ import annotations

import functools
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
#: coarse cells measured at once in the build (bounds its memory: CHUNK × segments distances)
CHUNK = 16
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
            ``starts``, its first segment and its last + 1.
        starts: ``(cells,)`` where each cell's block begins in ``blocks``.
        blocks: per cell: the bound of the first segment a full bucket left out (inf: none
            was), the number of candidates, then each candidate's segment (its index in its
            line) and its bound, a lower bound on the distance to it of the cell's points.
    """

    segments: np.ndarray
    grids: np.ndarray
    sizes: np.ndarray
    starts: np.ndarray
    blocks: np.ndarray

    @functools.cached_property
    def packed(self) -> tuple[np.ndarray, np.ndarray]:
        """The arrays as two, what the kernels take (fewer arguments, a cheaper call): the
        floats (segments, grids, blocks) and the integers (the counts of segments, lines,
        cells and block entries, then sizes and starts), unpacked by :func:`_unpack`."""
        counts = [len(self.segments), len(self.grids), len(self.starts), len(self.blocks)]
        reals = np.concatenate([self.segments.ravel(), self.grids.ravel(), self.blocks])
        ints = np.concatenate([np.array(counts, np.int64), self.sizes.ravel(), self.starts])
        return reals, ints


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


def _buckets(segments: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
    centres = centres.reshape(-1, 2)
    choice = np.empty((len(centres), len(segments)), dtype=bool)
    for lo_row in range(0, len(centres), CHUNK):  # bounded memory for a line of many segments
        gaps = _gaps(centres[lo_row : lo_row + CHUNK], segments)
        nearest = gaps.min(axis=1, keepdims=True)
        choice[lo_row : lo_row + CHUNK] = gaps <= nearest + big * math.sqrt(2) + SLACK
    starts = np.zeros(cols * rows, np.int64)
    blocks = np.zeros(cols * rows * (2 + 2 * BUCKET))
    used = _fill_buckets(segments, choice, lo, cell, cols, rows, starts, blocks)
    return np.array([lo[0], lo[1], cell, cols, rows]), starts, blocks[:used].copy()


@njit(cache=True, nogil=True)
def _fill_buckets(
    segments: np.ndarray,
    choice: np.ndarray,
    lo: np.ndarray,
    cell: float,
    cols: int,
    rows: int,
    starts: np.ndarray,
    blocks: np.ndarray,
) -> int:
    """Each cell's block (:attr:`Tables.blocks`): the segments of its coarse cell's ``choice``
    (a mask per coarse cell, row-major) within the nearest one's distance of the cell's centre
    plus the cell's diagonal, nearest first, at most :data:`BUCKET`. A candidate's bound is its
    distance to the centre less half the diagonal and :data:`SLACK`, below the distance to it
    of any point of the cell, so once a bound passes the nearest distance found no later
    candidate is nearer, nor, when the bucket is full, any segment left out past the cut.
    Returns the entries written."""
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
                    ex, ey, _ = _foot(x, y, segments, chosen[j])
                    gaps[j] = math.hypot(ex, ey)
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
                starts[row * cols + col] = used
                blocks[used] = gaps[BUCKET] - half_diagonal - SLACK if n > BUCKET else math.inf
                blocks[used + 1] = min(n, BUCKET)
                used += 2
                for i in range(min(n, BUCKET)):
                    blocks[used], blocks[used + 1] = kept[i], gaps[i] - half_diagonal - SLACK
                    used += 2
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
    segments, grids, sizes, starts, blocks = [], [], [], [], []
    first = cells = entries = 0
    for line in lines:
        rows, grid, start, block = _built(line)
        segments.append(rows)
        grids.append([grid[0], grid[1], grid[2], line.length, line.length / 2])
        sizes.append([int(grid[3]), int(grid[4]), cells, first, first + len(rows)])
        starts.append(start + entries)
        blocks.append(block)
        first, cells, entries = first + len(rows), cells + len(start), entries + len(block)
    return Tables(
        segments=np.concatenate(segments),
        grids=np.array(grids, dtype=np.float64),
        sizes=np.array(sizes, dtype=np.int64),
        starts=np.concatenate(starts),
        blocks=np.concatenate(blocks),
    )


@njit(cache=True, nogil=True, inline="always")
def _unpack(reals: np.ndarray, ints: np.ndarray) -> tuple[np.ndarray, ...]:
    """Segments, grids, blocks, sizes and starts from :attr:`Tables.packed` (views)."""
    s, n, c, e = ints[0], ints[1], ints[2], ints[3]
    a = SEGMENT_COLUMNS * s
    b = a + 5 * n
    segments, grids = reals[:a].reshape((s, SEGMENT_COLUMNS)), reals[a:b].reshape((n, 5))
    i = 4 + 5 * n
    return segments, grids, reals[b : b + e], ints[4:i].reshape((n, 5)), ints[i : i + c]


@njit(cache=True, nogil=True, inline="always")
def _foot(x: float, y: float, segments: np.ndarray, k: int) -> tuple[float, float, float]:
    """(x, y) less its nearest point on segment ``k``, and where that lies on it (0..1):
    :meth:`CentreLine.project`'s operations, in its order."""
    px, py = x - segments[k, 0], y - segments[k, 1]
    dx, dy = segments[k, 2], segments[k, 3]
    t = (px * dx + py * dy) / segments[k, 4]
    if t < 0.0:  # np.clip(t, 0, 1), NaN kept
        t = 0.0
    elif t > 1.0:
        t = 1.0
    return px - t * dx, py - t * dy, t


#: a squared distance this much above the nearest's is farther for sure (the rounding of a
#: square sum and of ``hypot`` is within 1e-15 of it), so its ``hypot`` is not needed
FARTHER = 1.0 + 1e-12


@njit(cache=True, nogil=True, inline="always")
def _nearer(
    x: float,
    y: float,
    segments: np.ndarray,
    s: int,
    best: float,
    square: float,
    along: float,
    k: int,
) -> tuple[float, float, float, int]:
    """The nearest so far (distance, its square, where on its segment, the segment) with segment
    ``s`` considered: ``hypot`` only where the squared distance does not rule it out, the first
    of equal distances kept."""
    ex, ey, t = _foot(x, y, segments, s)
    q = ex * ex + ey * ey
    if k >= 0 and q > square * FARTHER:
        return best, square, along, k
    gap = math.hypot(ex, ey)
    if k < 0 or gap < best or (gap == best and s < k):
        return gap, q, t, s
    return best, square, along, k


@njit(cache=True, nogil=True, inline="always")
def _project(
    x: float,
    y: float,
    line: int,
    segments: np.ndarray,
    grids: np.ndarray,
    blocks: np.ndarray,
    sizes: np.ndarray,
    starts: np.ndarray,
) -> tuple[float, float]:
    """(x, y)'s arc position on ``line`` (px, in [0, length)) and its distance to it (px), at
    the first of its nearest segments: among its cell's candidates, or all of the line's off
    the grid and past a full bucket. Distances compare as ``np.hypot``'s (the first of equal
    ones kept), a ``hypot`` computed only where the squared distance does not rule it out."""
    ox, oy, cell, length = grids[line, 0], grids[line, 1], grids[line, 2], grids[line, 3]
    cols, rows, first = sizes[line, 0], sizes[line, 1], sizes[line, 3]
    fx, fy = (x - ox) / cell, (y - oy) / cell
    best, square, along, k = math.inf, math.inf, 0.0, -1
    everything = True
    if fx >= 0.0 and fy >= 0.0 and fx < cols and fy < rows:  # False for NaN
        o = starts[sizes[line, 2] + int(fy) * cols + int(fx)]
        for j in range(o + 2, o + 2 + 2 * int(blocks[o + 1]), 2):  # nearest the centre first
            if blocks[j + 1] > best:  # this one and every later one is farther
                break
            s = first + int(blocks[j])
            best, square, along, k = _nearer(x, y, segments, s, best, square, along, k)
        everything = blocks[o] <= best  # a full bucket's left-out segments may be nearer
    if everything:
        for s in range(first, sizes[line, 4]):
            best, square, along, k = _nearer(x, y, segments, s, best, square, along, k)
    return (segments[k, 6] + along * segments[k, 5]) % length, best


@njit(cache=True, nogil=True)
def _place(
    position: np.ndarray,
    robots: np.ndarray,
    choose: bool,
    state: np.ndarray,
    reals: np.ndarray,
    ints: np.ndarray,
) -> None:
    """Put ``robots`` at the arc position of where they are; ``choose``: on their nearest
    line (the first of equally near ones), their progress back to 0. ``state`` holds each
    robot's line, arc position and progress (:class:`Progress`)."""
    segments, grids, blocks, sizes, starts = _unpack(reals, ints)
    for r in robots:
        x, y = position[r, 0], position[r, 1]
        if not choose:
            on = int(state[0, r])
            state[1, r] = _project(x, y, on, segments, grids, blocks, sizes, starts)[0]
            continue
        best = math.inf
        for line in range(grids.shape[0]):
            a, gap = _project(x, y, line, segments, grids, blocks, sizes, starts)
            if line == 0 or gap < best:
                best, state[0, r], state[1, r] = gap, line, a
        state[2, r] = 0.0


@njit(cache=True, nogil=True)
def _advance(position: np.ndarray, state: np.ndarray, reals: np.ndarray, ints: np.ndarray) -> None:
    """Each robot's move along its line since its last arc position, wrapped to under half
    the loop (:meth:`CentreLine.progress`'s operations), added to its progress."""
    segments, grids, blocks, sizes, starts = _unpack(reals, ints)
    for r in range(state.shape[1]):
        on = int(state[0, r])
        a = _project(position[r, 0], position[r, 1], on, segments, grids, blocks, sizes, starts)[0]
        length, half = grids[on, 3], grids[on, 4]
        state[2, r] += (a - state[1, r] + half) % length - half
        state[1, r] = a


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
        self._use(tables(self.lines))
        #: rows of one per robot: its centre line (an index of the scenario's, chosen where
        #: it was placed), its arc position there at its last step (px), its net progress (px)
        self.state = np.zeros((3, num_envs))

    @property
    def line(self) -> np.ndarray:
        """Each robot's centre line (an index of the scenario's)."""
        return self.state[0].astype(np.int64)

    @property
    def arc(self) -> np.ndarray:
        """Each robot's arc position on its line at its last step, px (a view)."""
        return self.state[1]

    @property
    def total(self) -> np.ndarray:
        """Each robot's net progress since it was placed, px (a view)."""
        return self.state[2]

    def _use(self, built: Tables) -> None:
        self.tables = built
        self._reals, self._ints = built.packed  # bound once: a step's call is the cheaper

    def __getstate__(self) -> dict[str, object]:
        """The robots' numbers and the lines; the tables are rebuilt (or found built)."""
        state = self.__dict__.copy()
        for derived in ("tables", "_reals", "_ints"):
            del state[derived]
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self._use(tables(self.lines))

    def start(self, position: np.ndarray, robots: np.ndarray) -> None:
        """``robots`` were just placed at ``position`` (local px, ``(bodies, 2)``): each takes
        its nearest centre line, from 0."""
        _place(
            position, np.asarray(robots, dtype=np.int64), True, self.state, self._reals, self._ints
        )

    def move(self, position: np.ndarray, robots: np.ndarray) -> None:
        """``robots`` were put elsewhere by hand (a teleport): they go on from there, the jump
        not counted."""
        _place(
            position, np.asarray(robots, dtype=np.int64), False, self.state, self._reals, self._ints
        )

    def advance(self, position: np.ndarray) -> None:
        """Add every robot's move along its line since the last step (``position``: the
        local positions after physics, robots first)."""
        _advance(position, self.state, self._reals, self._ints)
