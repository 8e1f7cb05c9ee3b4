r"""Collision rows in one compiled call that works only on the pairs near contact.

Most watched pairs are far apart at any moment, so the rows function screens them
twice. First a bound: every shape's bounding sphere (a capsule's: centre, radius
:math:`r + L/2`) against the other's sphere, or against a box or a half-space itself,
gives a lower bound on the pair's distance (:func:`_lower_bound`). A pair whose bound
is below the influence distance then computes its exact distance alone (no witness
points or rows), and only a pair within the influence distance evaluates its pieces
(:func:`~qpik.collision.distance.pieces`) and rows. Each choice is a CasADi ``Switch``
in an MX graph, which the generated C code turns into a real branch: a far pair costs
a dozen operations, not the ~600–2500 of its narrow phase. The narrow phase is one
small function per kind of pair (shapes and whether b is an obstacle), shared by
every pair of that kind, so the generated code stays small and compiles in seconds.
Where a C compiler is found, the same pieces run inside :mod:`qpik.collision.dispatch`'s
C loop instead of this graph (``benchmarks/collision.py`` measures both against the
other libraries).

Second order: the rows are the distance's linearisation, which a fast arm outruns
(a capsule turning while its witness point slides along it loses distance at
second order in the step). Each near piece is therefore also evaluated where the
last step's rates would take the arm, :math:`q + \Delta t\,\dot q_{prev}`, against a
moving obstacle where its twist takes it (:func:`obstacle_ahead`); the part
of that change the linearisation misses, when it closes the gap, tightens the
piece's bound by as much (consecutive commands are close, and the term is
quadratic in them).

Inputs: ``q`` (n), ``dt`` (1), ``qd_prev`` (n), the constraint's parameter array (its
``min_distance``, ``influence`` and ``gain`` at ``slots``), then each obstacle's
array (pose 16 row-major, twist 6). Outputs: ``C`` (rows × n, stored transposed for
:class:`~qpik.compiled.CompiledFunction`), ``l`` and ``u`` (rows), and ``contact``: how
many pairs are within :data:`CONTACT_BAND` of the minimum distance (their rows read
``qd_prev``, so a controller iterates on the command only then).
"""

from __future__ import annotations

import functools
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import casadi as ca
import numpy as np

from qpik.collision import convex
from qpik.collision.braking import NO_RATES, JointRates, room_function
from qpik.collision.distance import closed_form, closest_segment_points, piece_names
from qpik.collision.distance import contact as contact_of
from qpik.collision.extent import bounding_radius
from qpik.collision.geometry import LinkGeometry
from qpik.collision.mesh import Mesh
from qpik.collision.obstacle import Obstacle
from qpik.collision.pairs import Pair, pose
from qpik.collision.shapes import Box, Capsule, Cylinder, HalfSpace, Shape, Sphere
from qpik.compiled import dense_function
from qpik.spatial import skew, so3_exp

CONTACT_BAND = 0.005  # m above the minimum distance within which the second order is corrected
_IMMOVABLE = 1e-9  # m/s per rad/s: a piece no joint moves has no row
_SAME_POINT = 1e-4  # m: witness points this close are one contact (the first, closest, kept)
# (distance, params, dt, braking, b is an obstacle) -> (hard floor, demand) of the rate of
# change of distance
RateLaw = Callable[[ca.SX, ca.SX, ca.SX, ca.SX, bool], tuple[ca.SX, ca.SX]]
NO_LIMIT = 1e300  # the braking deceleration of a row some of whose joints have no acceleration limit


def _proxy(shape: Shape) -> tuple[np.ndarray, np.ndarray, float] | None:
    """A capsule holding a mesh or a cylinder, as its segment's ends (in the shape's frame)
    and radius (:func:`~qpik.collision.capsule_fit.fit_capsule` for a mesh's hull; a
    cylinder's own axis and radius); None for the other shapes."""
    if isinstance(shape, Cylinder):
        half = np.array([0.0, 0.0, 0.5 * shape.length])
        return -half, half, shape.radius
    if isinstance(shape, Mesh):
        if shape not in _PROXIES:
            from qpik.collision.capsule_fit import fit_capsule  # scipy, loaded only for meshes

            fit = fit_capsule(shape.vertices)
            _PROXIES[shape] = (fit.start, fit.end, fit.radius)
        return _PROXIES[shape]
    return None


_PROXIES: weakref.WeakKeyDictionary[Mesh, tuple[np.ndarray, np.ndarray, float]] = weakref.WeakKeyDictionary()


def _ball(shape: Shape, T: ca.SX) -> tuple[ca.SX, float]:
    """A ball holding the shape at pose T: its centre (world) and radius."""
    proxy = _proxy(shape)
    if proxy is None:
        return T[:3, 3], bounding_radius(shape)
    start, end, radius = proxy
    centre = T @ ca.DM([*(0.5 * (start + end)), 1.0])
    return centre[:3], radius + 0.5 * float(np.linalg.norm(end - start))


def _segment_of(shape: Shape, T: ca.SX) -> tuple[ca.SX, ca.SX, float] | None:
    """The segment (world ends) and radius of a round shape or of a shape's capsule proxy."""
    proxy = _proxy(shape)
    if proxy is not None:
        start, end, radius = proxy
        return (T @ ca.DM([*start, 1.0]))[:3], (T @ ca.DM([*end, 1.0]))[:3], radius
    if isinstance(shape, (Sphere, Capsule)):
        half = 0.5 * shape.length if isinstance(shape, Capsule) else 0.0
        return T[:3, 3] - half * T[:3, 2], T[:3, 3] + half * T[:3, 2], shape.radius
    return None


