"""What an env may tell the trainers beyond Gymnasium's API, read here and nowhere else.

Any Gymnasium env trains as it is (a generic substrate on its flat observation, fitness the
episode's return). An env that wants more says so with these optional attributes of its
unwrapped single env (and, for the info switches, of its native vector env); ViVAE's envs have
them all, and another env that sets them gets the same treatment:

=======================  ======================================================================
``sensor_polar``         array ``(distances, angles, 2)``: each observation cell's polar position
                         (radius px, angle rad) → the paper's polar substrate, when it places
                         every entry of the flat observation (row-major)
``observation_grid``     ``(rows, columns)`` of a flat observation → the generic substrate lays
                         its inputs out as that grid
``team_size``            agents of its scenario, each driven by its own copy of a controller
                         (``env.robots=all``), with a native vector env taking ``team_size=k``
                         (or ``scenario.robots``, a sequence of start poses)
``copy_nbytes``          bytes one copy of the env holds, for the memory check before a run
``default_fitness``      the fitness measure when ``env.fitness`` is not given: ``return``,
                         ``mean_reward`` or an info key (ViVAE: ``average_speed``)
``measures``             the fitness measures reported beside the fitness when ``env.measures``
                         is not given (ViVAE: ``average_speed`` and ``progress``)
``descriptors``          ``{info key: (low, high)}``: the behaviour descriptors it reports in its
                         info (read at an episode's end) and their ranges, that a run may
                         collect with ``env.descriptors`` (ViVAE: ``tile_x``, ``tile_y``,
                         ``road_share``, ``progress``; :mod:`hyper_trainers.core.descriptors`)
``action_names``         the actions' names, for pictures of the network (ViVAE: the wheels)
``absent_info``          ``{info key: why it is not reported}``: keys the env reports elsewhere
                         but not as built (ViVAE: ``progress`` on a scenario without a centre
                         line), so that a fitness asking for one fails naming the cause
``scenario``             something :mod:`vivae_gym.rendering` can draw a trajectory on
vector ``select_info``   ``select_info(keys)`` / ``current_info(keys)`` on the native vector
and ``current_info``     env: it may skip building the info entries nobody reads (fast info)
class ``blueprint``      ``blueprint(**kwargs)``, a classmethod of the env's class (its entry
                         point): an object with the spaces and the traits above, known without
                         building the env, that the memory check runs on first
                         (:func:`hyper_trainers.core.envs.env_blueprint`)
=======================  ======================================================================

``descriptors`` alone may also be set by a wrapper (the outermost that has it wins): a wrapper
that adds its descriptors to a Gymnasium env's info declares them itself
(``examples/cartpole_descriptors.py``).

A bare env id that Gymnasium does not know (``ViVAE-Road-v0`` before ``import vivae_gym``) is
looked up among the env families that installed packages declare, as entry points of the group
``hyper_trainers.envs`` (name: the ids' prefix, value: the module that registers them); see
:func:`family_module`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any

import numpy as np

#: the entry-point group of env families: name = id prefix, value = the module registering them
ENV_FAMILIES = "hyper_trainers.envs"
#: the fitness measures every env has (the others are info keys)
GENERIC_FITNESS = "return"


@dataclass(frozen=True)
class EnvTraits:
    """An env's answers to the attributes above (None, 0 or the generic default where it has
    none); built by :func:`env_traits`.

    Attributes:
        sensor_polar: each observation cell's polar position, ``(distances, angles, 2)``.
        observation_grid: the flat observation's ``(rows, columns)``.
        team_size: agents in a team of its scenario (None: the env has no teams).
        copy_nbytes: bytes one env copy holds (0: unknown, counted as nothing).
        default_fitness: the fitness measure when none is configured.
        measures: the measures reported beside it when none are configured.
        descriptors: the behaviour descriptors it reports, each with its (low, high) range.
        action_names: the actions' names, for pictures.
        scenario: what a trajectory picture is drawn on (None: no pictures).
        absent_info: info keys the env does not report as built, each with why.
    """

    sensor_polar: np.ndarray | None = None
    observation_grid: tuple[int, ...] | None = None
    team_size: int | None = None
    copy_nbytes: int = 0
    default_fitness: str = GENERIC_FITNESS
    measures: tuple[str, ...] = ()
    descriptors: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    action_names: tuple[str, ...] | None = None
    scenario: Any = None
    absent_info: Mapping[str, str] = field(default_factory=dict)


def _positive_int(value: Any) -> int | None:
    ok = isinstance(value, (int, np.integer)) and not isinstance(value, bool) and value > 0
    return int(value) if ok else None


def _grid(value: Any) -> tuple[int, ...] | None:
    """A sequence of integers as a tuple (the adapter checks that it fits the observation)."""
    if not isinstance(value, Sequence) or isinstance(value, str):
        return None
    if not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in value):
        return None
    return tuple(int(v) for v in value)


def _real(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def _descriptors(value: Any) -> dict[str, tuple[float, float]]:
    """The ``{name: (low, high)}`` entries of the right types (whether a range is valid is
    the run's check, :func:`hyper_trainers.core.descriptors.resolve_descriptors`)."""
    if not isinstance(value, Mapping):
        return {}
    return {
        name: (float(bounds[0]), float(bounds[1]))
        for name, bounds in value.items()
        if isinstance(name, str)
        and name
        and isinstance(bounds, Sequence)
        and len(bounds) == 2
        and all(map(_real, bounds))
    }


#: the most wrappers looked through for a wrapper's trait (a guard against a cycle)
MAX_WRAPPERS = 64


def _outermost(env: Any, name: str) -> Any:
    """Attribute ``name`` of the outermost of ``env``'s wrappers (and finally the env) that
    has it, None if none has."""
    layer = env
    for _ in range(MAX_WRAPPERS):
        value = getattr(layer, name, None)
        if value is not None:
            return value
        layer = getattr(layer, "env", None)
        if layer is None:
            break
    return getattr(env.unwrapped, name, None)


def _team_size(unwrapped: Any) -> int | None:
    size = getattr(unwrapped, "team_size", None)
    if size is None:
        size = len(getattr(getattr(unwrapped, "scenario", None), "robots", ()))
    return _positive_int(size)


def env_traits(env: Any) -> EnvTraits:
    """What ``env`` (a single env, wrapped or not) says of itself; a value of the wrong type
    counts as not said."""
    unwrapped = env.unwrapped
    polar = getattr(unwrapped, "sensor_polar", None)
    if polar is not None:
        try:
            polar = np.asarray(polar, dtype=float)
        except (TypeError, ValueError):
            polar = None
        if polar is not None and (polar.ndim < 2 or polar.shape[-1] != 2 or polar.size == 0):
            polar = None
    fitness = getattr(unwrapped, "default_fitness", GENERIC_FITNESS)
    names = getattr(unwrapped, "action_names", None)
    measures = getattr(unwrapped, "measures", ())
    if not isinstance(measures, Sequence) or isinstance(measures, str):
        measures = ()
    absent = getattr(unwrapped, "absent_info", None)
    if not isinstance(absent, Mapping):
        absent = {}
    return EnvTraits(
        sensor_polar=polar,
        observation_grid=_grid(getattr(unwrapped, "observation_grid", None)),
        team_size=_team_size(unwrapped),
        copy_nbytes=_positive_int(getattr(unwrapped, "copy_nbytes", 0)) or 0,
        default_fitness=fitness if isinstance(fitness, str) and fitness else GENERIC_FITNESS,
        measures=tuple(m for m in measures if isinstance(m, str) and m),
        descriptors=_descriptors(_outermost(env, "descriptors")),
        action_names=tuple(map(str, names)) if isinstance(names, Sequence) else None,
        scenario=getattr(unwrapped, "scenario", None),
        absent_info={str(k): str(v) for k, v in absent.items() if isinstance(v, str)},
    )


@dataclass(frozen=True)
class InfoSwitch:
    """A native vector env's fast info: ``select(keys)`` says which info entries ``step``
    builds (``()``: none), ``current(keys)`` reads them now."""

    select: Callable[[Sequence[str] | None], None]
    current: Callable[[Sequence[str] | None], dict[str, Any]]


def info_switch(envs: Any) -> InfoSwitch | None:
    """The vector env's :class:`InfoSwitch`, if it has one."""
    select, current = getattr(envs, "select_info", None), getattr(envs, "current_info", None)
    if callable(select) and callable(current):  # the callables as the env declares them
        return InfoSwitch(envs.select_info, envs.current_info)
    return None


def family_module(name: str) -> str | None:
    """The module that registers the env family of the bare id ``name`` (the longest declared
    prefix it starts with), from the installed packages' ``hyper_trainers.envs`` entry points;
    None when no family claims it."""
    found = [
        point for point in metadata.entry_points(group=ENV_FAMILIES) if name.startswith(point.name)
    ]
    if not found:
        return None
    return max(found, key=lambda point: len(point.name)).value
