"""The argument checks the three faces share: the single env, the vector env, the parallel env.

One function per thing checked, so ``ViVAEEnv``, ``ViVAEVectorEnv`` and ``ViVAEParallelEnv``
accept and refuse the same values with the same one-line message: TypeError for a value of the
wrong type, ValueError for a value of the right type out of range, and Gymnasium's own
``gymnasium.error.Error`` (with its wording) for a seed Gymnasium refuses (see
:class:`SeedError`).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import error

from .scenario.data import Pose

#: The most robots one physics space (one arena) may hold: a shared arena's ``num_envs``, a
#: team's ``team_size``, a scenario's robots in the parallel env. Chipmunk's cost grows with the
#: square of the robots that touch: 500 robots stacked on one start pose (what a shared arena
#: with a fixed start does) step in 0.36 s and 0.3 GB, 1000 in 2 s, 2000 in 23 s and 1.2 GB;
#: 5000 crash chipmunk (a segfault). See docs/environment.md, "Accepted values and limits".
MAX_ROBOTS_PER_ARENA = 500
#: Overlap smaller than this (px) counts as touching, not overlapping (robots drawn edge to edge).
OVERLAP_TOLERANCE = 1e-6


class SeedError(error.Error, TypeError):
    """A seed of the wrong type: ``gymnasium.error.Error`` (what Gymnasium's ``np_random``
    raises, in its words), and a TypeError."""


class NegativeSeedError(error.Error, ValueError):
    """A negative seed: ``gymnasium.error.Error`` in Gymnasium's words, and a ValueError."""


def check_flag(value: Any, name: str) -> bool:
    """``value`` if it is a real boolean (``bool`` or ``numpy.bool_``), else a TypeError: a
    string such as ``"no"`` is true in Python, which is never what was meant."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise TypeError(f"{name} must be True or False, got {value!r}")


def check_count(value: Any, name: str) -> int:
    """A positive integer (``int`` or a numpy integer, not a bool) as an ``int``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be a positive integer, got {value!r}")
    if value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return operator.index(value)


def check_render_mode(render_mode: Any, modes: Sequence[str]) -> str | None:
    """``render_mode`` if it is None or one of ``modes``."""
    if render_mode is not None and (not isinstance(render_mode, str) or render_mode not in modes):
        raise ValueError(f"render_mode must be one of {list(modes)} or None, got {render_mode!r}")
    return render_mode


def check_team(team_size: Any, robots: int) -> int:
    """The vector env's ``team_size`` as an ``int``: a positive integer, or ``"all"`` for every
    one of the scenario's ``robots``."""
    if isinstance(team_size, str):
        if team_size != "all":
            raise ValueError(f"team_size must be a positive integer or 'all', got {team_size!r}")
        return robots
    if not isinstance(team_size, (int, np.integer)) or isinstance(team_size, (bool, np.bool_)):
        raise TypeError(f"team_size must be a positive integer or 'all', got {team_size!r}")
    if team_size < 1:
        raise ValueError(f"team_size must be a positive integer, got {team_size!r}")
    return int(team_size)


def check_robots_per_arena(robots: int, what: str) -> None:
    """Refuse an arena of more than :data:`MAX_ROBOTS_PER_ARENA` robots, up front."""
    if robots > MAX_ROBOTS_PER_ARENA:
        raise ValueError(
            f"{what} puts {robots} robots in one arena; at most {MAX_ROBOTS_PER_ARENA} fit in one "
            "physics space (contacts between robots grow with the square of their number)"
        )


# ------------------------------------------------------------------------------------ actions
def _expected(shape: tuple[int, int]) -> str:
    """What an action must be, for messages (built only when one is refused)."""
    return f"shape {shape[1:] if shape[0] == 1 else shape} (left, right wheel in [-1, 1], float32)"


def _described(array: np.ndarray) -> str:
    return f"{array.dtype} array of shape {array.shape}"


