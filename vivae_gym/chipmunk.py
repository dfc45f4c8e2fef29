"""What the world reads of chipmunk beyond pymunk's public API, in one place.

Three things, each checked against the pymunk it runs on:

* **Stepping many spaces at native speed.** Every arena has a pymunk space of its own (see
  :mod:`vivae_gym.world` for why), so a step of N arenas is N ``cpSpaceStep`` calls, and
  reading and writing their bodies N calls more each. From Python each call costs ~1 µs of
  interpreter and cffi overhead, more than chipmunk spends on a small arena; here they are
  loops compiled by numba that call chipmunk's C functions through their addresses
  (:class:`Spaces`). The loops inline nothing from another file, so numba's on-disk cache,
  keyed on this file, cannot keep a stale copy; and they embed no address, so the cache holds
  across processes.
* **Bias velocities.** Chipmunk carries each body's position-correction ("bias") velocity from
  one step into the next; pymunk exposes neither it nor a way to copy it, and a copied world
  must carry it (:func:`bias_velocities`), a teleported body lose it
  (:func:`clear_bias_velocities`). It is read from ``cpBody``'s memory at the offsets of
  :data:`LAYOUT`, which :func:`check_layout` verifies against the fields pymunk does expose and
  refuses loudly on a pymunk laid out otherwise.
* **Shape numbers.** Chipmunk numbers each shape a space adds with the space's counter and keys
  contacts by those numbers; an arena renewed at a reset re-adds its shapes numbered as when it
  was built (:func:`readd_shapes`), the counter found by probing a space
  (:func:`shape_counter_slot`).

The pymunk versions this was checked on are the range ``pyproject.toml`` allows.
"""

# pymunk.batch's ffi and lib (its cffi module) are chipmunk's C API: reading them is this
# module's purpose, and pymunk does not list them in its exports
# pyright: reportPrivateImportUsage=false

from __future__ import annotations

import functools
import math
from collections.abc import Iterable, Sequence

import numpy as np
import pymunk
import pymunk.batch as pb
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

CONTACT_FIELDS = (
    pb.ArbiterFields.BODY_A_ID | pb.ArbiterFields.BODY_B_ID | pb.ArbiterFields.IS_FIRST_CONTACT
)
#: Doubles of ``cpBody`` from its start to each field: two function pointers, m, m_inv, i,
#: i_inv, cog (2), p (2), v (2), f (2), a, w, t, the transform (6), the user data pointer, then
#: v_bias (2) and w_bias.
LAYOUT = {"i": 4, "p": 8, "v": 10, "a": 14, "w": 15, "transform": 17, "bias": 24}


# ---------------------------------------------------------------------- bias velocities
def _body_doubles(body: pymunk.Body):
    return pb.ffi.cast("double *", body._body)


@functools.cache
def layout_matches(layout: tuple[tuple[str, int], ...] = tuple(LAYOUT.items())) -> bool:
    """Whether ``cpBody`` is laid out as ``layout`` says.

    Probed on a body whose fields are set through pymunk's API, then on one overlapping a wall
    after one step (so that it carries a bias velocity): the position update chipmunk then
    makes, ``p + (v + v_bias)·dt`` and ``a + (w + w_bias)·dt``, must be what the bias read at
    ``layout`` predicts, and must leave it zero.
    """
    offsets = dict(layout)
    probe = pymunk.Body(2.0, 3.0)
    probe.position, probe.velocity = (11.5, -12.25), (1.5, -2.5)
    probe.angle, probe.angular_velocity = 0.75, 0.125
    d = _body_doubles(probe)
    c, s = math.cos(0.75), math.sin(0.75)
    expected = {
        "i": (3.0,),
        "p": (11.5, -12.25),
        "v": (1.5, -2.5),
        "a": (0.75,),
        "w": (0.125,),
        "transform": (c, s, -s, c, 11.5, -12.25),
    }
    if any(
        abs(d[offsets[field] + k] - v) > 1e-12
        for field, values in expected.items()
        for k, v in enumerate(values)
    ):
        return False
    space = pymunk.Space()
    wall = pymunk.Poly.create_box(space.static_body, (100.0, 10.0))
    body = pymunk.Body(1.0, 10.0)
    body.position, body.angle = (3.0, 8.0), 0.1  # half inside the wall: contact, and a push
    space.add(wall, body, pymunk.Poly.create_box(body, (10.0, 10.0)))
    space.step(0.1)
    d = _body_doubles(body)
    at, dt = offsets["bias"], 0.25
    bias = (d[at], d[at + 1], d[at + 2])
    if not any(bias):
        return False
    (x, y), (vx, vy), a, w = body.position, body.velocity, body.angle, body.angular_velocity
    pymunk.Body.update_position(body, dt)
    after = (body.position.x, body.position.y, body.angle)
    predicted = (x + (vx + bias[0]) * dt, y + (vy + bias[1]) * dt, a + (w + bias[2]) * dt)
    return after == predicted and (d[at], d[at + 1], d[at + 2]) == (0.0, 0.0, 0.0)


