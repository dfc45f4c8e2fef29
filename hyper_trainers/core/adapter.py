"""The env adapter: a default substrate for an env's spaces, observation encoding, action decoding.

Any env with a Box or Discrete observation space and a Box or Discrete action space works: a
Discrete observation is one-hot encoded, a Box one is flattened (optionally rescaled to [-1, 1]
where its bounds are finite); a Box action is the output neurons rescaled from the activation's
range to the bounds, a Discrete action is the argmax over one output neuron per action. ViVAE
(an env with the ``sensor_polar`` trait, :mod:`hyper_trainers.core.traits`) gets the paper's
substrate instead of the generic layout.

Where the inputs sit is read from the env, not from the observation's shape: an env whose flat
observation is a grid says so with its ``observation_grid`` trait (ViVAE's is
``(distances, angles)``), and its inputs are laid out on that grid, as a 2-D Box's would be.
Flat observations keep tools built for vectors (stable-baselines3) content, and the substrate
keeps its geometry.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hyper_trainers.core import layouts
from hyper_trainers.core.activations import get_activation
from hyper_trainers.core.substrate import (
    VIVAE_NEURONS,
    VIVAE_OUTPUTS,
    CoordinateSystem,
    Substrate,
    SubstrateSizes,
    layered_substrate,
    vivae_substrate,
)
from hyper_trainers.core.traits import EnvTraits, env_traits

SUPPORTED = "Box and Discrete"


class UnsupportedSpaceError(ValueError):
    """The env's observation or action space cannot be mapped onto a substrate."""


def _check_space(space: gym.Space[Any], role: str) -> None:
    if isinstance(space, spaces.Discrete):
        return
    if isinstance(space, spaces.Box):
        if role == "action" and not np.issubdtype(space.dtype, np.floating):
            raise UnsupportedSpaceError(f"integer Box action space {space} is not supported")
        return
    hint = (
        " (wrap the env in gymnasium.wrappers.FlattenObservation)" if role == "observation" else ""
    )
    raise UnsupportedSpaceError(
        f"{role} space {space} is not supported; hyper_trainers supports {SUPPORTED} "
        f"{role} spaces{hint}"
    )


@dataclass(frozen=True, eq=False)
class ObservationEncoder:
    """Turns a batch of observations into network inputs (B, I) float64."""

    kind: str  # "box" or "discrete"
    size: int
    start: int = 0
    low: np.ndarray | None = None  # set only when rescaling finite bounds
    high: np.ndarray | None = None

    def __call__(self, obs: Any) -> np.ndarray:
        if self.kind == "discrete":
            index = np.asarray(obs, dtype=np.int64).ravel() - self.start
            out = np.zeros((index.size, self.size))
            out[np.arange(index.size), index] = 1.0
            return out
        x = np.asarray(obs).reshape(-1, self.size)  # the network casts while copying it in
        if self.low is not None and self.high is not None:
            x = x.astype(np.float64)
            finite = np.isfinite(self.low) & np.isfinite(self.high) & (self.high > self.low)
            scaled = 2.0 * (x - self.low) / np.where(finite, self.high - self.low, 1.0) - 1.0
            x = np.where(finite, scaled, x)
        return x