def check_action(action: Any, shape: tuple[int, int], name: str = "action") -> np.ndarray:
    """Actions as a float array of ``shape == (N, 2)``, or a clear error naming ``name``.

    Accepted: anything ``numpy.asarray`` makes a real-number array of that shape (a list, a
    float32/float64/integer/bool array; for ``N == 1`` also shape ``(2,)``).
    Refused with a TypeError: None and non-numeric dtypes (complex, strings, objects); with a
    ValueError: another shape. Clipping to [-1, 1] and refusing non-finite values happen in the
    step kernel (:func:`vivae_gym.kernels.drive`), which reads every action anyway; the faces
    turn its refusal into a message naming the env with :func:`raise_if_not_finite`.
    """
    if action is None:
        raise TypeError(f"{name} must be numbers of {_expected(shape)}, got None")
    try:
        array = np.asarray(action)
    except (TypeError, ValueError):  # ragged nesting, objects numpy cannot hold
        raise ValueError(
            f"{name} must be numbers of {_expected(shape)}, got {action!r:.80}"
        ) from None
    if array.dtype != np.float32 and array.dtype != np.float64:
        if array.dtype.kind not in "biuf":
            raise TypeError(
                f"{name} must be real numbers of {_expected(shape)}, got {_described(array)}"
            )
        array = array.astype(np.float64)
    if array.shape != shape:
        if array.shape == (2,) and shape == (1, 2):
            array = array.reshape(shape)
        else:
            raise ValueError(f"{name} must have {_expected(shape)}, got {_described(array)}")
    return array


def raise_if_not_finite(actions: np.ndarray, names: Sequence[str] | None = None) -> None:
    """After the step kernel refused ``actions`` (N, 2): a ValueError naming the first env (or
    agent, ``names``) whose action is NaN or infinite. Returns if every action is finite (the
    refusal was something else, which the caller re-raises)."""
    bad = np.flatnonzero(~np.isfinite(actions).all(axis=1))
    if not len(bad):
        return
    i = int(bad[0])
    if len(actions) == 1:
        raise ValueError(f"action must be finite, got {actions[0].tolist()!r}") from None
    who = f"of {names[i]}" if names is not None else f"of env {i}"
    more = f" ({len(bad) - 1} more not finite)" if len(bad) > 1 else ""
    raise ValueError(f"action must be finite: the action {who} is {actions[i].tolist()!r}{more}")


# ------------------------------------------------------------------------------ reset, seeds
def check_seed(seed: Any) -> int | None:
    """A seed as Gymnasium's ``np_random`` takes it: None or an integer >= 0.

    As Gymnasium, a ``bool`` is an integer (``True`` seeds 1); unlike it, a numpy integer is
    taken too. Refused with :class:`SeedError` (``gymnasium.error.Error``), in Gymnasium's words.
    """
    if seed is None:
        return None
    if not isinstance(seed, (int, np.integer)):
        raise SeedError(f"Seed must be a python integer, actual type: {type(seed)}")
    if seed < 0:
        raise NegativeSeedError(f"Seed must be greater or equal to zero, actual value: {seed}")
    return int(seed)


def check_seeds(seed: Any, count: int) -> list[int | None]:
    """The vector env's ``seed``: None, an integer ``s`` (``s, s + 1, ...``) or a sequence of
    ``count`` integers or Nones (a list, tuple or integer array)."""
    if seed is None or isinstance(seed, (int, np.integer)):
        first = check_seed(seed)
        return [None if first is None else first + i for i in range(count)]
    if isinstance(seed, np.ndarray) and seed.ndim == 1:
        seed = seed.tolist()  # numpy integers to ints; anything else is refused one by one
    if not isinstance(seed, (list, tuple)):
        raise SeedError(
            f"Seed must be a python integer, a list of them or None, actual type: {type(seed)}"
        )
    return [check_seed(s) for s in seed]


