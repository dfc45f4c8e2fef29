"""What the world reads of chipmunk beyond pymunk's public API, in one place.

Four things, each checked against the pymunk it runs on:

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

* **Free motion.** Most robot-steps are a robot driving over road or grass, touching nothing:
  for an arena in which nothing can touch, ``cpSpaceStep`` only moves the bodies and counts
  its stamps. :meth:`Spaces.step` makes such steps itself (:func:`_free_step`), with chipmunk's
  own position update and the same bits everywhere else, and calls ``cpSpaceStep`` only for the
  arenas where a contact is possible: one that holds a cached contact (chipmunk keeps one for
  ``collisionPersistence`` steps after the last touch, and warm-starts from it), or where a
  shape's box after the position update would leave its bounding-box tree leaf's (chipmunk
  would reinsert it) or touch another shape's box (chipmunk would collide the pair). Then the
  tree, its pairs and their cached features are left as a full step leaves them, whatever the
  bodies' order in the tree. It reads ``cpSpace``, ``cpBBTree``, its nodes and more of
  ``cpBody`` at offsets :func:`free_layout_matches` verifies, and steps every arena in full on
  a pymunk laid out otherwise. What a free step leaves behind: the space's and tree's stamps
  and time step until something reads them (:meth:`Spaces.catch_up`), and each shape's cached
  box and transformed vertices, which chipmunk recomputes first thing in a step and nothing
  between steps reads.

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


# ---------------------------------------------------------------------- free motion lore
#: Doubles (8-byte words) of ``cpBody`` the free-motion step reads beyond :data:`LAYOUT`: its two
#: integration function pointers, m_inv, i_inv, the centre of gravity, force and torque.
BODY_EXTRA = {"velocity_func": 0, "position_func": 1, "m_inv": 3, "i_inv": 5, "cog": 6, "f": 12}
BODY_EXTRA_T = 16
#: Words of ``cpSpace`` from its start: gravity (2), damping, sleepTimeThreshold,
#: collisionPersistence and stamp (32-bit counters in a word each), curr_dt, then the dynamic
#: shapes' bounding-box tree and the constraint, arbiter and cached-arbiter collections.
SPACE_LAYOUT = {
    "gravity": 1,
    "damping": 3,
    "sleep": 5,
    "persistence": 8,
    "stamp": 10,
    "curr_dt": 11,
    "dynamic_shapes": 18,
    "constraints": 19,
    "arbiters": 20,
    "cached_arbiters": 22,
}
#: Words of ``cpBBTree`` (its root node and its 32-bit stamp; pymunk 7's tree holds one word
#: more before its root than Chipmunk 7.0's) and of a tree node (the shape of a
#: leaf, NULL in an inner node; its bounding box l, b, r, t; an inner node's two children).
TREE_LAYOUT = {"root": 7, "stamp": 11}
NODE_LAYOUT = {"obj": 0, "bb": 1, "a": 6, "b": 7}


def _words(cdata):
    return pb.ffi.cast("uintptr_t *", cdata)


def _functions(body: pymunk.Body) -> tuple[int, int]:
    """A body's velocity and position update functions (chipmunk's own unless replaced)."""
    words = _words(body._body)
    return words[BODY_EXTRA["velocity_func"]], words[BODY_EXTRA["position_func"]]


def _probe_arena() -> tuple[pymunk.Space, list[pymunk.Body], list[pymunk.Poly], pymunk.Poly]:
    """A space with a wall and two free boxes: what :func:`free_layout_matches` probes."""
    space = pymunk.Space()
    space.gravity, space.damping = (0.0, 0.0), 1.0
    space.sleep_time_threshold, space.collision_persistence = 7.5, 5
    wall = pymunk.Poly.create_box(space.static_body, (10.0, 10.0))
    space.add(wall)
    bodies, boxes = [], []
    for x in (100.0, 200.0):
        body = pymunk.Body(2.0, 3.0)
        body.position, body.velocity = (x, 50.0), (6.0, -3.0)
        box = pymunk.Poly.create_box(body, (4.0, 4.0))
        space.add(body, box)
        bodies.append(body)
        boxes.append(box)
    bodies[0].force, bodies[0].torque = (0.5, 0.25), 0.125
    return space, bodies, boxes, wall


def _u32(address: int, word: int) -> int:
    """The 32-bit counter at the start of word ``word`` of ``address``."""
    return int(pb.ffi.cast("unsigned int *", address)[2 * word])


def _holds(node: int, box: pymunk.Shape) -> bool:
    """Whether tree node ``node`` is the leaf of ``box``, its bounding box around the shape's."""
    doubles, at, bb = pb.ffi.cast("double *", node), NODE_LAYOUT["bb"], box.bb
    return _words(pb.ffi.cast("void *", node))[NODE_LAYOUT["obj"]] == _address(box._shape) and (
        doubles[at] <= bb.left
        and doubles[at + 1] <= bb.bottom
        and doubles[at + 2] >= bb.right
        and doubles[at + 3] >= bb.top
    )