@dataclass(frozen=True, eq=False)
class ActionDecoder:
    """Turns output-neuron states (B, O) into a batch of actions for a vector env."""

    kind: str  # "box" or "discrete"
    shape: tuple[int, ...] = ()
    start: int = 0
    low: np.ndarray | None = None
    high: np.ndarray | None = None
    dtype: str = "float32"

    def __post_init__(self) -> None:
        if self.kind == "box":
            low = np.asarray(self.low, np.float64).ravel()
            high = np.asarray(self.high, np.float64).ravel()
            finite = np.isfinite(low) & np.isfinite(high)
            # unbounded dimensions pass the raw output through (offset 0, scale 1 on [-1, 1])
            object.__setattr__(self, "_offset", np.where(finite, low, -1.0))
            object.__setattr__(self, "_span", np.where(finite, high - low, 2.0))
            object.__setattr__(self, "_identity_ranges", {})

    def _identity_for(self, act: Any) -> bool:
        """Whether ``act``'s output range equals every action bound (cached per activation)."""
        cache = self._identity_ranges  # type: ignore[attr-defined]
        key = (act.low, act.high)
        if key not in cache:
            cache[key] = bool(
                np.all(self._offset == act.low)  # type: ignore[attr-defined]
                and np.all(self._span == act.high - act.low)  # type: ignore[attr-defined]
            )
        return cache[key]

    def __call__(self, outputs: np.ndarray, activation: str = "bipolar_sigmoid") -> np.ndarray:
        if self.kind == "discrete":
            return (np.argmax(outputs, axis=-1) + self.start).astype(np.int64)
        act = get_activation(activation)
        if act.bounded and self._identity_for(act):
            # The activation's range is the action box (e.g. bipolar outputs into [-1, 1]):
            # the outputs already are the actions, as the clip-and-rescale below would give.
            return outputs.astype(self.dtype).reshape((-1, *self.shape))
        return self._rescale(outputs, act)

    def for_activation(self, activation: str) -> Callable[[np.ndarray], np.ndarray]:
        """``lambda outputs: self(outputs, activation)`` with the per-call checks done once
        (the rollout's per-step decoder)."""
        if self.kind == "box":
            act = get_activation(activation)
            if act.bounded and self._identity_for(act):
                dtype, shape = np.dtype(self.dtype), (-1, *self.shape)
                return lambda outputs: outputs.astype(dtype).reshape(shape)
        return lambda outputs: self(outputs, activation)

    def _rescale(self, outputs: np.ndarray, act: Any) -> np.ndarray:
        # minimum/maximum rather than np.clip, whose Python dispatch costs more than the work
        unit = (np.minimum(np.maximum(outputs, act.low), act.high) - act.low) * (
            1.0 / (act.high - act.low)
        )
        scaled = self._offset + unit * self._span  # type: ignore[attr-defined]
        return scaled.astype(self.dtype).reshape((-1, *self.shape))


@dataclass(frozen=True, eq=False)
class SubstrateAdapter:
    """A substrate plus the encoders that connect it to one env's spaces."""

    substrate: Substrate
    observation: ObservationEncoder
    action: ActionDecoder

    @classmethod
    def from_env(
        cls,
        env: gym.Env,
        *,
        hidden: int = 0,
        recurrent: bool = False,
        coordinates: CoordinateSystem = "polar",
        normalize_observations: bool = False,
        traits: EnvTraits | None = None,
    ) -> SubstrateAdapter:
        """The adapter for ``env``; an env with the ``sensor_polar`` trait (ViVAE's) gets the
        paper's substrate, any other env the generic layout of :meth:`from_spaces`, with its
        inputs on its ``observation_grid`` where it has one (:mod:`hyper_trainers.core.traits`;
        ``traits``: the env's, if already read)."""
        traits = env_traits(env) if traits is None else traits
        sensor_polar = traits.sensor_polar
        if sensor_polar is not None and sensor_polar[..., 0].size != _flat_size(
            env.observation_space
        ):
            # Polar positions for only part of the observation (ViVAE's "vivae" layout places
            # its friction probes, not its distance rays): the generic layout holds it all.
            sensor_polar = None
        if sensor_polar is not None:
            _check_space(env.observation_space, "observation")
            _check_space(env.action_space, "action")
            substrate = vivae_substrate(np.asarray(sensor_polar), coordinates=coordinates)
            return cls(
                substrate,
                _observation_encoder(env.observation_space, normalize_observations),
                _action_decoder(env.action_space),
            )
        return cls.from_spaces(
            env.observation_space,
            env.action_space,
            hidden=hidden,
            recurrent=recurrent,
            normalize_observations=normalize_observations,
            observation_grid=traits.observation_grid,
        )

    @classmethod
    def from_spaces(
        cls,
        observation_space: gym.Space[Any],
        action_space: gym.Space[Any],
        *,
        hidden: int = 0,
        recurrent: bool = False,
        normalize_observations: bool = False,
        observation_grid: Sequence[int] | None = None,
    ) -> SubstrateAdapter:
        """A generic substrate: 1-D observations on a line at y = -1 (2-D ones on a grid filling
        [-1, 1]²), an optional hidden line at y = 0, and one output per action dimension (or per
        discrete action) on a line at y = 1. ``observation_grid`` is the shape a Box
        observation has as a grid (row-major), e.g. ``(distances, angles)`` for a flat one."""
        _check_space(observation_space, "observation")
        _check_space(action_space, "action")
        if hidden < 0:
            raise ValueError(f"hidden must be >= 0, got {hidden}")
        encoder = _observation_encoder(observation_space, normalize_observations)
        shape = _grid_shape(observation_space, observation_grid, encoder.size)
        if len(shape) == 2:
            rows, cols = shape
            inputs = layouts.cartesian_grid(rows, cols)
            input_shape: tuple[int, ...] = (rows, cols)
        else:
            inputs = layouts.line(encoder.size, y=-1.0)
            input_shape = (encoder.size,)
        decoder = _action_decoder(action_space)
        n_out = _output_count(action_space)
        substrate = layered_substrate(
            inputs,
            layouts.line(n_out, y=1.0),
            layouts.line(hidden, y=0.0) if hidden else None,
            recurrent=recurrent,
            input_shape=input_shape,
        )
        return cls(substrate, encoder, decoder)