def check_reset_options(options: Any, allowed: Sequence[str] | None) -> dict[str, Any]:
    """``options`` of ``reset``: None or a dict whose keys are among ``allowed`` (any keys if
    ``allowed`` is None: PettingZoo's API test resets a parallel env with an unknown one)."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise TypeError(f"reset options must be a dict or None, got {options!r:.80}")
    if allowed is None:
        return options
    unknown = sorted(map(repr, set(options) - set(allowed)))
    if unknown:
        takes = f"it takes {list(allowed)}" if allowed else "it takes none"
        raise ValueError(f"unknown reset option(s) {', '.join(unknown)}; {takes}")
    return options


def check_reset_mask(mask: Any, num_envs: int) -> np.ndarray:
    """``options["reset_mask"]``: booleans of shape ``(num_envs,)``, at least one True.

    A numpy bool array (Gymnasium's type) or a list of ``True``/``False``; a truthy stand-in
    (strings, numbers) is refused instead of being taken as True.
    """
    expected = f"reset_mask must be a boolean array of shape ({num_envs},)"
    if isinstance(mask, np.ndarray):
        array = mask
    elif isinstance(mask, (list, tuple)) and all(isinstance(m, (bool, np.bool_)) for m in mask):
        array = np.array(mask, dtype=bool)
    else:
        raise TypeError(f"{expected}, got {mask!r:.80}")
    if array.dtype != np.bool_:
        raise TypeError(f"{expected}, got dtype {array.dtype}")
    if array.shape != (num_envs,):
        raise ValueError(f"{expected}, got shape {array.shape}")
    if not array.any():
        raise ValueError(f"{expected} with at least one True value, got no True value")
    return array


# -------------------------------------------------------------------------------- start poses
def _squares_overlap(a: Pose, b: Pose, size: float) -> bool:
    """Whether two robots (squares of side ``size`` at these poses) overlap (separating axes)."""
    d = np.array([b.x - a.x, b.y - a.y])
    half = size / 2
    frames = []
    for pose in (a, b):
        c, s = math.cos(pose.heading), math.sin(pose.heading)
        frames.append(np.array([(c, s), (-s, c)]))
    for axis in (*frames[0], *frames[1]):
        reach = half * (np.abs(frames[0] @ axis).sum() + np.abs(frames[1] @ axis).sum())
        if abs(d @ axis) >= reach - OVERLAP_TOLERANCE:
            return False
    return True


def overlapping_start_poses(
    poses: Sequence[Pose], size: float, team_size: int, start: int | str | tuple[int, ...]
) -> tuple[int, int] | None:
    """Two start poses, robots of one team, whose robots would overlap at the start, or None.

    A team of ``team_size`` takes the consecutive poses ``start, start + 1, ...`` (cyclically);
    with ``start="random"`` any such run may be drawn. Poses that never share an arena may
    overlap (they are alternatives, as every pose is for the single env). Work: the pairs that
    can share an arena, ``m (m - 1) / 2`` for ``m = min(team_size, len(poses))`` members, or
    ``len(poses) (team_size - 1)`` for a random start, in numpy; milliseconds for 500 robots.
    """
    count = len(poses)
    # A list of start poses takes no teams (the simulation refuses it, naming the list).
    if team_size < 2 or count < 2 or isinstance(start, tuple):
        return None
    xy = np.array([(p.x, p.y) for p in poses], dtype=float)
    reach = size * math.sqrt(2)  # centres farther apart than this never overlap

    def first(mine: np.ndarray, others: np.ndarray) -> tuple[int, int] | None:
        """The first pair (mine[k], others[k]) that overlaps."""
        distance = np.hypot(*(xy[others] - xy[mine]).T)
        for k in np.flatnonzero(distance < reach).tolist():
            i, j = int(mine[k]), int(others[k])
            if distance[k] < size or _squares_overlap(poses[i], poses[j], size):
                return min(i, j), max(i, j)
        return None

    if start == "random" and team_size < count:  # pose i shares a run with i + 1 .. i + k - 1
        index = np.arange(count)
        for offset in range(1, team_size):
            found = first(index, (index + offset) % count)
            if found:
                return found
        return None
    if team_size >= count:  # every pose is in the arena
        members = np.arange(count)
    else:  # one fixed run of members: every pair of them shares the arena
        members = (int(start) + np.arange(team_size)) % count
    for a in range(len(members) - 1):
        rest = members[a + 1 :]
        found = first(np.full(len(rest), members[a]), rest)
        if found:
            return found
    return None


def check_start_poses(
    poses: Sequence[Pose],
    size: float,
    team_size: int,
    start: int | str | tuple[int, ...],
    where: str,
) -> None:
    """Refuse a team whose robots overlap at their start poses (a broken multi-robot scenario:
    chipmunk would push every overlapping pair apart at once, and a pile of robots costs the
    square of its size per step)."""
    pair = overlapping_start_poses(poses, size, team_size, start)
    if pair is not None:
        i, j = pair
        raise ValueError(
            f"{where}: start poses {i} ({poses[i].x:g}, {poses[i].y:g}) and {j} "
            f"({poses[j].x:g}, {poses[j].y:g}) put two robots of {size:g}x{size:g} px of one "
            "arena on top of each other; move them apart in the scenario"
        )