def _lower_bound(a: Shape, T_a: ca.SX, b: Shape, T_b: ca.SX) -> ca.SX:
    """A lower bound on the distance of the two shapes from the bounding ball of one: its
    distance to the other's bounding ball, to a box (the ball's centre clamped into the
    box, in the box's frame) or to a half-space's plane. A box's own ball is a poor fit
    (an arm's obstacle is often a long slab), so the box itself serves. A mesh or a
    cylinder is held by a capsule (:func:`_proxy`), whose segment distance to another
    round shape or proxy, or whose segment's bounding box (in a box's frame) distance to
    a box, bounds the pair: a link's mesh is long, its ball about the
    frame's origin loose, and each pair the bound passes costs GJK in the narrow phase
    (for primitives alone, the segment bound costs more over many pairs than the
    narrow phases it saves, so two primitives keep their balls)."""
    if isinstance(a, HalfSpace):
        centre, radius = _ball(b, T_b)
        return ca.dot(T_a[:3, 2], centre - T_a[:3, 3]) - radius
    if isinstance(b, HalfSpace) or (isinstance(b, Box) and not isinstance(a, Box)):
        return _lower_bound(b, T_b, a, T_a)
    if isinstance(a, Box):
        half = ca.DM(a.half)
        segment = _segment_of(b, T_b) if _proxy(b) is not None else None
        if segment is not None:  # the box against the axis-aligned box (its frame) of b's segment
            p1, p2, radius = segment
            u, v = T_a[:3, :3].T @ (p1 - T_a[:3, 3]), T_a[:3, :3].T @ (p2 - T_a[:3, 3])
            gap = ca.fmax(ca.fmax(ca.fmin(u, v) - half, -half - ca.fmax(u, v)), 0.0)
            return ca.norm_2(gap) - radius
        centre, radius = _ball(b, T_b)
        local = T_a[:3, :3].T @ (centre - T_a[:3, 3])
        return ca.norm_2(local - ca.fmin(ca.fmax(local, -half), half)) - radius
    segment_a, segment_b = _segment_of(a, T_a), _segment_of(b, T_b)
    if segment_a is not None and segment_b is not None and (_proxy(a) or _proxy(b)):
        (p1, p2, r_a), (q1, q2, r_b) = segment_a, segment_b
        P, Q = closest_segment_points(p1, p2, q1, q2)
        return ca.norm_2(Q - P) - r_a - r_b
    (c_a, r_a), (c_b, r_b) = _ball(a, T_a), _ball(b, T_b)
    return ca.norm_2(c_b - c_a) - r_a - r_b


def point_row_of(normal: ca.SX, point: ca.SX, J: ca.SX, origin: ca.SX) -> ca.SX:
    r""":math:`n^T J(p) = n^T J_v - (n^T [p - o]_\times) J_\omega` for the point p moving with a
    frame of Jacobian J (6×n, at its origin o); CasADi or numpy arrays alike."""
    return normal.T @ J[:3, :] - (normal.T @ skew(point - origin)) @ J[3:, :]


_DIMENSIONS = {Sphere: ("radius",), Capsule: ("radius", "length"), Box: ("size",), HalfSpace: ()}
dimensions = convex.shape_data  # a shape's dimensions as one vector: its kind's contact inputs


def _symbolic(shape: Shape, prefix: str) -> tuple[Shape, ca.SX]:
    """A copy of ``shape`` whose dimensions are symbols, and those symbols (the shape itself
    for the kinds whose distance is compiled C, which read their data as numbers)."""
    size = dimensions(shape).size
    symbols = ca.SX.sym(prefix, size)
    if type(shape) not in _DIMENSIONS:
        return shape, symbols
    values, start = {}, 0
    for name in _DIMENSIONS[type(shape)]:
        width = np.atleast_1d(getattr(shape, name)).size
        values[name] = symbols[start] if width == 1 else symbols[start : start + width]
        start += width
    return shape.with_dimensions(**values), symbols


def _contact_function(a: type[Shape], size_a: int, b: type[Shape], size_b: int) -> ca.Function:
    """(size_a, T_a, size_b, T_b) → distance, witness points, normal of two shapes of these
    types and dimension counts: the closed form (:func:`~qpik.collision.distance.contact`)
    where there is one, built once per pair of types, else the compiled convex distance
    (:mod:`qpik.collision.convex`)."""
    if not closed_form(_TEMPLATES.get(a), _TEMPLATES.get(b)):
        found = convex.contact_of_kinds(a, size_a, b, size_b)
        if found is None:
            raise TypeError(f"no compiled distance between a {a.__name__} and a {b.__name__} here")
        return found
    if (a, b) in _CONTACTS:
        return _CONTACTS[a, b]
    shape_a, symbols_a = _symbolic(_TEMPLATES[a], "size_a")
    shape_b, symbols_b = _symbolic(_TEMPLATES[b], "size_b")
    T_a, T_b = ca.SX.sym("T_a", 4, 4), ca.SX.sym("T_b", 4, 4)
    c = contact_of(shape_a, T_a, shape_b, T_b)
    name = f"contact_{a.__name__}_{b.__name__}".lower()
    _CONTACTS[a, b] = ca.Function(
        name, [symbols_a, T_a, symbols_b, T_b], [c.distance, c.point_a, c.point_b, c.normal]
    )
    return _CONTACTS[a, b]


