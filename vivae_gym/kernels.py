"""The batched model's per-step kernels, compiled by numba: one call per phase of a step.

Why compiled: at the batch sizes evolution uses (tens to a few hundred robots) a step written in
numpy costs its ~40 calls' fixed overhead (0.3–1 µs each), not arithmetic. That fixed cost is
paid by every chunk of a population in every step, so it also decides how well evaluation
scales over processes. Here a step is two kernel calls around the physics: :func:`drive` before
it (control law, thrust, stale damping) and :func:`after_physics` after it (poses, headings,
surface probes, odometer, reward), plus :func:`count_first_contacts` when bodies touch.

Every compiled function of the simulator lives in this one module, the control laws and the
thrust included (:mod:`vivae_gym.control` and :mod:`vivae_gym.robot` re-export them): numba's
cache is keyed on the source file of the function it compiled, so a kernel that inlined a law
from another file would keep running the old law after that file changed. (The loops that call
into chipmunk live beside what they read, in :mod:`vivae_gym.chipmunk`, and inline nothing from
elsewhere.)

Each kernel computes, robot by robot, the same IEEE operations in the same order as the numpy
expressions it replaced, so the model is bit for bit the numpy one: complex products and moduli
are spelled out as numpy 2's SIMD loops evaluate them (:func:`complex_mul`, :func:`complex_abs`,
both with a fused multiply-add), and numba does not reassociate or fuse anything else (no
``fastmath``). ``llvm.fma`` is exact on every CPU (in software where there is no FMA unit), so
unlike numpy's, these results do not depend on the CPU's SIMD level either. Nothing depends on
the batch size or on a robot's place in it, the reason a robot seeded ``s`` replays bit for bit
in a single env, a vector env or a worker's chunk.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

#: What :func:`read_probes` reads: (offsets, shifts, cells, width), see
#: :attr:`vivae_gym.lookup.CellLookup.probes`.
Probes = tuple[np.ndarray, np.ndarray, np.ndarray, int]

#: The original FRNN controller's constants (docs/fidelity.md#control-law), not Robot.java's
#: 15 and 80.
THRUST_GAIN = 5.0
MAX_THRUST = 10.0
TURN_RATE = 10.0

#: Law codes, the step kernel's way of naming a law (:mod:`vivae_gym.control` names them).
VIVAE, DIFFERENTIAL = 0, 1


@intrinsic
def fma(typingctx, a, b, c):  # noqa: ARG001 - numba's intrinsic signature
    """``a·b + c`` rounded once (LLVM's ``llvm.fma``), for float64 arguments."""
    if not all(isinstance(t, types.Float) for t in (a, b, c)):
        return None
    signature = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, sig, args):
        cast = [
            context.cast(builder, v, t, types.float64) for v, t in zip(args, sig.args, strict=True)
        ]
        return builder.fma(*cast)

    return signature, codegen


@njit(cache=True, nogil=True)
def complex_mul(ar: float, ai: float, br: float, bi: float) -> tuple[float, float]:
    """``(ar + i·ai)(br + i·bi)`` as numpy's complex multiply (Highway's ``MulComplex``)."""
    return fma(ar, br, -(ai * bi)), fma(ar, bi, ai * br)  # type: ignore[call-arg]  # numba passes typingctx


@njit(cache=True, nogil=True)
def complex_abs(re: float, im: float) -> float:
    """``|re + i·im|`` as numpy's complex ``absolute``: ``larger·sqrt(1 + (smaller/larger)²)``."""
    re, im = abs(re), abs(im)
    if math.isinf(re) or math.isinf(im):
        return math.inf
    if math.isnan(re) or math.isnan(im):
        return math.nan
    larger, smaller = max(re, im), min(re, im)
    if larger == 0.0:
        return 0.0
    ratio = smaller / larger
    return math.sqrt(fma(ratio, ratio, 1.0)) * larger  # type: ignore[call-arg]  # numba passes typingctx


@njit(cache=True, nogil=True)
def vivae_law(left: float, right: float, previous_speed: float, max_speed: float):
    """The original ViVAE law: "steering angle proportional to inverse actual speed".

    Thrust is ``5 (l + r)`` clipped to [0, 10] (no reverse, no brake). The turn has a fixed size
    ``10 (1 - v_prev / v_max)`` and only its sign comes from the outputs: clockwise (towards the
    robot's right) when ``r > l``, otherwise anticlockwise, ties included. ``v_prev`` is the speed
    measured one step earlier, as in the original.
    """
    thrust = min(max((left + right) * THRUST_GAIN, 0.0), MAX_THRUST)
    size = max(previous_speed * (-TURN_RATE / max_speed) + TURN_RATE, 0.0)
    return thrust, math.copysign(size, (1.0 if right > left else 0.0) - 0.5)  # ties turn left