def _counts(space: pymunk.Space, names: Sequence[str]) -> list[int]:
    """How many items the space's collections ``names`` (of :data:`SPACE_LAYOUT`) hold."""
    words = _words(space._space)
    return [_u32(words[SPACE_LAYOUT[name]], 0) for name in names]


def _body_extra_matches(body: pymunk.Body) -> bool:
    """Whether :data:`BODY_EXTRA` finds the probe body's numbers and chipmunk's functions."""
    d, at = _body_doubles(body), BODY_EXTRA
    numbers = (d[at["m_inv"]], d[at["i_inv"]], d[at["cog"]], d[at["cog"] + 1])
    forces = (d[at["f"]], d[at["f"] + 1], d[BODY_EXTRA_T])
    functions = _functions(body)
    return (
        numbers == (0.5, 1 / 3.0, 0.0, 0.0)
        and forces == (0.5, 0.25, 0.125)
        and functions == _functions(pymunk.Body(1.0, 1.0))
        and 0 not in functions
    )


@functools.cache
def free_layout_matches() -> bool:
    """Whether ``cpSpace``, ``cpBBTree``, its nodes and ``cpBody`` hold what the free-motion
    step reads where :data:`SPACE_LAYOUT`, :data:`TREE_LAYOUT`, :data:`NODE_LAYOUT` and
    :data:`BODY_EXTRA` say, probed against what pymunk sets and exposes: a space's settings,
    its counter and the tree's after three steps, its time step, the tree's two leaves under
    its root holding the two boxes' shapes, the collections empty and then holding a contact."""
    if not layout_matches():
        return False
    space, bodies, boxes, wall = _probe_arena()
    words, doubles, at = _words(space._space), pb.ffi.cast("double *", space._space), SPACE_LAYOUT
    settings = (doubles[at["gravity"]], doubles[at["damping"]], doubles[at["sleep"]])
    if settings != (0.0, 1.0, 7.5) or _u32(words, at["persistence"]) != 5:
        return False
    if not _body_extra_matches(bodies[0]):
        return False
    tree = words[at["dynamic_shapes"]]
    stamps = [_u32(tree, TREE_LAYOUT["stamp"])]
    for _ in range(3):
        space.step(0.125)
        stamps.append(_u32(tree, TREE_LAYOUT["stamp"]))
    if _u32(words, at["stamp"]) != 3 or doubles[at["curr_dt"]] != space.current_time_step:
        return False
    if np.diff(stamps).tolist() != [1, 1, 1]:
        return False
    root = _words(pb.ffi.cast("void *", tree))[TREE_LAYOUT["root"]]
    node = _words(pb.ffi.cast("void *", root))
    children = {node[NODE_LAYOUT["a"]], node[NODE_LAYOUT["b"]]}
    if node[NODE_LAYOUT["obj"]] != 0 or len(children) != 2:
        return False
    if not all(any(_holds(child, box) for child in children) for box in boxes):
        return False
    if _counts(space, ("constraints", "arbiters", "cached_arbiters")) != [0, 0, 0]:
        return False
    bodies[0].position, bodies[0].velocity = space.static_body.position, (0.0, 0.0)
    space.reindex_shapes_for_body(bodies[0])
    space.step(0.125)
    return _counts(space, ("constraints", "arbiters", "cached_arbiters")) == [0, 1, 1]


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


def _int_field(builder, address, word, bits: int):
    """An LLVM pointer to the ``bits``-bit integer at the start of word ``word`` of ``address``."""
    words = builder.inttoptr(address, ir.IntType(64).as_pointer())
    return builder.bitcast(builder.gep(words, [word]), ir.IntType(bits).as_pointer())