def _piece_contacts(
    a: Shape, size_a: ca.MX, T_a: ca.MX, b: Shape, size_b: ca.MX, T_b: ca.MX
) -> list[tuple[ca.MX, ca.MX, ca.MX, ca.MX]]:
    """The pieces of :func:`~qpik.collision.distance.pieces` (same order) as calls of the
    shared contact functions: (distance, point_a, point_b, normal) each."""
    first = _contact_function(type(a), size_a.numel(), type(b), size_b.numel())
    found = [tuple(first.call([size_a, T_a, size_b, T_b]))]
    for side, shape, size, T, other, size_other, T_other in (
        ("a", a, size_a, T_a, b, size_b, T_b),
        ("b", b, size_b, T_b, a, size_a, T_a),
    ):
        if isinstance(shape, Capsule):
            ball = _contact_function(Sphere, 1, type(other), size_other.numel())
            for sign in (-1.0, 1.0):
                end = T[:3, 3] + sign * 0.5 * size[1] * T[:3, 2]
                T_end = ca.vertcat(ca.horzcat(T[:3, :3], end), ca.DM([[0.0, 0.0, 0.0, 1.0]]))
                d, p_ball, p_other, normal = ball.call([size[0], T_end, size_other, T_other])
                found.append((d, p_ball, p_other, normal) if side == "a" else (d, p_other, p_ball, -normal))
    return found  # type: ignore[return-value]


@functools.cache
def _piece_row(kind: str, n: int, obstacle: bool, law: RateLaw, rates: JointRates) -> ca.Function:
    r"""One piece's unit row, its lower bound (the demand) and its hard floor while on
    (before the repeated-piece test), where the linearisation puts it and the row's
    scale: shared by the pieces of a kind. ``rates`` are the joints' limits in the
    problem. With acceleration limits a piece's distance can change its rate by at most
    :math:`\beta = \sum_j |r_j|\, a_j` per second (r its row before scaling), which ``law``
    reads as the braking deceleration; with velocity limits it opens at most at
    :math:`\sum_j |r_j|\, v_j`.

    The hard floor never asks for more than a command can give: with acceleration limits
    at most :math:`r^T\dot q_{prev} + \beta\Delta t/2` (half of what the joints' box
    admits in a step, so that other rows keep room), with velocity limits at most
    :math:`\tfrac12\sum_j |r_j| v_j`, each plus the obstacle's own motion. The law's floor
    stays below both wherever its braking was followed (followed, it changes by at most
    :math:`\beta'\Delta t = \kappa\beta\Delta t` a step along the braking curve and
    :math:`\gamma^2 g\,\Delta t < 2\beta'\Delta t` along the damper's); they bind only
    where a pair was caught faster than it can brake (a linearisation's error, an
    obstacle that starts or speeds up, one faster than half the fastest retreat), and
    then the demand
    above the floor is cut to what the joints admit and the step says so
    (``last.softened``) instead of finding no command and relaxing every row to standing
    still. An obstacle approaching faster than :math:`\sum_j |r_j| v_j` outruns the arm:
    no command within the velocity limits keeps that pair from closing."""
    d, p_a, p_b, normal = ca.SX.sym("d"), ca.SX.sym("p_a", 3), ca.SX.sym("p_b", 3), ca.SX.sym("n", 3)
    J_a, o_a, J_b, o_b = (
        ca.SX.sym("J_a", 6, n),
        ca.SX.sym("o_a", 3),
        ca.SX.sym("J_b", 6, n),
        ca.SX.sym("o_b", 3),
    )
    T_b, twist = ca.SX.sym("T_b", 4, 4), ca.SX.sym("twist", 6)
    params, dt, qd = ca.SX.sym("params", 3), ca.SX.sym("dt"), ca.SX.sym("qd_prev", n)
    row = -point_row_of(normal, p_a, J_a, o_a)
    if obstacle:  # the obstacle's own motion along n closes or opens the gap
        approach = ca.dot(normal, twist[:3] + ca.cross(twist[3:], p_b - T_b[:3, 3]))
    else:
        row, approach = row + point_row_of(normal, p_b, J_b, o_b), ca.SX(0.0)
    # unit rows: the bound becomes a speed along the row, which keeps the QP well scaled
    size = ca.fmax(ca.norm_2(row), _IMMOVABLE)
    on = ca.logic_and(d < params[1], ca.norm_2(row) > _IMMOVABLE)
    braking = ca.dot(ca.fabs(row.T), ca.DM(rates.accelerations)) if rates.braking else ca.SX(NO_LIMIT)
    floor_rate, demand = law(d, params, dt, braking, obstacle)
    if rates.braking:
        floor_rate = ca.fmin(floor_rate, row @ qd + 0.5 * braking * dt + approach)
    if rates.retreating:
        floor_rate = ca.fmin(floor_rate, 0.5 * ca.dot(ca.fabs(row.T), ca.DM(rates.velocities)) + approach)
    low = ca.if_else(on, (demand - approach) / size, -ca.inf)
    floor = ca.if_else(on, (ca.fmin(floor_rate, demand) - approach) / size, -ca.inf)
    linear = d + dt * (row @ qd + approach)  # where the linearisation puts the piece
    inputs = [d, p_a, p_b, normal, J_a, o_a, J_b, o_b, T_b, twist, params, dt, qd]
    return ca.Function(f"row_{kind}", inputs, [row / size, low, floor, linear, dt * size])


@functools.cache
def _unrepeated(kind: str, count: int) -> ca.Function:
    """(witness points, 6 × pieces; lower bounds) → the bounds with every piece whose
    witness points are within :data:`_SAME_POINT` of an earlier piece's switched off."""
    points, lows = ca.SX.sym("points", 6, count), ca.SX.sym("lows", count)
    out = []
    for i in range(count):
        repeated = ca.SX(0)
        for j in range(i):
            repeated = ca.logic_or(repeated, ca.norm_1(points[:, i] - points[:, j]) < _SAME_POINT)
        out.append(ca.if_else(repeated, -ca.inf, lows[i]))
    return ca.Function(f"unrepeated_{kind}", [points, lows], [ca.vertcat(*out)])


