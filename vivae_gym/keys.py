"""The keyboard's driving keys and what they do to the wheels, without pygame.

``python -m vivae_gym.play`` (:mod:`vivae_gym.play`) and Gymnasium's own
``gymnasium.utils.play.play`` (through :meth:`vivae_gym.ViVAEEnv.get_keys_to_action`) drive the
robot with the same keys and the same arcade mix, :func:`action_for`: a throttle (up - down) and
a turn (right - left) become ``throttle ∓ turn`` on the wheels, with the side that turns the
robot the way the arrow points under the env's control law (:func:`steering`). Under the
``vivae`` law equal wheels turn left (its ties turn left, as in the original), so with no turn
key held the turn alternates right and left every step and the robot holds its heading.

The key codes are pygame's (SDL 2's keycodes: a letter is its ASCII code, an arrow its scancode
with bit 30 set), written out so that the env, which never imports pygame, can name them;
``tests/vivae_gym/test_play.py`` checks them against pygame's constants.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Collection
from typing import Any

import numpy as np

from .control import get_control_law
from .robot import RobotSpec

#: SDL 2's keycode of a key without a character: its scancode with bit 30 set
_SCANCODE_KEY = 1 << 30
K_RIGHT, K_LEFT, K_DOWN, K_UP = (_SCANCODE_KEY | code for code in (79, 80, 81, 82))
#: the driving keys: arrows and WASD alike
FORWARD = (K_UP, ord("w"))
BACK = (K_DOWN, ord("s"))
LEFT = (K_LEFT, ord("a"))
RIGHT = (K_RIGHT, ord("d"))
#: the turn, either way, when no turn key is held under a law whose equal wheels turn: only its
#: sign reaches the ``vivae`` law, so it is small to leave the throttle as it is
STRAIGHT_DITHER = 0.01


@functools.cache
def steering(control: str) -> tuple[float, bool]:
    """How a control law turns: ``(side, ties_turn)``.

    ``side`` is +1 if a faster right wheel turns the robot right (clockwise), as the ``vivae``
    law does, -1 if a faster left wheel does, as a differential drive does; ``ties_turn`` is
    whether equal wheels turn the robot at all. Both are read off the law by running it, so a
    law added to :data:`~vivae_gym.control.CONTROL_LAWS` is driven the right way round.
    """
    law = get_control_law(control)
    actions = np.array([[0.0, 1.0], [1.0, 1.0]])  # the right wheel ahead; equal wheels
    _, turn = law(actions, np.zeros(2), RobotSpec().max_speed)
    return (1.0 if turn[0] > 0 else -1.0), bool(turn[1] != 0)


def action_for(held: Collection[int], control: str = "vivae", step: int = 0) -> np.ndarray:
    """The (left, right) wheel outputs for the keys ``held`` (pygame key codes) at ``step`` of
    an episode under the law ``control``.

    Opposite keys cancel (up and down: no throttle); an arrow and its letter are the same key.
    ``step`` matters only with no turn key held under a law whose equal wheels turn (the
    ``vivae`` law's ties turn left): then the turn alternates right and left, step by step.
    """
    throttle = float(any(k in held for k in FORWARD)) - float(any(k in held for k in BACK))
    turn = float(any(k in held for k in RIGHT)) - float(any(k in held for k in LEFT))
    side, ties_turn = steering(control)
    if turn == 0 and ties_turn:
        turn = STRAIGHT_DITHER if step % 2 == 0 else -STRAIGHT_DITHER
    wheels = [throttle - side * turn, throttle + side * turn]
    return np.clip(wheels, -1.0, 1.0).astype(np.float32)


class HeldKeys:
    """The action of a set of keys held, as ``gymnasium.utils.play.play`` takes one: an
    array-like whose value, read once per step (``numpy.asarray``), is :func:`action_for` at
    the next count of ``clock``, a counter every key set of one mapping shares, so that under
    the ``vivae`` law the robot holds its heading as in ``python -m vivae_gym.play``."""

    def __init__(self, held: tuple[int, ...], control: str, clock: itertools.count[int]):
        self.held, self.control, self.clock = frozenset(held), control, clock

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        action = action_for(self.held, self.control, next(self.clock))
        return action if dtype is None else action.astype(dtype)

    def __repr__(self) -> str:
        return f"HeldKeys({sorted(self.held)}, {self.control!r})"


def keys_to_action(control: str) -> dict[Any, HeldKeys]:
    """Every combination of the driving keys (an arrow or its letter for each of the four
    directions held) → its :class:`HeldKeys` under ``control``, for
    ``gymnasium.utils.play.play``; ``""`` (Gymnasium's string form of a combination: no key) is
    what no key held does."""
    clock = itertools.count()
    mapping: dict[Any, HeldKeys] = {"": HeldKeys((), control, clock)}
    directions = (FORWARD, BACK, LEFT, RIGHT)
    for count in range(1, len(directions) + 1):
        for chosen in itertools.combinations(directions, count):
            for keys in itertools.product(*chosen):
                mapping[tuple(sorted(keys))] = HeldKeys(keys, control, clock)
    return mapping