def check_layout(layout: dict[str, int] = LAYOUT) -> None:
    """Refuse to touch ``cpBody`` memory unless it is laid out as ``layout`` says."""
    if not layout_matches(tuple(layout.items())):
        raise RuntimeError(
            f"pymunk {pymunk.version}: its cpBody is not laid out as vivae_gym expects, so a "
            "ViVAE world cannot read its bias velocities to copy itself exactly; install a "
            "pymunk in the range vivae-hyper's pyproject.toml allows"
        )


def bias_velocities(bodies: Sequence[pymunk.Body]) -> np.ndarray:
    """(B, 3) contact-correction velocities [vx, vy, ω] each body carries into its next step."""
    check_layout()
    at = LAYOUT["bias"]
    out = np.empty((len(bodies), 3))
    for row, body in zip(out, bodies, strict=True):
        d = _body_doubles(body)
        row[:] = d[at], d[at + 1], d[at + 2]
    return out


def set_bias_velocities(bodies: Sequence[pymunk.Body], bias: np.ndarray) -> None:
    """Give ``bodies`` the bias velocities :func:`bias_velocities` read."""
    check_layout()
    at = LAYOUT["bias"]
    for body, (vx, vy, w) in zip(bodies, np.asarray(bias).tolist(), strict=True):
        d = _body_doubles(body)
        d[at], d[at + 1], d[at + 2] = vx, vy, w


def clear_bias_velocities(bodies: Iterable[pymunk.Body]) -> None:
    """Forget the bias velocities ``bodies`` would carry into their next step.

    Chipmunk's position update spends a body's bias velocity, ``p + (v + v_bias)·dt``, and then
    zeroes it: an update over dt = 0 moves nothing and clears it (through pymunk's API, so this
    needs no :data:`LAYOUT`).
    """
    for body in bodies:
        pymunk.Body.update_position(body, 0.0)


#: Words of ``cpSpace`` searched for its shape counter (the struct is longer than this).
_SPACE_WORDS = 24


@functools.cache
def shape_counter_slot() -> int | None:
    """Where ``cpSpace`` keeps ``shapeIDCounter`` (in pointer-sized words from its start), or
    None if no single word counts the shapes added. Chipmunk numbers each shape it adds with
    this counter (its ``hashid``), and keys contacts by those numbers."""
    space = pymunk.Space()
    words = pb.ffi.cast("uintptr_t *", space._space)
    candidates = set(range(_SPACE_WORDS))
    shapes = [pymunk.Circle(space.static_body, 1.0) for _ in range(5)]
    for count, shape in enumerate(shapes, 1):
        space.add(shape)
        candidates = {i for i in candidates if words[i] == count}
    space.remove(shapes[0])  # removing a shape does not turn the counter back
    candidates = {i for i in candidates if words[i] == len(shapes)}
    return candidates.pop() if len(candidates) == 1 else None


def readd_shapes(space: pymunk.Space, shapes: Sequence[pymunk.Shape], first_id: int) -> None:
    """Take ``shapes`` out of ``space`` and put them back in this order, numbered from
    ``first_id`` as when they were first added (so that contacts keep their keys, and a copy
    of the space, which pymunk numbers in the order of adding, numbers them alike).

    In chipmunk only: pymunk's own bookkeeping (which shapes a space holds) is the same before
    and after.
    """
    slot = shape_counter_slot()
    if slot is None:  # pragma: no cover - a pymunk whose cpSpace differs from 7.x's
        raise RuntimeError(
            f"pymunk {pymunk.version}: cannot find cpSpace's shape counter, so a ViVAE arena "
            "cannot be reset to the state it was built in; install a pymunk in the range "
            "vivae-hyper's pyproject.toml allows"
        )
    remove, add, handle = pb.lib.cpSpaceRemoveShape, pb.lib.cpSpaceAddShape, space._space
    for shape in shapes:
        remove(handle, shape._shape)
    pb.ffi.cast("uintptr_t *", handle)[slot] = first_id
    for shape in shapes:
        add(handle, shape._shape)