_CONTACTS: dict[tuple[type[Shape], type[Shape]], ca.Function] = {}
_TEMPLATES: dict[type[Shape], Shape] = {  # one of each kind with a closed form
    Sphere: Sphere(1.0),
    Capsule: Capsule(1.0, 1.0),
    Box: Box([1.0, 1.0, 1.0]),
    HalfSpace: HalfSpace(),
}


@dataclass(frozen=True)
class Narrow:
    """The functions of one kind of pair (shape types, whether b is an obstacle; their
    dimensions are inputs): ``gap`` (size_a, T_a, size_b, T_b) → the exact distance, or
    None where the bound is tight enough (a box); ``near`` (see :func:`_narrow`) → C
    (n × pieces), l (pieces) and contact; ``pair`` the switch the MX rows call, which
    screens with ``gap`` before ``near``."""

    gap: ca.Function | None
    near: ca.Function
    pair: ca.Function


@dataclass(frozen=True)
class _NearInputs:
    """The MX inputs of one kind's near function, in its order: each side's dimensions,
    pose, frame Jacobian (6×n) and origin and pose where the last command leads, then
    b's twist (an obstacle's), the three parameters (min distance, influence, gain), dt
    and the last command."""

    size_a: ca.MX
    T_a: ca.MX
    J_a: ca.MX
    o_a: ca.MX
    ahead_a: ca.MX
    size_b: ca.MX
    T_b: ca.MX
    J_b: ca.MX
    o_b: ca.MX
    ahead_b: ca.MX
    twist: ca.MX
    params: ca.MX
    dt: ca.MX
    qd_prev: ca.MX

    @staticmethod
    def symbols(n: int, size_a: int, size_b: int) -> _NearInputs:
        shapes = {
            "size_a": (size_a, 1),
            "T_a": (4, 4),
            "J_a": (6, n),
            "o_a": (3, 1),
            "ahead_a": (4, 4),
            "size_b": (size_b, 1),
            "T_b": (4, 4),
            "J_b": (6, n),
            "o_b": (3, 1),
            "ahead_b": (4, 4),
            "twist": (6, 1),
            "params": (3, 1),
            "dt": (1, 1),
            "qd_prev": (n, 1),
        }
        return _NearInputs(**{name: ca.MX.sym(name, *shape) for name, shape in shapes.items()})

    @property
    def all(self) -> list[ca.MX]:
        return [getattr(self, f.name) for f in fields(self)]


@dataclass
class _PieceRows:
    """Each piece's row (unit), lower bound, hard floor, linearised distance a step ahead,
    the row's scale and witness points (6: p_a, p_b), in :func:`_piece_contacts` order:
    :func:`_piece_row` of each piece's contact, CasADi expressions (SX or MX)."""

    rows: list[Any] = field(default_factory=list)
    lows: list[Any] = field(default_factory=list)
    floors: list[Any] = field(default_factory=list)
    linear: list[Any] = field(default_factory=list)
    scale: list[Any] = field(default_factory=list)
    points: list[Any] = field(default_factory=list)

    @staticmethod
    def of(contacts: Sequence[Sequence[Any]], row_of: ca.Function, rest: Sequence[Any]) -> _PieceRows:
        """The rows of the pieces whose (distance, point_a, point_b, normal) are ``contacts``;
        ``rest`` the other inputs of ``row_of`` (J_a, o_a, J_b, o_b, T_b, twist, params, dt,
        qd_prev)."""
        pieces = _PieceRows()
        for distance, point_a, point_b, normal in contacts:
            row, low, floor, linear, scale = row_of(distance, point_a, point_b, normal, *rest)
            pieces.rows.append(row)
            pieces.lows.append(low)
            pieces.floors.append(floor)
            pieces.linear.append(linear)
            pieces.scale.append(scale)
            pieces.points.append(ca.vertcat(point_a, point_b))
        return pieces

    def bounds(self, kind: str, reached: Any) -> tuple[Any, Any]:
        r"""The pieces' lower bounds and hard floors, a piece whose witness points repeat an
        earlier piece's switched off (:func:`_unrepeated`), the bounds corrected at second
        order from ``reached``, each piece's distance where the last command leads
        (:math:`+\infty`: not measured): where the linearised distance a step ahead
        overestimates it, the bound tightens by the difference per step."""
        unrepeated = _unrepeated(kind, len(self.rows))
        points = ca.horzcat(*self.points)
        low = unrepeated(points, ca.vertcat(*self.lows))
        floor = unrepeated(points, ca.vertcat(*self.floors))
        curvature = ca.fmin(reached - ca.vertcat(*self.linear), 0.0)
        # the second-order correction is part of the demand, not of the hard floor
        return low - curvature / ca.vertcat(*self.scale), floor


def in_contact_band(closest: Any, least: Any) -> Any:
    """Whether a pair whose closest piece is ``closest`` away is within :data:`CONTACT_BAND`
    of its minimum distance ``least``: then its pieces are also measured where the last
    command leads (numbers or CasADi expressions)."""
    return closest < least + CONTACT_BAND