@intrinsic
def _load_word(typingctx, address, word):  # noqa: ARG001 - numba's intrinsic signature
    """The pointer-sized unsigned integer at ``address + 8·word``, or with ``_load_u32`` the
    32-bit one at its start (widened)."""
    if not all(isinstance(t, types.Integer) for t in (address, word)):
        return None
    return types.uint64(address, word), lambda context, builder, sig, args: builder.load(
        _int_field(builder, args[0], args[1], 64)
    )


@intrinsic
def _load_u32(typingctx, address, word):  # noqa: ARG001 - numba's intrinsic signature
    if not all(isinstance(t, types.Integer) for t in (address, word)):
        return None
    return types.uint64(address, word), lambda context, builder, sig, args: builder.zext(
        builder.load(_int_field(builder, args[0], args[1], 32)), ir.IntType(64)
    )


@intrinsic
def _store_u32(typingctx, address, word, value):  # noqa: ARG001 - numba's intrinsic signature
    """Write the low 32 bits of ``value`` at the start of word ``word`` of ``address``."""
    if not all(isinstance(t, types.Integer) for t in (address, word, value)):
        return None

    def codegen(context, builder, sig, args):
        field = _int_field(builder, args[0], args[1], 32)
        builder.store(builder.trunc(args[2], ir.IntType(32)), field)
        return context.get_dummy_value()

    return types.void(address, word, value), codegen


_A, _P, _V, _W = LAYOUT["a"], LAYOUT["p"], LAYOUT["v"], LAYOUT["w"]
_BIAS, _F, _T = LAYOUT["bias"], BODY_EXTRA["f"], BODY_EXTRA_T
_M_INV, _I_INV = BODY_EXTRA["m_inv"], BODY_EXTRA["i_inv"]
_VELOCITY_FUNC, _POSITION_FUNC = BODY_EXTRA["velocity_func"], BODY_EXTRA["position_func"]
_STAMP, _CURR_DT = SPACE_LAYOUT["stamp"], SPACE_LAYOUT["curr_dt"]
_ROOT, _TREE_STAMP = TREE_LAYOUT["root"], TREE_LAYOUT["stamp"]
_OBJ, _BB, _CHILD_A, _CHILD_B = (
    NODE_LAYOUT["obj"],
    NODE_LAYOUT["bb"],
    NODE_LAYOUT["a"],
    NODE_LAYOUT["b"],
)
#: Room (px) around a predicted bounding box: far more than the last-bit difference between our
#: prediction of a shape's box and chipmunk's (~1e-10 px at the arenas' 2**20 px coordinates).
FREE_MARGIN = 1e-6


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


@njit(cache=True, nogil=True)
def _bodies_free(bodies, first, last, functions):
    """Whether bodies ``first..last-1`` are chipmunk's plain bodies: its own update functions
    (``functions``: velocity, position), and no force or torque to apply."""
    for i in range(first, last):
        address = bodies[i]
        if (
            _load_word(address, _VELOCITY_FUNC) != functions[0]  # type: ignore[call-arg]  # numba passes typingctx
            or _load_word(address, _POSITION_FUNC) != functions[1]  # type: ignore[call-arg]  # numba passes typingctx
            or _load(address, _F) != 0.0  # type: ignore[call-arg]  # numba passes typingctx
            or _load(address, _F + 1) != 0.0  # type: ignore[call-arg]  # numba passes typingctx
            or _load(address, _T) != 0.0  # type: ignore[call-arg]  # numba passes typingctx
        ):
            return False
    return True