@njit(cache=True, nogil=True)
def differential_law(left: float, right: float, previous_speed: float, max_speed: float):
    """A plain differential drive: thrust from the wheels' mean, turn from their difference.

    Thrust ``5 (l + r)`` in [-10, 10] (reverse allowed); the turn ``5 (l - r)`` rad/s is
    proportional to the wheel difference and independent of speed. A faster left wheel turns the
    robot right (clockwise on screen), as a real two-wheeled robot does.
    """
    return THRUST_GAIN * (left + right), (TURN_RATE / 2.0) * (left - right)


@njit(cache=True, nogil=True)
def control(law: int, left: float, right: float, previous_speed: float, max_speed: float):
    """The law with code ``law`` (:data:`VIVAE` or :data:`DIFFERENTIAL`) for one robot."""
    if law == VIVAE:
        return vivae_law(left, right, previous_speed, max_speed)
    return differential_law(left, right, previous_speed, max_speed)


@njit(cache=True, nogil=True)
def control_all(law, action, previous_speed, max_speed, thrust, turn):
    """:func:`control` for every robot: actions (N, 2) → ``thrust`` and ``turn`` (N,)."""
    for i in range(action.shape[0]):
        thrust[i], turn[i] = control(law, action[i, 0], action[i, 1], previous_speed[i], max_speed)


@njit(cache=True, nogil=True)
def thrust_velocity(
    vx: float, vy: float, rotation: complex, thrust: float, speed: float, max_speed: float
):
    """The velocity ``(vx, vy)`` plus ``thrust`` px/s along the heading, capped at the top speed.

    ``rotation`` is ``exp(i·angle)`` (the heading is ``-i·rotation``), ``speed`` is ``|v|``.
    This is the original ``accelerate``: the forward increment is ``min(thrust, max - |v|)``,
    negative once a push took the robot past the cap. Reverse thrust, which only the
    ``differential`` law produces, is capped symmetrically. The complex products are spelled
    out as numpy evaluates ``v + (push · -i) · rotation``, zeros included, so that the result
    does not depend on how the product is compiled.
    """
    headroom = max_speed - speed
    push = thrust if thrust < headroom else headroom
    if thrust < 0.0:
        push = -min(-thrust, max(headroom, 0.0))
    re, im = push * 0.0 - 0.0 * -1.0, push * -1.0 + 0.0 * 0.0  # push · -i
    c, s = rotation.real, rotation.imag
    return vx + (re * c - im * s), vy + (re * s + im * c)


@njit(cache=True, nogil=True)
def rotation_of(angle: float) -> complex:
    """``exp(i·angle)`` as numpy's ``np.exp(angle * 1j)`` gives it (the ``+ 0.0`` included)."""
    angle = angle * 1.0 + 0.0 * 0.0  # the imaginary part of angle · i
    return complex(math.cos(angle), math.sin(angle))


@njit(cache=True, nogil=True)
def drive(
    law: int,
    actions: np.ndarray,
    previous_speed: np.ndarray,
    state: np.ndarray,
    rotation: np.ndarray,
    damping: np.ndarray,
    max_speed: float,
    angular_factor: float,
) -> bool:
    """Steps 1–3 of :mod:`vivae_gym.simulation` for robot rows ``i < len(actions)`` of ``state``.

    ``actions`` (N, 2) are clipped to [-1, 1]; if any is not finite, nothing is changed and the
    result is False (a NaN velocity would poison the physics space). ``state`` rows are
    ``[angle, x, y, vx, vy, ω]`` (updated in place); ``previous_speed`` gets this step's ``|v|``
    before thrust (the next step's ``v_prev``); ``damping`` is each robot's stale velocity
    factor ``1 - D/m`` and ``angular_factor`` the robots' ``1 - R/I`` (:mod:`vivae_gym.damping`).
    """
    n = actions.shape[0]
    for i in range(n):
        if not (math.isfinite(actions[i, 0]) and math.isfinite(actions[i, 1])):
            return False
    for i in range(n):
        left = min(max(np.float64(actions[i, 0]), -1.0), 1.0)
        right = min(max(np.float64(actions[i, 1]), -1.0), 1.0)
        vx, vy = state[i, 3], state[i, 4]
        speed = complex_abs(vx, vy)
        thrust, turn = control(law, left, right, previous_speed[i], max_speed)
        previous_speed[i] = speed
        vx, vy = thrust_velocity(vx, vy, rotation[i], thrust, speed, max_speed)
        f = damping[i]
        state[i, 3] = vx * f - vy * 0.0  # v · (f + 0i), as numpy multiplies complex by real
        state[i, 4] = vx * 0.0 + vy * f
        state[i, 5] = (state[i, 5] + turn) * angular_factor
    return True