def _narrow(
    a: Shape,
    b: Shape,
    obstacle: bool,
    n: int,
    law: RateLaw,
    rates: JointRates,
    cache: dict[Any, Narrow],
) -> Narrow:
    """The switch between the far function of one kind of pair (zero rows, no bound) and
    the near one (:func:`_near`): one per kind (shape types, whether b is an obstacle),
    dimensions as inputs, kept in ``cache``."""
    key = (type(a), dimensions(a).size, type(b), dimensions(b).size, obstacle)
    if key not in cache:
        compiled_c = not closed_form(a, b)
        a, size_a = _symbolic(a, "size_a")
        b, size_b = _symbolic(b, "size_b")
        words = [type(a).__name__, type(b).__name__]
        words += [str(size_a.numel()), str(size_b.numel())] if compiled_c else []  # hulls differ in size
        kind = "_".join(words + (["obstacle"] if obstacle else [])).lower()
        inputs = _NearInputs.symbols(n, size_a.numel(), size_b.numel())
        near = _near(kind, a, b, inputs, _piece_row(kind, n, obstacle, law, rates))
        count = len(piece_names(a, b))
        off = -ca.inf * ca.DM.ones(count)
        far = ca.Function(f"far_{kind}", inputs.all, [ca.DM.zeros(n, count), off, ca.DM(0.0), off])
        # the exact distance (no witness points, rows or pieces) decides between the two,
        # except where it costs what the near function costs: a box's bound is already the
        # box itself, and the exact distance to a box costs half the near function (measured
        # on the Panda pressing on a box: 1.5 capsule–box pairs pass the bound per step, 1.0
        # are within the influence distance); a compiled convex pair's exact distance is the
        # GJK call that the near function makes again
        if isinstance(a, Box) or isinstance(b, Box) or compiled_c:
            cache[key] = Narrow(None, near, ca.Function.conditional(f"pair_{kind}", [far], near))
        else:
            cache[key] = _screened(kind, a, size_a, b, size_b, inputs, far, near)
    return cache[key]


def _screened(
    kind: str,
    a: Shape,
    size_a: ca.SX,
    b: Shape,
    size_b: ca.SX,
    inputs: _NearInputs,
    far: ca.Function,
    near: ca.Function,
) -> Narrow:
    """The kind's :class:`Narrow` whose switch first measures the exact distance (``gap``)
    and evaluates ``near`` only within the influence distance."""
    T_a, T_b = ca.SX.sym("T_a", 4, 4), ca.SX.sym("T_b", 4, 4)
    measure = ca.Function(f"gap_{kind}", [size_a, T_a, size_b, T_b], [contact_of(a, T_a, b, T_b).distance])
    within = measure(inputs.size_a, inputs.T_a, inputs.size_b, inputs.T_b) < inputs.params[1]
    exact = ca.Function.conditional(f"exact_{kind}", [far], near)
    screened = ca.Function(f"screened_{kind}", inputs.all, exact.call([within, *inputs.all]))
    return Narrow(measure, near, ca.Function.conditional(f"pair_{kind}", [far], screened))


def _near(kind: str, a: Shape, b: Shape, inputs: _NearInputs, row_of: ca.Function) -> ca.Function:
    """The near function of one kind of pair: the rows, lower bounds, contact flag and hard
    floors of every piece, an MX function of the pieces (each contact function shared by
    the pieces of its kind, and by the same pieces where the last command leads). A piece
    whose witness points are an earlier piece's (the closest points at a capsule's end)
    repeats its row and is switched off, as a repeated row is degenerate for every
    backend. The pieces are evaluated where the last command leads (the second-order
    correction) only when one is within :data:`CONTACT_BAND` of the minimum distance;
    farther, the gap closes by a share of itself per step and a second-order error
    cannot cross it."""
    found = _piece_contacts(a, inputs.size_a, inputs.T_a, b, inputs.size_b, inputs.T_b)
    rest = (inputs.J_a, inputs.o_a, inputs.J_b, inputs.o_b, inputs.T_b, inputs.twist)
    pieces = _PieceRows.of(found, row_of, (*rest, inputs.params, inputs.dt, inputs.qd_prev))
    contact = in_contact_band(ca.mmin(ca.vertcat(*(c[0] for c in found))), inputs.params[0])
    ahead = _reached(kind, a, b, inputs, len(found))
    low, floor = pieces.bounds(
        kind, ahead(contact, inputs.size_a, inputs.ahead_a, inputs.size_b, inputs.ahead_b)
    )
    return ca.Function(f"near_{kind}", inputs.all, [ca.vertcat(*pieces.rows).T, low, contact, floor])


def _reached(kind: str, a: Shape, b: Shape, inputs: _NearInputs, count: int) -> ca.Function:
    """(contact, size_a, ahead_a, size_b, ahead_b) → each piece's distance at the poses where
    the last command leads when ``contact``, else infinity (not evaluated)."""
    like = (inputs.size_a, inputs.ahead_a, inputs.size_b, inputs.ahead_b)
    ahead = [ca.MX.sym(f"h{k}", x.sparsity()) for k, x in enumerate(like)]
    reached = ca.vertcat(*(c[0] for c in _piece_contacts(a, ahead[0], ahead[1], b, ahead[2], ahead[3])))
    return ca.Function.conditional(
        f"ahead_{kind}",
        [ca.Function(f"no_ahead_{kind}", ahead, [ca.inf * ca.DM.ones(count)])],
        ca.Function(f"reached_{kind}", ahead, [reached]),
    )