@njit(cache=True, nogil=True)
def _predict_boxes(body_of_shape, first, last, dt, vertices, vertex_start, radius, boxes):
    """Each shape's bounding box after the position update, ``FREE_MARGIN`` wider on each
    side: boxes[j - first] = [l, b, r, t] for shapes ``first..last-1`` (vertices in body
    coordinates, a circle's one vertex its centre)."""
    for j in range(first, last):
        address = body_of_shape[j]
        angle = _load(address, _A) + (_load(address, _W) + _load(address, _BIAS + 2)) * dt  # type: ignore[call-arg]  # numba passes typingctx
        x = _load(address, _P) + (_load(address, _V) + _load(address, _BIAS)) * dt
        y = _load(address, _P + 1) + (_load(address, _V + 1) + _load(address, _BIAS + 1)) * dt
        c, s = math.cos(angle), math.sin(angle)
        left, bottom, right, top = math.inf, math.inf, -math.inf, -math.inf
        for v in range(vertex_start[j], vertex_start[j + 1]):
            vx, vy = vertices[v, 0], vertices[v, 1]
            px, py = c * vx - s * vy + x, s * vx + c * vy + y
            left, right = min(left, px), max(right, px)
            bottom, top = min(bottom, py), max(top, py)
        grow = radius[j] + FREE_MARGIN
        row = j - first
        boxes[row, 0], boxes[row, 1] = left - grow, bottom - grow
        boxes[row, 2], boxes[row, 3] = right + grow, top + grow


@njit(cache=True, nogil=True)
def _overlap(a, i, b, k):
    """Whether boxes ``a[i]`` and ``b[k]`` ([l, b, r, t]) overlap, as ``cpBBIntersects``."""
    return a[i, 0] <= b[k, 2] and b[k, 0] <= a[i, 2] and a[i, 1] <= b[k, 3] and b[k, 1] <= a[i, 3]


@njit(cache=True, nogil=True)
def _observe(collections, tree, shapes, first, last, leaf_boxes, stack):
    """Whether the space is quiet: no constraint, arbiter or cached contact (the counts of its
    ``collections``), and its tree's leaves exactly shapes ``first..last-1``, whose leaves'
    boxes it copies to rows ``first..last-1`` of ``leaf_boxes``. Read after every full step:
    nothing but a full step changes them (or a renewal, after which they are read too)."""
    for c in range(collections.shape[0]):
        if _load_u32(collections[c], 0) != 0:  # type: ignore[call-arg]  # numba passes typingctx
            return False
    stack[0] = _load_word(tree, _ROOT)  # type: ignore[call-arg]  # numba passes typingctx
    top, leaves = (1, 0) if stack[0] != 0 else (0, 0)
    while top:
        top -= 1
        node = stack[top]
        shape = _load_word(node, _OBJ)
        if shape == 0:  # an inner node
            if top + 2 > stack.shape[0]:
                return False
            stack[top] = _load_word(node, _CHILD_A)
            stack[top + 1] = _load_word(node, _CHILD_B)
            top += 2
            continue
        j = first
        while j < last and shapes[j] != shape:
            j += 1
        if j == last:
            return False
        for side in range(4):
            leaf_boxes[j, side] = _load(node, _BB + side)
        leaves += 1
    return leaves == last - first


@njit(cache=True, nogil=True)
def _inside(leaf_boxes, first, last, boxes):
    """Whether every predicted box lies in its shape's leaf box (so that no leaf is
    reinserted), as ``cpBBContainsBB``."""
    for j in range(first, last):
        row = j - first
        if not (
            leaf_boxes[j, 0] <= boxes[row, 0]
            and leaf_boxes[j, 1] <= boxes[row, 1]
            and leaf_boxes[j, 2] >= boxes[row, 2]
            and leaf_boxes[j, 3] >= boxes[row, 3]
        ):
            return False
    return True


@njit(cache=True, nogil=True)
def _boxes_apart(boxes, count, owner, first, statics, static_first, static_last):
    """Whether no predicted box touches a static shape's box (rows ``static_first`` to
    ``static_last - 1`` of ``statics``) or another body's box."""
    for j in range(count):
        for k in range(static_first, static_last):
            if _overlap(boxes, j, statics, k):
                return False
        for i in range(j):
            if owner[first + i] != owner[first + j] and _overlap(boxes, i, boxes, j):
                return False
    return True