# ---------------------------------------------------------------------- native loops
@intrinsic
def _load(typingctx, address, index):  # noqa: ARG001 - numba's intrinsic signature
    """The double at ``address + 8·index``."""
    if not (isinstance(address, types.Integer) and isinstance(index, types.Integer)):
        return None

    def codegen(context, builder, sig, args):
        pointer = builder.inttoptr(args[0], ir.DoubleType().as_pointer())
        return builder.load(builder.gep(pointer, [args[1]]))

    return types.float64(address, index), codegen


@intrinsic
def _store(typingctx, address, index, value):  # noqa: ARG001 - numba's intrinsic signature
    """Write the double ``value`` at ``address + 8·index``."""
    if not (isinstance(address, types.Integer) and isinstance(index, types.Integer)):
        return None
    if not isinstance(value, types.Float):
        return None

    def codegen(context, builder, sig, args):
        pointer = builder.inttoptr(args[0], ir.DoubleType().as_pointer())
        builder.store(args[2], builder.gep(pointer, [args[1]]))
        return context.get_dummy_value()

    return types.void(address, index, value), codegen


@intrinsic
def _call3(typingctx, fn, a, b, c):  # noqa: ARG001 - numba's intrinsic signature
    """``fn(a, b, c)`` for a C function ``void fn(void *, void *, void *)`` at address ``fn``."""
    if not all(isinstance(t, types.Integer) for t in (fn, a, b, c)):
        return None

    def codegen(context, builder, sig, args):
        pointer = ir.IntType(8).as_pointer()
        function = ir.FunctionType(ir.VoidType(), [pointer, pointer, pointer])
        target = builder.inttoptr(args[0], function.as_pointer())
        builder.call(target, [builder.inttoptr(v, pointer) for v in args[1:]])
        return context.get_dummy_value()

    return types.void(fn, a, b, c), codegen


@intrinsic
def _call_step(typingctx, fn, space, dt):  # noqa: ARG001 - numba's intrinsic signature
    """``fn(space, dt)`` for ``void cpSpaceStep(cpSpace *, double)`` at address ``fn``."""
    if not (isinstance(fn, types.Integer) and isinstance(space, types.Integer)):
        return None
    if not isinstance(dt, types.Float):
        return None

    def codegen(context, builder, sig, args):
        pointer = ir.IntType(8).as_pointer()
        function = ir.FunctionType(ir.VoidType(), [pointer, ir.DoubleType()])
        target = builder.inttoptr(args[0], function.as_pointer())
        builder.call(target, [builder.inttoptr(args[1], pointer), args[2]])
        return context.get_dummy_value()

    return types.void(fn, space, dt), codegen


_A, _P, _V, _W = LAYOUT["a"], LAYOUT["p"], LAYOUT["v"], LAYOUT["w"]


@njit(cache=True, nogil=True)
def _read(bodies, state):
    """state[i] = [a, p.x, p.y, v.x, v.y, w] of body i: what cpBodyGetAngle, ...Position,
    ...Velocity and ...AngularVelocity return (a body's position is its transform's
    translation, which chipmunk keeps equal to ``p`` for a centred body)."""
    for i in range(bodies.shape[0]):
        address = bodies[i]
        state[i, 0] = _load(address, _A)  # type: ignore[call-arg]  # numba passes typingctx
        state[i, 1] = _load(address, _P)
        state[i, 2] = _load(address, _P + 1)
        state[i, 3] = _load(address, _V)
        state[i, 4] = _load(address, _V + 1)
        state[i, 5] = _load(address, _W)


@njit(cache=True, nogil=True)
def _write(bodies, state, moved):
    """Give every body the velocities of ``state``, as cpBodySetVelocity and
    ...SetAngularVelocity do without sleeping; list in ``moved`` the bodies whose pose differs
    from ``state`` (chipmunk must recompute their transforms) and return how many."""
    count = 0
    for i in range(bodies.shape[0]):
        address = bodies[i]
        if (
            _load(address, _A) != state[i, 0]  # type: ignore[call-arg]  # numba passes typingctx
            or _load(address, _P) != state[i, 1]  # type: ignore[call-arg]  # numba passes typingctx
            or _load(address, _P + 1) != state[i, 2]  # type: ignore[call-arg]  # numba passes typingctx
        ):
            moved[count] = i
            count += 1
        _store(address, _V, state[i, 3])
        _store(address, _V + 1, state[i, 4])
        _store(address, _W, state[i, 5])
    return count


@njit(cache=True, nogil=True)
def _each(each_fn, spaces, iterator, data):
    """``each_fn(space, iterator, data)`` for every space, in order (one shared ``data``)."""
    for k in range(spaces.shape[0]):
        _call3(each_fn, spaces[k], iterator, data)  # type: ignore[call-arg]  # numba passes typingctx