@functools.cache
def rows_from_contacts(n: int, count: int, obstacle: bool, law: RateLaw, rates: JointRates) -> ca.Function:
    r"""The rows of one pair of ``count`` pieces whose contacts are measured outside CasADi
    (python-fcl's witness points, :mod:`qpik.collision.fcl_rows`), by the compiled rows'
    own definition: each piece's :func:`_piece_row`, the repeated-piece test and the
    second-order correction (:meth:`_PieceRows.bounds`). A :func:`~qpik.compiled.dense_function`
    of ``d`` (count), ``points_a``, ``points_b``, ``normals`` (count × 3, row-major),
    ``J_a``, ``J_b`` (6 × n, row-major), ``o_a``, ``o_b`` (3), ``T_b`` (4 × 4, row-major),
    ``twist`` (6), ``params`` (3: min distance, influence, gain), ``dt``, ``qd_prev`` (n) and
    ``reached`` (count; :math:`+\infty` where not measured) to ``C`` (count × n) and ``l``
    (count)."""
    sizes = {"d": count, "points_a": 3 * count, "points_b": 3 * count, "normals": 3 * count}
    sizes |= {"J_a": 6 * n, "o_a": 3, "J_b": 6 * n, "o_b": 3, "T_b": 16, "twist": 6}
    sizes |= {"params": 3, "dt": 1, "qd_prev": n, "reached": count}
    x = {name: ca.SX.sym(name, size) for name, size in sizes.items()}
    points_a, points_b, normals = (ca.reshape(x[k], 3, count) for k in ("points_a", "points_b", "normals"))
    contacts = [(x["d"][k], points_a[:, k], points_b[:, k], normals[:, k]) for k in range(count)]
    J_a, J_b = ca.reshape(x["J_a"], n, 6).T, ca.reshape(x["J_b"], n, 6).T  # from row-major
    rest = (J_a, x["o_a"], J_b, x["o_b"], ca.reshape(x["T_b"], 4, 4).T, x["twist"], x["params"], x["dt"])
    kind = f"contacts_{count}" + ("_obstacle" if obstacle else "")
    pieces = _PieceRows.of(contacts, _piece_row(kind, n, obstacle, law, rates), (*rest, x["qd_prev"]))
    low, _ = pieces.bounds(kind, x["reached"])
    return dense_function(f"qpik_{kind}_rows", list(x.values()), {"C": ca.vertcat(*pieces.rows), "l": low})


@dataclass(frozen=True)
class RowsPlan:
    """Everything the screened rows are made of, for :func:`rows_function`'s MX graph and
    for :mod:`qpik.collision.dispatch`'s C loop over the same pieces.

    ``kinematics`` maps (q, *obstacle arrays) to, in order, each of ``frames``' pose, the
    joints' world axes and points on them (3×n each,
    :meth:`~qpik.symbolic_chain.SymbolicChain.joint_axes`) and each pair's lower bound
    (:func:`_lower_bound`); ``jacobians[i]`` maps (axes, points, p) to the Jacobian (6×n)
    of the point p moving with ``frames[i]``, and ``placing[k]`` the pose of ``shapes[k]``'s
    frame to the shape's pose (only near pairs need these); ``ahead`` maps (q, dt, qd_prev)
    to each frame's pose where the last command leads (read only within
    :data:`CONTACT_BAND`); ``narrow`` holds each pair's :class:`Narrow`; ``slots`` are the
    positions of min_distance, influence and gain in the constraint's parameter array;
    ``room`` maps (qd_prev, dt, *obstacle arrays) to the braking room beyond the influence
    distance, of the robot's own pairs and then of each obstacle's
    (:func:`~qpik.collision.braking.room_function`; ``braking``: it can be more than 0);
    ``moving`` maps an obstacle's array and dt to its pose a step ahead;
    ``function`` is the rows function, made of ``prelude`` (the kinematics' outputs as
    one vector) and ``rest`` (the rows from its inputs and that vector), the split of
    :class:`~qpik.constraints.base.StagedRows`."""

    name: str
    n: int
    pairs: list[Pair]
    obstacles: list[Obstacle]
    shapes: list[LinkGeometry]
    frames: list[str]
    kinematics: ca.Function
    jacobians: list[ca.Function]
    placing: list[ca.Function]
    ahead: ca.Function
    narrow: list[Narrow]
    slots: list[int]
    parameter_count: int
    room: ca.Function
    braking: bool
    moving: ca.Function
    prelude: ca.Function = field(init=False)
    rest: ca.Function = field(init=False)
    function: ca.Function = field(init=False)
    rows: int = field(init=False)

    def __post_init__(self) -> None:
        prelude, rest = _prelude(self), _mx_rest(self)
        object.__setattr__(self, "prelude", prelude)
        object.__setattr__(self, "rest", rest)
        object.__setattr__(self, "function", _composed(prelude, rest))
        object.__setattr__(self, "rows", int(self.function.size_out(0)[1]))


