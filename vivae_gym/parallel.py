"""Every robot of a scenario as a PettingZoo ``ParallelEnv``: the original's multi-robot ViVAE.

``vivae_gym.parallel_env(scenario="convoy")`` gives one agent per start pose of the scenario,
``robot_0, robot_1, …`` in document order, all in one arena of one :class:`Simulation` (a team
of ``len(scenario.robots)``): they collide with each other and their distance rays see each
other. Each agent has the single env's observation and action spaces, reward (the distance
it drove) and info, so a one-robot scenario's only agent is ``gymnasium.make("ViVAE-Road-v0")``
bit for bit. Needs the ``multiagent`` extra (pettingzoo); see ``docs/multi_robot.md``.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle, seeding
from pettingzoo import ParallelEnv

from .checks import (
    check_action,
    check_count,
    check_render_mode,
    check_reset_options,
    check_seed,
    raise_if_not_finite,
)
from .env import ViVAEEnv
from .faces import Face, action_space, build
from .scenario import Scenario


class ViVAEParallelEnv(Face, ParallelEnv, EzPickle):
    """All robots of a ViVAE scenario, stepped together (PettingZoo's parallel API).

    Arguments: the single env's (``scenario``, ``render_mode`` and every
    :class:`vivae_gym.ViVAEConfig` option) plus ``max_episode_steps`` (default 1000, the single
    env's time limit). Robot ``j`` starts at start pose ``(start + j) mod len(scenario.robots)``
    (``start="random"`` draws the rotation per reset). Every agent truncates at
    ``max_episode_steps``; with ``terminate_on_collision`` a robot that hits anything terminates
    alone and is parked: it stays where it stopped, at rest, an obstacle for the others, until
    the next reset. ``reset(seed=s)`` seeds :attr:`np_random`, the one generator every robot's
    start draws come from, and places the arena by ``s`` as the single env does. Pickling and
    ``copy.deepcopy`` go through ``EzPickle``: the copy is rebuilt from the arguments, a new env
    to reset (no agents, no generator), not the running one; that is how SuperSuit copies it.
    The single and the vector env differ here: their copies continue the running episode
    (:meth:`vivae_gym.ViVAEEnv.__getstate__`). A scenario of more than
    :data:`vivae_gym.checks.MAX_ROBOTS_PER_ARENA` (500) robots, or whose start poses overlap,
    is refused.
    """

    metadata: dict[str, Any] = {
        "name": "vivae_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 60,
        "is_parallelizable": True,
    }
    #: the paper's fitness and the two actions (as the single env's; see env.py)
    default_fitness = "average_speed"
    action_names = ("left wheel", "right wheel")

    def __init__(
        self,
        scenario: str | Path | Scenario = "road",
        render_mode: str | None = None,
        max_episode_steps: int = 1000,
        **options: Any,
    ) -> None:
        EzPickle.__init__(self, scenario, render_mode, max_episode_steps, **options)
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self.max_episode_steps = check_count(max_episode_steps, "max_episode_steps")
        self.simulation = build(scenario, options, num_envs=None)
        k = self.simulation.num_envs
        self.possible_agents = [f"robot_{j}" for j in range(k)]
        self.agents: list[str] = []
        self._index = {agent: j for j, agent in enumerate(self.possible_agents)}
        observation = self.simulation.sensors.observation_space
        # Each agent its own copy: a space carries its own generator.
        self.observation_spaces = {a: copy.deepcopy(observation) for a in self.possible_agents}
        self.action_spaces = {a: action_space() for a in self.possible_agents}
        self.np_random: np.random.Generator | None = None
        self.np_random_seed: int | None = None
        self._actions = np.zeros((k, 2))
        self._none = np.zeros(k, dtype=bool)  # what ``collided`` returns when nothing ends
        self._parked: dict[int, tuple[float, float, float]] = {}
        self._renderer: Any = None

    def observation_space(self, agent: str) -> spaces.Space[Any]:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space[Any]:
        return self.action_spaces[agent]

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        seed = check_seed(seed)
        # PettingZoo's parallel_api_test resets with an unknown option: keys are not checked.
        check_reset_options(options, None)
        if seed is not None or self.np_random is None:
            self.np_random, self.np_random_seed = seeding.np_random(seed)
        k = len(self.possible_agents)
        self.simulation.reset([self.np_random] * k, seeds=[seed] * k)
        self.agents = list(self.possible_agents)
        self._parked = {}
        if self._renderer is not None:
            self._renderer.reset()
        if self.render_mode == "human":
            self.render()
        observation = self.simulation.observe()
        return (
            {a: observation[j] for j, a in enumerate(self.agents)},
            {a: self.simulation.info_of(j) for j, a in enumerate(self.agents)},
        )

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[
        dict[str, np.ndarray],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, float | int]],
    ]:
        if self.np_random is None:
            raise RuntimeError("call reset() before step()")
        if not self.agents:
            raise RuntimeError("every agent is done: call reset() before step()")
        if not isinstance(actions, dict):
            raise TypeError(f"actions must be a dict of agent name -> action, got {actions!r:.80}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"no action for live agent(s) {missing}")
        unknown = [a for a in actions if a not in self._index]
        if unknown:
            raise ValueError(
                f"actions for unknown agent(s) {unknown}; the agents are "
                f"{self.possible_agents[0]}..{self.possible_agents[-1]}"
            )
        simulation = self.simulation
        for agent in self.agents:  # an agent's entry is overwritten at each of its steps
            action = check_action(actions[agent], (1, 2), f"action of {agent}")
            self._actions[self._index[agent]] = action[0]
        try:
            reward, began = simulation.step(self._actions)
        except ValueError:
            raise_if_not_finite(self._actions, self.possible_agents)
            raise
        for j, pose in self._parked.items():
            simulation.teleport(j, *pose)
        live = self.agents
        truncate = int(simulation.steps[0]) >= self.max_episode_steps
        ended = self.collided(began, self._none)
        observation = simulation.observe()
        observations: dict[str, np.ndarray] = {}
        rewards: dict[str, float] = {}
        terminations: dict[str, bool] = {}
        truncations: dict[str, bool] = {}
        infos: dict[str, dict[str, float | int]] = {}
        for agent in live:
            j = self._index[agent]
            observations[agent] = observation[j]
            rewards[agent] = float(reward[j])
            terminations[agent] = bool(ended[j])
            truncations[agent] = truncate
            infos[agent] = simulation.info_of(j)
        self.agents = [a for a in live if not (terminations[a] or truncations[a])]
        for agent in live:
            if terminations[agent] and not truncate:
                j = self._index[agent]
                x, y = simulation.position[j]
                self._parked[j] = (float(x), float(y), float(simulation.angle[j]))
                self._actions[j] = 0.0
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def render(self) -> np.ndarray | None:
        """Every robot of the arena; ``robot_0`` in red with its sensors and trail."""
        if self.render_mode is None:
            return None
        # the single env's lazily made renderer, on frame 0: borrowed, as close is, for the
        # attributes this env shares with ViVAEEnv (duck typing pyright cannot see)
        return ViVAEEnv.render(self)  # pyright: ignore[reportArgumentType]

    close = ViVAEEnv.close  # pyright: ignore[reportAssignmentType]