def _grid_shape(space: gym.Space[Any], grid: Sequence[int] | None, size: int) -> tuple[int, ...]:
    """The shape the inputs are laid out in: ``grid`` if given (it must hold the observation),
    else a Box's own shape; () for a Discrete observation."""
    if not isinstance(space, spaces.Box):
        return ()
    if grid is None:
        return tuple(space.shape)
    shape = tuple(int(n) for n in grid)
    if not shape or min(shape) < 1 or int(np.prod(shape)) != size:
        raise UnsupportedSpaceError(
            f"observation_grid {tuple(grid)} does not hold the observation's {size} values"
        )
    return shape


def _observation_encoder(space: gym.Space[Any], normalize: bool) -> ObservationEncoder:
    if isinstance(space, spaces.Discrete):
        return ObservationEncoder("discrete", int(space.n), start=int(space.start))
    assert isinstance(space, spaces.Box)
    size = int(np.prod(space.shape))
    if normalize:
        low = np.asarray(space.low, np.float64).ravel()
        high = np.asarray(space.high, np.float64).ravel()
        return ObservationEncoder("box", size, low=low, high=high)
    return ObservationEncoder("box", size)


def _action_decoder(space: gym.Space[Any]) -> ActionDecoder:
    if isinstance(space, spaces.Discrete):
        return ActionDecoder("discrete", start=int(space.start))
    assert isinstance(space, spaces.Box)
    return ActionDecoder(
        "box",
        shape=tuple(space.shape),
        low=np.asarray(space.low, np.float64),
        high=np.asarray(space.high, np.float64),
        dtype=str(space.dtype),
    )


def _output_count(action_space: gym.Space[Any]) -> int:
    """Output neurons of the generic layout: one per discrete action or action dimension."""
    if isinstance(action_space, spaces.Discrete):
        return int(action_space.n)
    assert action_space.shape is not None, "the adapter's decoders admit only shaped spaces"
    return int(np.prod(action_space.shape))


def planned_sizes(
    env: gym.Env, traits: EnvTraits, hidden: int = 0, recurrent: bool = False
) -> SubstrateSizes:
    """The sizes of the substrate :meth:`SubstrateAdapter.from_env` would build for ``env``
    (whose traits are ``traits``), computed without building it: a 2000 × 2000 sensor grid's
    memory is checked in microseconds. Spaces the adapter refuses raise its error."""
    _check_space(env.observation_space, "observation")
    _check_space(env.action_space, "action")
    if hidden < 0:
        raise ValueError(f"hidden must be >= 0, got {hidden}")
    n_in = _flat_size(env.observation_space)
    assert n_in is not None, "checked by _check_space"
    polar = traits.sensor_polar
    if polar is not None and polar[..., 0].size == n_in:  # the paper's substrate
        n = VIVAE_NEURONS
        return SubstrateSizes(n_in, n, VIVAE_OUTPUTS, n_in * n + n * n + n)
    n_out = _output_count(env.action_space)
    n_all = hidden + n_out
    second = n_all * n_all if recurrent else hidden * n_out
    return SubstrateSizes(n_in, n_all, n_out, n_in * (hidden or n_out) + second + n_all)


def _flat_size(space: gym.Space[Any]) -> int | None:
    try:
        return int(gym.spaces.flatdim(space))
    except (TypeError, ValueError, NotImplementedError):
        return None