def rows_function(
    name: str,
    robot: Any,
    pairs: Sequence[Pair],
    obstacles: Sequence[Obstacle],
    slots: Sequence[int],
    parameter_count: int,
    law: RateLaw,
    rates: JointRates = NO_RATES,
) -> RowsPlan:
    """The screened rows of ``pairs`` (see the module docstring) and what they are made
    of; ``law`` gives a piece's hard floor and demand for the rate of change of distance
    from its distance, the three parameters (min distance, influence, gain), dt and the
    piece's braking deceleration (from the joints' acceleration limits in ``rates``,
    when the problem has them). A pair with its own ``floor`` (one that never gets out
    of the minimum distance) uses the lower of the two. With acceleration limits, every
    pair's influence distance grows by the room the arm needs to brake from the last
    command, and a moving obstacle's pairs by its travel while the arm reaches its retreat
    speed (:attr:`RowsPlan.room`, :func:`~qpik.collision.braking.room_function`)."""
    n = robot.n
    robot_shapes = {id(p.a): p.a for p in pairs} | {
        id(p.b): p.b for p in pairs if isinstance(p.b, LinkGeometry)
    }
    shapes: list[LinkGeometry] = list(robot_shapes.values())
    frames = sorted({s.frame for s in shapes}, key=robot.frame_names.index)
    kinematics = _kinematics(name, robot.symbolic, shapes, frames, pairs, obstacles)
    jacobians, placing = _jacobians(name, robot.symbolic, frames), _placings(name, shapes)
    leading = _frames_ahead(name, robot.symbolic, frames)
    cache: dict[Any, Narrow] = {}
    narrow = [_narrow(p.a.shape, p.b.shape, isinstance(p.b, Obstacle), n, law, rates, cache) for p in pairs]
    return RowsPlan(
        name,
        n,
        list(pairs),
        list(obstacles),
        shapes,
        frames,
        kinematics,
        jacobians,
        placing,
        leading,
        narrow,
        list(slots),
        parameter_count,
        room_function(name, robot, shapes, rates, obstacles),
        rates.braking,
        obstacle_ahead(name, obstacles),
    )


def _kinematics(
    name: str,
    chain: Any,
    shapes: Sequence[LinkGeometry],
    frames: Sequence[str],
    pairs: Sequence[Pair],
    obstacles: Sequence[Obstacle],
) -> ca.Function:
    """(q, *obstacle arrays) → each frame's pose, the joints' world axes and points on them,
    and each pair's lower bound (:attr:`RowsPlan.kinematics`)."""
    obstacle_params = [ca.SX.sym(f"obstacle{k}", o.parameter_count) for k, o in enumerate(obstacles)]
    poses = {id(s): pose(chain, s) for s in shapes}
    poses |= {id(o): pose(chain, o, p[:16]) for o, p in zip(obstacles, obstacle_params, strict=True)}
    screens = [_lower_bound(p.a.shape, poses[id(p.a)], p.b.shape, poses[id(p.b)]) for p in pairs]
    return ca.Function(
        f"{name}_kinematics",
        [chain.q, *obstacle_params],
        [  # dense, so that the calls below pass pointers instead of projecting
            ca.densify(x)
            for x in (
                *(chain.pose(f) for f in frames),
                *chain.joint_axes(),
                ca.vertcat(*screens) if screens else ca.SX(0, 1),  # (only what they read is kept)
            )
        ],
    )


def _jacobians(name: str, chain: Any, frames: Sequence[str]) -> list[ca.Function]:
    """For each frame, (axes, points, p) → the Jacobian (6×n) of the point p moving with it."""
    n = chain.q.numel()
    axes, origins, point = ca.SX.sym("axes", 3, n), ca.SX.sym("origins", 3, n), ca.SX.sym("p", 3)
    return [
        ca.Function(
            f"{name}_jacobian{i}", [axes, origins, point], [chain.jacobian_from(f, axes, origins, point)]
        )
        for i, f in enumerate(frames)
    ]


def _placings(name: str, shapes: Sequence[LinkGeometry]) -> list[ca.Function]:
    """For each shape, its frame's pose → the shape's pose."""
    T_frame = ca.SX.sym("T_frame", 4, 4)
    return [
        ca.Function(f"{name}_place{i}", [T_frame], [T_frame @ ca.DM(s.offset)]) for i, s in enumerate(shapes)
    ]


def _frames_ahead(name: str, chain: Any, frames: Sequence[str]) -> ca.Function:
    """(q, dt, qd_prev) → each frame's pose where the last command leads."""
    step, qd_prev = ca.SX.sym("dt"), ca.SX.sym("qd_prev", chain.q.numel())
    framed = ca.Function("framed", [chain.q], [chain.pose(f) for f in frames])
    ahead = framed.call([chain.q + step * qd_prev])
    return ca.Function(f"{name}_ahead", [chain.q, step, qd_prev], [ca.densify(x) for x in ahead])


def obstacle_ahead(name: str, obstacles: Sequence[Obstacle]) -> ca.Function:
    r"""``(obstacle array, dt)`` → the obstacle's pose a step ahead, moved by its twist
    :math:`[v; \omega]`: :math:`R' = \exp(\Delta t\,[\omega]_\times) R`, :math:`p' = p + \Delta t\,v`
    (what the second-order correction measures a moving obstacle's pairs against)."""
    size = obstacles[0].parameter_count if obstacles else 22
    data, dt = ca.SX.sym("obstacle", size), ca.SX.sym("dt")
    T = ca.reshape(data[:16], 4, 4).T  # the pose is stored row-major, then the twist
    R = so3_exp(dt * data[19:22]) @ T[:3, :3]
    ahead = ca.vertcat(ca.horzcat(R, T[:3, 3] + dt * data[16:19]), ca.DM([[0.0, 0.0, 0.0, 1.0]]))
    return ca.Function(f"{name}_moving", [data, dt], [ca.densify(ahead)])


def _prelude(plan: RowsPlan) -> ca.Function:
    """``(q, params, *obstacles)`` to the kinematics' outputs as one vector, each output
    in CasADi's (column-major) order, one after the other: what a problem computes
    for the rows with its own terms (see :class:`~qpik.constraints.base.StagedRows`)."""
    q = ca.SX.sym("q", plan.n)
    own = ca.SX.sym("params", plan.parameter_count)
    others = [ca.SX.sym(f"obstacle{k}", o.parameter_count) for k, o in enumerate(plan.obstacles)]
    out = plan.kinematics.call([q, *others])
    return ca.Function(f"{plan.name}_prelude", [q, own, *others], [ca.vertcat(*(ca.vec(x) for x in out))])