@njit(cache=True, nogil=True)
def pose(state: np.ndarray, origin: np.ndarray, position: np.ndarray, rotation: np.ndarray) -> None:
    """Local ``position`` of every body and ``rotation`` (``exp(i·angle)``) of every robot."""
    for b in range(position.shape[0]):
        position[b, 0] = state[b, 1] - origin[b, 0]
        position[b, 1] = state[b, 2] - origin[b, 1]
    for i in range(rotation.shape[0]):
        rotation[i] = rotation_of(state[i, 0])


@njit(cache=True, nogil=True)
def read_probes(
    position: np.ndarray, rotation: np.ndarray, probes: Probes, memory: np.ndarray, own: np.ndarray
) -> None:
    """Every robot's probes at its pose: a reading where there is one (NaN keeps ``memory``).

    Probe 0 is the robot's own cell, whose value (its velocity factor) goes to ``own``.
    ``probes`` is ``(offsets, shifts, cells, width)``: the probes' complex mountings and
    padding/layer shifts, and the flat padded raster stack of
    :class:`vivae_gym.lookup.PaddedRaster` with its row width.
    """
    offsets, shifts, cells, width = probes
    last = cells.shape[0] - 1
    for i in range(rotation.shape[0]):
        c, s = rotation[i].real, rotation[i].imag
        x, y = position[i, 0], position[i, 1]
        for p in range(offsets.shape[0]):
            px, py = complex_mul(offsets[p].real, offsets[p].imag, c, s)
            px = px + shifts[p].real + x
            py = py + shifts[p].imag + y
            index = int(py) * width + int(px)  # truncation of padded (positive) coordinates
            value = cells[min(max(index, 0), last)]
            if p == 0:
                own[i] = value
            elif value == value:
                memory[i, p - 1] = value


@njit(cache=True, nogil=True)
def after_physics(
    state: np.ndarray,
    origin: np.ndarray,
    position: np.ndarray,
    previous: np.ndarray,
    rotation: np.ndarray,
    probes: Probes,
    memory: np.ndarray,
    own: np.ndarray,
    odometer: np.ndarray,
    unit: float,
    progress: np.ndarray,
) -> None:
    """Step 4's aftermath: :func:`pose`, :func:`read_probes`, and each robot's distance moved
    since ``previous`` (its local position before the step), added to ``odometer`` and, divided
    by ``unit`` (the distance at top speed), written to ``progress`` (the reward)."""
    pose(state, origin, position, rotation)
    read_probes(position, rotation, probes, memory, own)
    for i in range(progress.shape[0]):
        distance = complex_abs(position[i, 0] - previous[i, 0], position[i, 1] - previous[i, 1])
        odometer[i] += distance
        progress[i] = distance / unit


@njit(cache=True, nogil=True)
def count_first_contacts(
    records: np.ndarray, ids_sorted: np.ndarray, order: np.ndarray, counts: np.ndarray
) -> int:
    """Add to ``counts[r]`` the contacts robot r began this step; returns how many there were.

    ``records`` rows are pymunk's ``[body a id, body b id, first contact]``; ``ids_sorted`` are
    the robots' body ids in increasing order and ``order[k]`` the robot whose id is
    ``ids_sorted[k]``. Bodies that are not robots (obstacles, walls) are skipped.
    """
    last = ids_sorted.shape[0] - 1
    total = 0
    for row in range(records.shape[0]):
        if records[row, 2] == 0:
            continue
        for side in range(2):
            body = records[row, side]
            k = min(np.searchsorted(ids_sorted, body), last)
            if ids_sorted[k] == body:
                counts[order[k]] += 1
                total += 1
    return total