@njit(cache=True, nogil=True)
def _integrate(bodies, first, last, dt):
    """One ``cpSpaceStep`` of a space in which nothing can touch: what it does then, field by
    field. Each body's own position update (chipmunk's function, through the body's pointer);
    the velocity update ``v·damping + (g + f·m_inv)·dt`` with damping 1, no gravity and no
    force (:func:`_bodies_free`): ``v + 0.0``, as chipmunk rounds it however it was compiled;
    forces cleared. The space's and its tree's stamps and time step wait (:func:`_catch_up`)."""
    for i in range(first, last):
        address = bodies[i]
        _call_step(_load_word(address, _POSITION_FUNC), address, dt)  # type: ignore[call-arg]  # numba passes typingctx
        for axis in range(2):
            v = _load(address, _V + axis)
            force = _load(address, _F + axis) * _load(address, _M_INV)
            _store(address, _V + axis, v * 1.0 + (0.0 + force) * dt)
            _store(address, _F + axis, 0.0)
        w = _load(address, _W)
        torque = _load(address, _T) * _load(address, _I_INV)
        _store(address, _W, w * 1.0 + torque * dt)
        _store(address, _T, 0.0)


@njit(cache=True, nogil=True)
def _catch_up(space, tree, lag, dt):
    """Count the space's and its tree's stamps on by the ``lag`` steps :func:`_integrate` made
    (the tree counts only while it holds a shape, as its reindexing does) and record their
    time step ``dt``: what those full steps would have left, for what reads them next."""
    if lag == 0:
        return
    _store_u32(space, _STAMP, _load_u32(space, _STAMP) + lag)  # type: ignore[call-arg]  # numba passes typingctx
    _store(space, _CURR_DT, dt)
    if _load_word(tree, _ROOT) != 0:
        _store_u32(tree, _TREE_STAMP, _load_u32(tree, _TREE_STAMP) + lag)


@njit(cache=True, nogil=True)
def _catch_up_all(spaces, trees, lag, lag_dt, which):
    """:func:`_catch_up` of the spaces ``which`` lists."""
    for k in which:
        _catch_up(spaces[k], trees[k], lag[k], lag_dt[k])
        lag[k] = 0


@njit(cache=True, nogil=True)
def _observe_all(arena, plain, quiet, shape_address, leaf_boxes, stack, which):
    """:func:`_observe` of the spaces ``which`` lists (a space not plain is never quiet)."""
    trees, collections, _, shape_start, _ = arena
    for k in which:
        first, last = shape_start[k], shape_start[k + 1]
        seen = _observe(collections[k], trees[k], shape_address, first, last, leaf_boxes, stack)
        quiet[k] = plain[k] and seen


@njit(cache=True, nogil=True)
def _free_step(step_fn, dt, spaces, arena, watch, bodies, functions, shapes, geometry, full):
    """One step of every space: ``cpSpaceStep`` where something may touch, :func:`_integrate`
    where nothing can. ``arena`` is (trees, collections, body_start, shape_start,
    static_range); ``watch`` (plain, quiet, lag, lag_dt, leaf_boxes, boxes, stack) what is
    known of each space (see :func:`free_motion_tables`); ``shapes`` (shape addresses, their
    bodies' addresses, body index); ``geometry`` (vertices, vertex_start, radius, static
    boxes). ``full[k]`` says whether space k took a full step; returns how many did."""
    trees, collections, body_start, shape_start, static_range = arena
    plain, quiet, lag, lag_dt, leaf_boxes, boxes, stack = watch
    shape_address, body_of_shape, owner = shapes
    vertices, vertex_start, radius, statics = geometry
    count = 0
    for k in range(spaces.shape[0]):
        first, last = shape_start[k], shape_start[k + 1]
        if quiet[k] and _bodies_free(bodies, body_start[k], body_start[k + 1], functions):
            _predict_boxes(body_of_shape, first, last, dt, vertices, vertex_start, radius, boxes)
            if _inside(leaf_boxes, first, last, boxes) and _boxes_apart(
                boxes, last - first, owner, first, statics, static_range[k, 0], static_range[k, 1]
            ):
                _integrate(bodies, body_start[k], body_start[k + 1], dt)
                lag[k] += 1
                lag_dt[k] = dt
                full[k] = 0
                continue
        _catch_up(spaces[k], trees[k], lag[k], lag_dt[k])
        lag[k] = 0
        _call_step(step_fn, spaces[k], dt)  # type: ignore[call-arg]  # numba passes typingctx
        seen = _observe(collections[k], trees[k], shape_address, first, last, leaf_boxes, stack)
        quiet[k] = plain[k] and seen
        full[k] = 1
        count += 1
    return count