def _composed(prelude: ca.Function, rest: ca.Function) -> ca.Function:
    """The rows from ``(q, dt, qd_prev, params, *obstacles)`` alone: the prelude, then the rest."""
    inputs = [ca.MX.sym(rest.name_in(i), rest.sparsity_in(i)) for i in range(rest.n_in() - 1)]
    q, _, _, *owned = inputs
    kin = prelude.call([q, *owned])[0]
    names = [rest.name_out(i) for i in range(rest.n_out())]
    return ca.Function(rest.name(), inputs, rest.call([*inputs, kin]), [x.name() for x in inputs], names)


@dataclass(frozen=True)
class _Placed:
    """The MX graph's kinematics: each robot shape's pose now and where the last command
    leads (by the shape's id), each frame's origin and Jacobian, each pair's lower bound."""

    pose: dict[int, ca.MX]
    ahead: dict[int, ca.MX]
    origin: dict[str, ca.MX]
    jacobian: dict[str, ca.MX]
    screen: ca.MX

    @staticmethod
    def of(plan: RowsPlan, kin: ca.MX, q: ca.MX, dt: ca.MX, qd: ca.MX) -> _Placed:
        """From the prelude's vector ``kin`` (and ``q``, ``dt``, ``qd_prev`` for the poses ahead)."""
        kinematics, frames = plan.kinematics, plan.frames
        sizes = [kinematics.nnz_out(i) for i in range(kinematics.n_out())]
        pieces = ca.vertsplit(kin, [0, *np.cumsum(sizes).tolist()])
        out = [ca.reshape(x, *kinematics.size_out(i)) for i, x in enumerate(pieces)]
        count = len(frames)
        frame_pose = dict(zip(frames, out[:count], strict=True))
        frame_ahead = dict(zip(frames, plan.ahead.call([q, dt, qd]), strict=True))
        axes, points = out[count], out[count + 1]
        origin = {f: frame_pose[f][:3, 3] for f in frames}
        return _Placed(
            {id(s): plan.placing[i](frame_pose[s.frame]) for i, s in enumerate(plan.shapes)},
            {id(s): plan.placing[i](frame_ahead[s.frame]) for i, s in enumerate(plan.shapes)},
            origin,
            {f: plan.jacobians[i](axes, points, origin[f]) for i, f in enumerate(frames)},
            out[-1],
        )

    def side(self, shape: LinkGeometry) -> list[ca.MX]:
        """A robot shape's pose, its frame's Jacobian and origin, and its pose ahead."""
        return [
            self.pose[id(shape)],
            self.jacobian[shape.frame],
            self.origin[shape.frame],
            self.ahead[id(shape)],
        ]


def _mx_rest(plan: RowsPlan) -> ca.Function:
    """The rows as one MX function of ``(q, dt, qd_prev, params, *obstacles, kinematics)``
    (the prelude's vector): each pair's switch."""
    n, obstacles = plan.n, plan.obstacles
    q, dt, qd = ca.MX.sym("q", n), ca.MX.sym("dt"), ca.MX.sym("qd_prev", n)
    own = ca.MX.sym("params", plan.parameter_count)
    others = [ca.MX.sym(f"obstacle{k}", o.parameter_count) for k, o in enumerate(obstacles)]
    kinematics = plan.kinematics
    kin = ca.MX.sym("kinematics", sum(kinematics.nnz_out(i) for i in range(kinematics.n_out())))
    placed = _Placed.of(plan, kin, q, dt, qd)
    params = ca.vertcat(*(own[s] for s in plan.slots))
    which = {id(o): k for k, o in enumerate(obstacles)}
    room = plan.room(qd, dt, *others)  # braking room beyond the influence distance
    rows, lows, floors, contacts = [], [], [], []
    zeros6n, zeros3, zeros6 = ca.MX.zeros(6, n), ca.MX.zeros(3), ca.MX.zeros(6)
    for k, p in enumerate(plan.pairs):
        influence = params[1] + room[1 + which[id(p.b)] if isinstance(p.b, Obstacle) else 0]
        near = placed.screen[k] < influence
        least = params[0] if p.floor is None else ca.fmin(params[0], p.floor)
        own_params = ca.vertcat(least, influence, params[2])
        a_side = [ca.DM(dimensions(p.a.shape)), *placed.side(p.a)]
        b_size = ca.DM(dimensions(p.b.shape))
        if isinstance(p.b, Obstacle):
            data = others[which[id(p.b)]]
            placed_b = ca.reshape(data[:16], 4, 4).T  # the obstacle pose is stored row-major
            b_side = [b_size, placed_b, zeros6n, zeros3, plan.moving(data, dt), data[16:22]]
        else:
            b_side = [b_size, *placed.side(p.b), zeros6]
        C, l, touching, floor = plan.narrow[k].pair(near, *a_side, *b_side, own_params, dt, qd)  # type: ignore[call-overload]
        rows.append(C)
        lows.append(l)
        floors.append(floor)
        contacts.append(touching)
    # stored transposed, as dense_function does: n × rows is the row-major rows × n
    C, l, floor = ca.horzcat(*rows), ca.vertcat(*lows).T, ca.vertcat(*floors).T
    names = ["q", "dt", "qd_prev", "params", *(f"obstacle{k}" for k in range(len(others))), "kinematics"]
    u = ca.inf * ca.MX.ones(l.shape)
    touching = ca.sum1(ca.vertcat(*contacts))
    outputs = ["C", "l", "u", "contact", "floor"]
    return ca.Function(plan.name, [q, dt, qd, own, *others, kin], [C, l, u, touching, floor], names, outputs)
