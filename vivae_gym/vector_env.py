"""The batched ``ViVAE-Road-v0``: N robots in one pymunk space, stepped by compiled kernels.

``gymnasium.make_vec("ViVAE-Road-v0", num_envs=N, vectorization_mode="vector_entry_point")``.
Each env gets its own copy of the arena (robots of different envs never meet) unless
``shared_arena=True`` puts all N robots into one arena, where they collide and see each other,
or ``team_size=k`` groups them into arenas of k robots each (the scenario's multi-robot teams).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .checks import (
    check_action,
    check_count,
    check_flag,
    check_render_mode,
    check_reset_mask,
    check_reset_options,
    check_seeds,
    raise_if_not_finite,
)
from .faces import Face, action_space, build
from .scenario import Scenario


class ViVAEVectorEnv(Face, VectorEnv):
    """N ViVAE robots advanced together; robot i behaves as a single env seeded ``seed + i``.

    Same arguments as :class:`vivae_gym.ViVAEEnv`, plus ``num_envs``, ``max_episode_steps``
    (truncation, default 1000), ``shared_arena`` and ``team_size``. Autoreset follows
    Gymnasium's ``NEXT_STEP`` mode: the step after an episode ends returns that env's reset
    observation with reward 0. ``reset(options={"reset_mask": mask})`` resets only the selected
    envs. Observations are the single env's, stacked: ``(num_envs, distances * angles)`` for
    the grid, whose shape is ``observation_grid`` as on the single env.

    **Teams** (``team_size=k``, or ``"all"`` for every robot of the scenario): ``num_envs = P·k``
    sub-envs in ``P`` arenas; sub-env ``i`` is robot ``i % k`` of arena ``i // k``, starting at
    the scenario's start pose ``(start + i % k) mod len(scenario.robots)``. The robots of an
    arena collide with each other and their distance rays see each other; observations,
    rewards and infos stay per robot. An arena is one episode: ``reset(seed=s)`` seeds arena
    ``t`` with ``s + t`` (a list gives one seed per arena, or one per sub-env repeated across
    each team), which seeds the one generator its robots draw from, so
    arena ``t`` replays bit for bit as :func:`vivae_gym.parallel_env` reset with the same seed,
    in any batch. Its robots end together: all truncate at ``max_episode_steps``, and with
    ``terminate_on_collision`` one robot's collision terminates its whole team. A
    ``reset_mask`` must select whole teams (ValueError otherwise). ``team_size=1`` (default) is
    the plain batch of independent robots.

    **Limits**: an arena holds at most :data:`vivae_gym.checks.MAX_ROBOTS_PER_ARENA` (500)
    robots (``num_envs`` of a shared arena, ``team_size`` of a team), and a team's start poses
    must not overlap; arguments, seeds, options and actions are checked as the single env's
    (:mod:`vivae_gym.checks`, ``docs/environment.md``).
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": 60,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str | Path | Scenario = "road",
        max_episode_steps: int = 1000,
        render_mode: str | None = None,
        shared_arena: bool = False,
        team_size: int | str = 1,
        **options: Any,
    ) -> None:
        num_envs = check_count(num_envs, "num_envs")
        self.num_envs = num_envs
        self.max_episode_steps = check_count(max_episode_steps, "max_episode_steps")
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        shared_arena = check_flag(shared_arena, "shared_arena")
        self.simulation = build(
            scenario, options, num_envs, shared_arena=shared_arena, team_size=team_size
        )
        #: Robots per arena (sub-env i is robot i % team_size of arena i // team_size).
        self.team_size: int = self.simulation.team_size
        self.single_observation_space = self.simulation.sensors.observation_space
        self.single_action_space = action_space()
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._rngs: list[np.random.Generator] | None = None
        # Envs that ended last step (NEXT_STEP autoreset); ``_restarting``: whether any did.
        # Steps where nothing ends return shared read-only all-False arrays, so they cost no
        # array arithmetic (the common case of evaluation: episodes end together).
        self._nothing = np.zeros(num_envs, dtype=bool)
        self._nothing.flags.writeable = False
        self._autoreset = self._nothing
        self._restarting = False
        # Every key is present for every env: one shared, read-only mask per key.
        present = np.ones(num_envs, dtype=bool)
        present.flags.writeable = False
        self._present = {f"_{key}": present for key in self.simulation.info_keys}
        self._info_keys: tuple[str, ...] | None = None  # None: every key (see select_info)
        self._renderers: list[Any] = []

    def _seed(self, seed: int | Sequence[int | None] | None) -> list[int | None]:
        """Reseed the arenas' generators (those whose seed is not None); the robots of a team
        share their arena's seed and one generator. Returns each robot's seed."""
        n, k = self.num_envs, self.team_size
        teams = n // k
        seeds = check_seeds(seed, teams)
        if len(seeds) != teams:
            if k > 1 and len(seeds) == n:
                if any(seeds[i] != seeds[i - i % k] for i in range(n)):
                    raise ValueError(f"reset got different seeds within a team of {k}: {seeds}")
                seeds = seeds[::k]
            else:
                per = "" if k == 1 else f" ({teams} teams of {k}: one seed per team)"
                raise ValueError(f"reset got {len(seeds)} seeds for {n} envs{per}")
        if self._rngs is None:
            self._rngs = [g for s in seeds for g in [seeding.np_random(s)[0]] * k]
        else:
            for t, s in enumerate(seeds):
                if s is not None:
                    self._rngs[t * k : (t + 1) * k] = [seeding.np_random(s)[0]] * k
        return [s for s in seeds for _ in range(k)]

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        options = check_reset_options(options, ("reset_mask",))
        mask = None
        if "reset_mask" in options:
            mask = check_reset_mask(options["reset_mask"], self.num_envs)
        seeds = self._seed(seed)
        assert self._rngs is not None, "_seed made them"
        self.simulation.reset(self._rngs, mask, seeds)
        if mask is None or not self._restarting:
            self._autoreset, self._restarting = self._nothing, False
        else:
            self._autoreset = self._autoreset & ~mask
            self._restarting = bool(self._autoreset.any())
        for i, renderer in enumerate(self._renderers):
            if mask is None or mask[i]:
                renderer.reset()
        return self.simulation.observe(), self._info()

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if self._rngs is None:
            raise RuntimeError("call reset() before step()")
        simulation = self.simulation
        nothing = self._nothing
        actions = check_action(actions, (self.num_envs, 2), "actions")
        try:
            reward, began = simulation.step(actions)
        except ValueError:
            raise_if_not_finite(actions)
            raise
        terminated = self.collided(began, nothing)
        if terminated is not nothing and self.team_size > 1:  # a team's episode ends as one
            terminated = np.asarray(terminated.reshape(-1, self.team_size).any(axis=1))
            terminated = terminated.repeat(self.team_size)
        truncated = simulation.reached(self.max_episode_steps, nothing)
        if self._restarting:
            # NEXT_STEP autoreset: these envs ended last step; they restart instead of moving.
            restart = self._autoreset
            simulation.reset(self._rngs, restart)
            reward[restart] = 0.0
            terminated = terminated & ~restart
            truncated = truncated & ~restart
        if terminated is nothing and truncated is nothing:
            self._autoreset, self._restarting = nothing, False
        else:
            self._autoreset = terminated | truncated
            self._restarting = bool(self._autoreset.any())
        return simulation.observe(), reward, terminated, truncated, self._info()

    def select_info(self, keys: Sequence[str] | None) -> None:
        """Internal: report only ``keys`` in the infos of :meth:`reset` and :meth:`step`.

        For evaluators that read one fitness key per step and would otherwise pay for every
        entry; the entries kept are computed exactly as in the full info, and like every entry
        they are reported for every env at every step. Unknown keys are ignored (they are never
        reported). ``None`` restores the full info (the default).
        """
        if keys is None:
            self._info_keys = None
        else:
            self._info_keys = tuple(k for k in keys if k in self.simulation.info_keys)

    def current_info(self, keys: Sequence[str] | None = None) -> dict[str, Any]:
        """Internal: the info the last :meth:`step` (or :meth:`reset`) would have returned with
        ``select_info(keys)``; lets an evaluator skip the entries during ``select_info(())``
        and read them once, when it needs them."""
        if keys is not None:
            keys = tuple(k for k in keys if k in self.simulation.info_keys)
        return self._info(keys)

    def _info(self, keys: tuple[str, ...] | None | Literal[True] = True) -> dict[str, Any]:
        if keys is True:
            keys = self._info_keys
        if keys is not None:
            present = self._present
            info: dict[str, Any] = self.simulation.info(keys)
            for key in keys:
                info["_" + key] = present["_" + key]
            return info
        info = self.simulation.info()
        info.update(self._present)
        return info

    def __getstate__(self) -> dict[str, Any]:
        """A copy (``pickle``, ``copy.deepcopy``) continues every env's episode bit for bit:
        physics, sensors, counters, pending autoresets and generators; renderers stay behind."""
        state = self.__dict__.copy()
        state["_renderers"] = []
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        for shared in (self._nothing, *self._present.values()):  # pickle drops read-only flags
            shared.flags.writeable = False

    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode is None:
            return None
        if not self._renderers:
            from .rendering import Renderer

            self._renderers = [
                Renderer(self.scenario, "rgb_array", self.metadata["render_fps"])
                for _ in range(self.num_envs)
            ]
        return tuple(
            renderer.render(self.simulation.frame(i)) for i, renderer in enumerate(self._renderers)
        )

    def close_extras(self, **kwargs: Any) -> None:
        for renderer in self._renderers:
            renderer.close()
        self._renderers = []