@njit(cache=True, nogil=True)
def _each_of(each_fn, spaces, which, iterator, data):
    """``each_fn(space, iterator, data)`` for every space k with ``which[k]``, in order."""
    for k in range(spaces.shape[0]):
        if which[k]:
            _call3(each_fn, spaces[k], iterator, data)  # type: ignore[call-arg]  # numba passes typingctx


def _address(cdata) -> int:
    return int(pb.ffi.cast("uintptr_t", cdata))


#: What :func:`free_motion_tables` returns: (arena, watch, bodies, functions, shapes,
#: geometry), the arrays :func:`_free_step` reads and writes.
FreeTables = tuple[
    tuple[np.ndarray, ...],
    tuple[np.ndarray, ...],
    np.ndarray,
    np.ndarray,
    tuple[np.ndarray, ...],
    tuple[np.ndarray, ...],
]
#: The most shapes an arena may have for the free-motion test (more: always a full step).
MAX_FREE_SHAPES = 64


def _space_settles_plainly(space: pymunk.Space) -> bool:
    """Whether a free step of ``space`` is what :func:`_integrate` does: no gravity, no
    damping, no sleeping, only dynamic bodies centred on their origin, shapes that are polygons
    or circles."""
    plain = space.gravity == (0.0, 0.0) and space.damping == 1.0
    plain = plain and space.sleep_time_threshold == math.inf
    bodies = space.bodies
    plain = plain and all(
        b.body_type == pymunk.Body.DYNAMIC and b.center_of_gravity == (0.0, 0.0) for b in bodies
    )
    return plain and all(isinstance(s, pymunk.Poly | pymunk.Circle) for s in space.shapes)


def _outline(shape: pymunk.Shape) -> list[tuple[float, float]]:
    """A dynamic shape's vertices in body coordinates (a circle's: its centre)."""
    if isinstance(shape, pymunk.Circle):
        return [(shape.offset.x, shape.offset.y)]
    assert isinstance(shape, pymunk.Poly), "checked by _space_settles_plainly"
    return [(v.x, v.y) for v in shape.get_vertices()]


def _static_boxes(spaces: Sequence[pymunk.Space]) -> tuple[np.ndarray, np.ndarray]:
    """The boxes of the spaces' static shapes, and each space's rows of them (spaces with the
    same static shapes, as a world's arenas, share theirs)."""
    boxes: list[tuple[float, ...]] = []
    sets: dict[tuple[tuple[float, ...], ...], tuple[int, int]] = {}
    rows = []
    for space in spaces:
        fixed = tuple(tuple(s.bb) for s in space.static_body.shapes)
        if fixed not in sets:
            sets[fixed] = (len(boxes), len(boxes) + len(fixed))
            boxes += fixed
        rows.append(sets[fixed])
    return np.array(boxes, dtype=np.float64).reshape(-1, 4), np.array(rows, dtype=np.intp)


