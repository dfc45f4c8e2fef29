"""``ViVAE-Road-v0``: drive a two-wheeled robot as fast as possible without leaving the road."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from .checks import (
    check_action,
    check_render_mode,
    check_reset_options,
    check_seed,
    raise_if_not_finite,
)
from .faces import Blueprint, Face, action_space, blueprint, build
from .keys import keys_to_action
from .scenario import Scenario

if TYPE_CHECKING:
    from .rendering import Renderer

__all__ = ["ViVAEEnv", "check_action"]


class ViVAEEnv(Face, gym.Env[np.ndarray, np.ndarray]):
    """
    ## Description

    The ViVAE (Visual Vector Agent Environment) driving task of Buk, Koutník & Šnorek, "NEAT in
    HyperNEAT Substituted with Genetic Programming" (ICANNGA 2009), rebuilt on pymunk. A
    two-wheeled robot (a 12×12 px box) drives over an arena drawn in SVG: road has low friction
    (1), grass high (10), so the robot is fast only on the road; obstacles stop it. Its
    controller sees the surface under a polar grid of sensor points ahead of it and must learn to
    follow the road at the highest average speed. The physics follows the original Java
    simulator (see ``docs/environment.md``): per step, thrust along the heading capped at
    50 px/s, a turn whose size shrinks with speed, isotropic damping ``1 - (1 + friction)/50``.

    ## Action Space

    ``Box(-1, 1, (2,), float32)``: the left and right wheel outputs (a network's two output
    neurons). With the default ``control="vivae"`` law, thrust is ``5 (l + r)`` clipped to
    [0, 10] px/s per step, and the robot turns right by ``10 (1 - v/50)`` rad/s when ``r > l``,
    left otherwise. ``control="differential"`` is a plain differential drive.

    ## Observation Space

    With ``sensor_layout="grid"`` (default): ``Box(0, 1, (distances * angles,), float32)``, the
    friction under each sensor point mapped to road 0, grass 1 (sand 0.28, water 0.61), in
    row-major order of the grid ``env.unwrapped.observation_grid == (distances, angles)``: rings
    from near to far, and in each ring angles from the robot's left (-90°) to its right (+90°).
    ``observation.reshape(env.unwrapped.observation_grid)`` is the grid; the cells' polar
    positions are ``env.unwrapped.sensor_polar``, shape ``(distances, angles, 2)`` (radius px,
    angle rad). The observation is flat so that any tool built for vector observations takes it
    as it is (stable-baselines3's checker warns about a 2-D one); the grid's shape stays on the
    env for whoever lays the sensors out, as the substrate adapter of ``hyper_trainers`` does.
    With ``sensor_layout="vivae"``: the original robot's ``[d0..dk-1, f0..fk-1]``, k distance
    rays (0 = nothing within 50 px, towards 1 = touching) then k friction probes 27.5 px out
    (``observation_grid == (2, k)``).

    ## Rewards

    The distance travelled in the step divided by a distance that ``fitness_scale`` sets, so the
    mean reward over an episode is the robot's average speed on that scale, for any episode
    length. ``"top_speed"`` (default): the distance at top speed (50 px/s × 1/60 s), a fraction
    of the robot's maximum; straight driving tops out at 0.96 on road, 0.71 on grass.
    ``"road_speed"``: the distance at cruising speed on road (48 px/s × 1/60 s), so that 1.0 is
    driving flat out on road all the way (the paper task's scale, see ``docs/results.md``).
    ``info["average_speed"]`` carries it during the episode.

    On a scenario whose road loop has a centre line (``scenario.centre_lines``),
    ``info["progress"]`` is the other measure, on the same scale: the net distance driven
    forward along the centre line so far over steps × the unit above (each step's move of the
    nearest point on the line, taken the shorter way round, positive in driving order; 0.0 at
    reset). Speed anywhere pays in average speed; only the road driven in its direction pays in
    progress: a route off the road, circling or driving the wrong way does not score.
    ``hyper-train --set env.fitness=progress`` trains on it (see ``docs/environment.md``).

    ## Starting State

    The scenario's start pose ``start`` (an index, or ``"random"`` to draw one per reset), at
    rest, optionally jittered by ``start_position_noise`` px and ``start_heading_noise`` rad.
    ``start`` may list indices: a reset with seed ``s`` takes ``start[s % len(start)]``, each
    later reset without a seed the next one, so the pose is a function of the seed alone.

    ## Episode End

    Truncation after 1000 steps (16.7 s of simulated time), as the original's runs. The episode
    terminates early only with ``terminate_on_collision=True``, when the robot hits anything.

    ## Arguments

    ```python
    gymnasium.make("ViVAE-Road-v0", scenario="road", sensor_layout="grid", sensor_grid=(3, 5),
                   sensor_radii=(15.0, 45.0), control="vivae", start=0, start_position_noise=0.0,
                   start_heading_noise=0.0, terminate_on_collision=False,
                   fitness_scale="top_speed", render_mode=None)
    gymnasium.make("ViVAE-Road-v0", scenario="procedural", track_seed=[1, 2, 3])
    ```

    * ``scenario``: a bundled name (``"road"``, ``"arena"``, ``"oval"``, ``"paper"``,
      ``"convoy"``, ``"paper-starts"``, or ``"procedural"``: generated tracks;
      ``vivae_gym.list_scenarios()`` returns them), a path to an Inkscape SVG, or a
      :class:`vivae_gym.Scenario`.
    * ``track_seed``, ``track_config`` (``scenario="procedural"`` only): the generated track of
      seed ``track_seed`` (an integer >= 0, default 0), or a list of up to 256 seeds: the
      tracks then lie side by side in one walled-off atlas and ``start`` defaults to one start
      pose per track, in list order, so that an episode seeded ``s`` drives track
      ``track_seed[s % len(track_seed)]`` whichever env, batch or worker runs it.
      ``track_config`` is a ``vivae_gym.scenario.procedural.TrackConfig`` or a dict of its
      fields (``docs/scenarios.md``).
    * ``sensor_layout``, ``sensor_grid``, ``sensor_radii``: the grid's (distances, angles) and
      the radii of its nearest and farthest ring; ``rays``, ``ray_length``, ``friction_distance``
      configure the ``"vivae"`` layout.
    * ``control``: ``"vivae"`` or ``"differential"``.
    * ``fitness_scale``: ``"top_speed"`` or ``"road_speed"``, the unit of reward (see Rewards).
    * ``render_mode``: ``"human"`` or ``"rgb_array"``; the window's frame rate is
      ``metadata["render_fps"]``, its size ``render_scale`` (both may be set on the instance
      before the first render). ``gymnasium.utils.play.play(env)`` drives it from the keyboard
      (:meth:`get_keys_to_action`), as ``python -m vivae_gym.play`` does.

    `info` holds ``x``, ``y`` (px, y down), ``heading`` (rad, 0 = up, clockwise positive),
    ``speed`` (px/s), ``odometer`` (px), ``average_speed``, ``collisions``, ``start_index``,
    ``tile_x`` and ``tile_y`` (px in the start's tile of an atlas; else ``x``, ``y``),
    ``road_share`` (the share of steps since reset ending on road) and, with a centre line,
    ``progress`` (see Rewards); ``absent_info`` says why a key is missing, ``descriptors``
    which entries are behaviour descriptors, with their ranges.

    ## Version History

    * v0: initial release. The grid observation was ``(distances, angles)`` until it was made
      flat (same values, row-major), its shape moving to ``observation_grid``. ``start`` came
      to take a list of start poses as well (one per reset, by its seed), and ``scenario``
      the generated tracks, ``"procedural"`` with ``track_seed``. ``info["progress"]`` came
      with centre lines (nothing else changed: observations, rewards and the other entries
      are the same bits with and without one). ``tile_x``, ``tile_y`` and ``road_share`` came
      with behaviour descriptors (the other entries unchanged).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 60}
    #: what a trainer scores an episode by, unless told otherwise: the paper's fitness
    default_fitness = "average_speed"
    #: what a trainer reports beside the fitness, where the info holds it
    measures = ("average_speed", "progress")
    #: the two actions, for pictures of a controller
    action_names = ("left wheel", "right wheel")

    def __init__(
        self,
        scenario: str | Path | Scenario = "road",
        render_mode: str | None = None,
        **options: Any,
    ) -> None:
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self.simulation = build(scenario, options)
        self.observation_space = self.simulation.sensors.observation_space
        self.action_space = action_space()
        self._none = np.zeros(1, dtype=bool)  # what ``collided`` returns when nothing ends
        self._renderer: Renderer | None = None

    @classmethod
    def blueprint(
        cls,
        scenario: str | Path | Scenario = "road",
        render_mode: str | None = None,
        **options: Any,
    ) -> Blueprint:
        """The sizes an env of these arguments would have, without building it (its spaces'
        shapes, sensor grid and a lower bound of its copy's bytes: a :class:`Blueprint`), for a
        memory check before building; the arguments are checked as the constructor checks
        them."""
        check_render_mode(render_mode, cls.metadata["render_modes"])
        return blueprint(scenario, options)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        seed = check_seed(seed)
        check_reset_options(options, ())
        super().reset(seed=seed)
        self.simulation.reset([self.np_random], seeds=[seed])
        if self._renderer is not None:
            self._renderer.reset()
        if self.render_mode == "human":
            self.render()
        return self.simulation.observe()[0], self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        actions = check_action(action, (1, 2))
        try:
            rewards, began = self.simulation.step(actions)
        except ValueError:
            raise_if_not_finite(actions)
            raise
        reward = float(rewards[0])
        terminated = bool(self.collided(began, self._none)[0])
        observation = self.simulation.observe()[0]
        if self.render_mode == "human":
            self.render()
        return observation, reward, terminated, False, self._info()

    def _info(self) -> dict[str, Any]:
        return self.simulation.info_of(0)

    def __getstate__(self) -> dict[str, Any]:
        """A copy (``pickle``, ``copy.deepcopy``) is the running env, not a rebuilt one.

        Gymnasium's ``EzPickle`` rebuilds an env from its arguments, which loses the episode:
        copying a running env to branch a rollout must continue exactly where the original is
        (its physics, sensors, counters and ``np_random``). The window is not copied: a copy
        opens its own on its first render.
        """
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render method without specifying any render mode. "
                'You can specify the render_mode at initialization, e.g. gym.make("ViVAE-Road-v0", '
                'render_mode="rgb_array")'
            )
            return None
        if self._renderer is None:
            from .rendering import Renderer

            self._renderer = Renderer(
                self.scenario, self.render_mode, self.metadata["render_fps"], self.render_scale
            )
        return self._renderer.render(self.simulation.frame(0))

    def get_keys_to_action(self) -> dict[Any, Any]:
        """The keyboard's driving keys for ``gymnasium.utils.play.play``: arrows or WASD, every
        combination mixed into the wheels as ``python -m vivae_gym.play`` mixes them, under
        this env's control law (:func:`vivae_gym.keys.keys_to_action`); ``""``, no key held,
        is its action too (Gymnasium's default ``noop=0`` is no action of this env)."""
        return keys_to_action(self.config.control)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