@njit(cache=True, nogil=True)
def _step(step_fn, spaces, dt):
    for k in range(spaces.shape[0]):
        _call_step(step_fn, spaces[k], dt)  # type: ignore[call-arg]  # numba passes typingctx


def _address(cdata) -> int:
    return int(pb.ffi.cast("uintptr_t", cdata))


class Spaces:
    """Step, read and write the bodies of many pymunk spaces as if they were one.

    ``bodies`` (dynamic, in any order) is the order of the ``state`` arrays :meth:`read` fills
    and :meth:`write` applies: one row [angle, x, y, vx, vy, ω] per body. Velocities are
    written straight into ``cpBody`` (what chipmunk's setters do when bodies never sleep);
    a body whose pose changed goes through pymunk's setters, which recompute its transform.
    Falls back to pymunk's API body by body if chipmunk is laid out otherwise than expected.
    """

    def __init__(self, spaces: Sequence[pymunk.Space], bodies: Sequence[pymunk.Body]) -> None:
        self.spaces = list(spaces)
        self.bodies = list(bodies)
        self._moved = np.zeros(len(self.bodies), dtype=np.intp)
        self._contact_buffer = pb.Buffer()
        self._contact_view: np.ndarray | None = None
        self._contact_capacity = -1
        self.fast = layout_matches()
        if not self.fast:  # pragma: no cover - a pymunk whose cpBody differs from 7.x's
            return
        ffi, lib = pb.ffi, pb.lib
        self._spaces = np.array([_address(s._space) for s in self.spaces], dtype=np.uintp)
        self._bodies = np.array([_address(b._body) for b in self.bodies], dtype=np.uintp)
        data = ffi.new("pmBatchedData *")
        data.fields = CONTACT_FIELDS.value
        data.floatArray = self._contact_buffer._float_arr
        data.intArray = self._contact_buffer._int_arr
        self._contact_data = data  # kept alive: chipmunk writes through it
        self._contact_args = (
            _address(ffi.addressof(lib, "pmSpaceArbiterIteratorFuncBatched")),
            _address(data),
        )
        self._each_arbiter = _address(ffi.addressof(lib, "cpSpaceEachCachedArbiter"))
        self._space_step = _address(ffi.addressof(lib, "cpSpaceStep"))

    def read(self, state: np.ndarray) -> None:
        """Fill ``state`` from the bodies."""
        if self.fast:
            _read(self._bodies, state)
            return
        for row, body in zip(state, self.bodies, strict=True):  # pragma: no cover
            row[:] = (body.angle, *body.position, *body.velocity, body.angular_velocity)

    def write(self, state: np.ndarray) -> None:
        """Apply ``state`` (poses and velocities) to the bodies."""
        if self.fast:
            moved = self._moved[: _write(self._bodies, state, self._moved)]
        else:  # pragma: no cover
            moved = np.arange(len(self.bodies))
        for i in moved.tolist():
            body, (angle, x, y, vx, vy, w) = self.bodies[i], state[i].tolist()
            body.angle = angle  # first: the angle moves the origin of an off-centre body
            body.position = (x, y)
            if not self.fast:  # pragma: no cover
                body.velocity, body.angular_velocity = (vx, vy), w

    def step(self, dt: float) -> None:
        """One ``cpSpaceStep`` of every space (without pymunk's Python bookkeeping for
        callbacks and deferred adds, neither of which the world uses)."""
        if self.fast:
            _step(self._space_step, self._spaces, float(dt))
            return
        for space in self.spaces:  # pragma: no cover
            space.step(dt)

    def contacts(self) -> np.ndarray | None:
        """(M, 3) records [body a id, body b id, first contact] of touching pairs, or None."""
        buffer = self._contact_buffer
        if not self.fast:  # pragma: no cover
            buffer.clear()
            for space in self.spaces:
                pb.get_space_arbiters(space, CONTACT_FIELDS, buffer)
            ints = np.frombuffer(buffer.int_buf(), dtype=np.uintp)
            return ints.reshape(-1, 3) if ints.size else None
        array = buffer._int_arr
        array.num = 0
        _each(self._each_arbiter, self._spaces, *self._contact_args)
        num = array.num
        if num == 0:
            return None
        if array.max != self._contact_capacity:  # (re)allocated: view its whole capacity once
            view = np.frombuffer(pb.ffi.buffer(array.arr, 8 * array.max), dtype=np.uintp)
            self._contact_view = view[: array.max // 3 * 3].reshape(-1, 3)
            self._contact_capacity = array.max
        return self._contact_view[: num // 3]  # type: ignore[index]