def free_motion_tables(spaces: Sequence[pymunk.Space]) -> FreeTables:
    """What :func:`_free_step` reads of ``spaces``: (arena, watch, bodies, functions, shapes,
    geometry), see there; ``watch`` starts with no space quiet (:meth:`Spaces.observe`)."""
    words = [_words(s._space) for s in spaces]
    trees = np.array([w[SPACE_LAYOUT["dynamic_shapes"]] for w in words], dtype=np.uint64)
    names = ("constraints", "arbiters", "cached_arbiters")
    collections = np.array([[w[SPACE_LAYOUT[k]] for k in names] for w in words], dtype=np.uint64)
    bodies: list[int] = []
    body_start, shape_start, vertex_start = [0], [0], [0]
    shape_address, body_of_shape, owner, radius = [], [], [], []
    vertices: list[tuple[float, float]] = []
    plain = [_space_settles_plainly(s) for s in spaces]
    for k, space in enumerate(spaces):
        for body in space.bodies:
            for shape in body.shapes:
                vertices += _outline(shape) if plain[k] else []
                vertex_start.append(len(vertices))
                shape_address.append(_address(shape._shape))
                body_of_shape.append(_address(body._body))
                owner.append(len(bodies))
                radius.append(getattr(shape, "radius", 0.0))
            bodies.append(_address(body._body))
        body_start.append(len(bodies))
        shape_start.append(len(shape_address))
        plain[k] = plain[k] and shape_start[-1] - shape_start[-2] <= MAX_FREE_SHAPES
    statics, static_range = _static_boxes(spaces)
    arena = (trees, collections, np.array(body_start), np.array(shape_start), static_range)
    shapes = (
        np.array(shape_address, dtype=np.uint64),
        np.array(body_of_shape, dtype=np.uint64),
        np.array(owner, dtype=np.intp),
    )
    geometry = (
        np.array(vertices, dtype=np.float64).reshape(-1, 2),
        np.array(vertex_start, dtype=np.intp),
        np.array(radius, dtype=np.float64),
        statics,
    )
    watch = (
        np.array(plain, dtype=np.uint8),
        np.zeros(len(spaces), dtype=np.uint8),  # quiet
        np.zeros(len(spaces), dtype=np.int64),  # lag
        np.zeros(len(spaces)),  # lag_dt
        np.zeros((len(shape_address), 4)),  # leaf_boxes
        np.zeros((MAX_FREE_SHAPES, 4)),  # boxes (scratch)
        np.zeros(2 * MAX_FREE_SHAPES, dtype=np.uint64),  # stack (scratch)
    )
    functions = np.array(_functions(pymunk.Body(1.0, 1.0)), dtype=np.uint64)
    return arena, watch, np.array(bodies, dtype=np.uint64), functions, shapes, geometry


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
        #: Which spaces took a full ``cpSpaceStep`` in the last step (the others cannot hold a
        #: contact, so :meth:`contacts` need not ask them).
        self.full = np.ones(len(self.spaces), dtype=np.uint8)
        self._free_tables = free_motion_tables(self.spaces) if free_layout_matches() else None
        self.observe()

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

    def step(self, dt: float, free_motion: bool = True) -> None:
        """One ``cpSpaceStep`` of every space (without pymunk's Python bookkeeping for
        callbacks and deferred adds, neither of which the world uses), or, with
        ``free_motion``, of every space where something may touch: where nothing can, our
        compiled loop makes the same step bit for bit (:func:`_integrate`), and the counters
        such a step moves wait for what reads them next (:meth:`catch_up`)."""
        tables = self._free_tables
        if self.fast and free_motion and tables is not None and dt != 0.0:
            arena, watch, bodies, functions, shapes, geometry = tables
            _free_step(
                self._space_step, float(dt), self._spaces, arena, watch, bodies, functions,
                shapes, geometry, self.full,
            )  # fmt: skip
            return
        if self.fast:
            self.catch_up()
            self.full[:] = 1
            _step(self._space_step, self._spaces, float(dt))
            if tables is not None:
                tables[1][1][:] = 0  # no space is known to be quiet any more
            return
        for space in self.spaces:  # pragma: no cover
            space.step(dt)

    def catch_up(self, which: np.ndarray | None = None) -> None:
        """Bring the counters of spaces ``which`` (all by default) that free steps left behind
        (their stamps and time step) to what full steps would have made them: before anything
        but a step reads or changes a space (a renewal, a copy)."""
        if self._free_tables is None:
            return
        arena, (_, _, lag, lag_dt, *_) = self._free_tables[:2]
        which = np.arange(len(self.spaces)) if which is None else np.asarray(which, np.intp)
        _catch_up_all(self._spaces, arena[0], lag, lag_dt, which)

    def observe(self, which: np.ndarray | None = None) -> None:
        """Read which of spaces ``which`` (all by default) are quiet, and their tree leaves'
        boxes: after anything but a step changed them (a renewal)."""
        if self._free_tables is None:
            return
        arena, (plain, quiet, _, _, leaf_boxes, _, stack), _, _, shapes, _ = self._free_tables
        which = np.arange(len(self.spaces)) if which is None else np.asarray(which, np.intp)
        _observe_all(arena, plain, quiet, shapes[0], leaf_boxes, stack, which)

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
        _each_of(self._each_arbiter, self._spaces, self.full, *self._contact_args)
        num = array.num
        if num == 0:
            return None
        if array.max != self._contact_capacity:  # (re)allocated: view its whole capacity once
            view = np.frombuffer(pb.ffi.buffer(array.arr, 8 * array.max), dtype=np.uintp)
            self._contact_view = view[: array.max // 3 * 3].reshape(-1, 3)
            self._contact_capacity = array.max
        return self._contact_view[: num // 3]  # type: ignore[index]
