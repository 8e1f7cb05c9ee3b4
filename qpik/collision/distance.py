r"""Closed-form signed distances between primitive shapes, as CasADi expressions.

:func:`contact` gives, for two shapes at poses :math:`T_a, T_b` (4×4, SX or DM), the
signed distance d (negative when they overlap: minus the depth of penetration), a
witness point on each shape and the unit normal n from a to b (moving b along n
increases d). Everything is written in CasADi so that a compiled problem can
differentiate it along q; :func:`qpik.collision.distance` evaluates it numerically.

- Sphere and capsule are *round* shapes: the points within r of a segment (a sphere's
  segment is a point). Two round shapes: the closest points of their segments
  (clamped least squares on the segment parameters, Lumelsky's method, written
  without branches), less both radii.
- Box and a round shape: the signed distance φ from a point to a box is convex and
  piecewise simple along the segment: outside, its square is one quadratic between
  consecutive (sorted) crossings of the face planes, whose derivative's zero is
  bracketed and interpolated exactly; inside, it is the largest of the linear
  :math:`|x_i| - h_i`, least at one of 17 kinks (see :func:`_box_segment_parameter`).
- Half-space and a round shape or a box: the lowest point along the outward normal.

Pairs without a closed form here (box–box, cylinders, meshes; :func:`closed_form`) raise
:class:`~qpik.InvalidInputError`: their distances are compiled C
(:mod:`qpik.collision.convex`), or python-fcl's where nothing compiles.
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from qpik._checks import rigid_transform
from qpik.collision.shapes import Box, Capsule, HalfSpace, Shape, Sphere
from qpik.exceptions import InvalidInputError

_TINY = 1e-300  # guards divisions whose result is then masked
_BALL = Sphere(1.0)


@dataclass(frozen=True)
class Contact:
    """A symbolic contact between two shapes, in the world frame (CasADi expressions).

    Attributes:
        distance (casadi.SX): the signed distance, m (negative: penetration depth).
        point_a (casadi.SX): the witness point on a, 3×1, m.
        point_b (casadi.SX): the witness point on b, 3×1, m.
        normal (casadi.SX): the unit normal from a to b, 3×1.
    """

    distance: ca.SX
    point_a: ca.SX
    point_b: ca.SX
    normal: ca.SX

    def swapped(self) -> Contact:
        """The same contact seen from b: points exchanged, normal reversed."""
        return Contact(self.distance, self.point_b, self.point_a, -self.normal)


def _clamp(x: ca.SX, lo: float | ca.SX | ca.DM = 0.0, hi: float | ca.SX | ca.DM = 1.0) -> ca.SX:
    return ca.fmin(ca.fmax(x, lo), hi)


def _segment(shape: Sphere | Capsule, T: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The shape's segment ends in the world frame."""
    if isinstance(shape, Sphere):
        return T[:3, 3], T[:3, 3]
    half = 0.5 * shape.length
    return T[:3, 3] - half * T[:3, 2], T[:3, 3] + half * T[:3, 2]


def closest_segment_points(p1: ca.SX, p2: ca.SX, q1: ca.SX, q2: ca.SX) -> tuple[ca.SX, ca.SX]:
    r"""The closest points of segments :math:`p_1 + s(p_2 - p_1)` and :math:`q_1 + t(q_2 - q_1)`,
    :math:`s, t \in [0, 1]`: the unclamped minimiser of :math:`\|P(s) - Q(t)\|^2`, s clamped,
    then t optimal for it and clamped, then s optimal for that t and clamped, which is the
    minimiser over the square (each step solves a convex one-dimensional problem exactly).
    Parallel segments and segments reduced to points take the same path with s = 0 first.

    Args:
        p1, p2: the first segment's ends, 3×1 (m; SX or numbers).
        q1, q2: the second segment's ends, 3×1.

    Returns:
        tuple[casadi.SX, casadi.SX]: the closest point on each segment, 3×1 each.
    """
    d1, d2, r = p2 - p1, q2 - q1, p1 - q1
    a, e, b = ca.dot(d1, d1), ca.dot(d2, d2), ca.dot(d1, d2)
    c, f = ca.dot(d1, r), ca.dot(d2, r)
    denom = a * e - b * b
    s = ca.if_else(denom > 1e-12 * a * e + _TINY, _clamp((b * f - c * e) / ca.fmax(denom, _TINY)), 0.0)
    t = ca.if_else(e > _TINY, _clamp((b * s + f) / ca.fmax(e, _TINY)), 0.0)
    s = ca.if_else(a > _TINY, _clamp((b * t - c) / ca.fmax(a, _TINY)), 0.0)
    return p1 + s * d1, q1 + t * d2


def _unit(v: ca.SX, fallback: ca.SX | ca.DM) -> ca.SX:
    norm = ca.norm_2(v)
    return ca.if_else(norm > 1e-12, v / ca.fmax(norm, _TINY), fallback)


def _round_round(P: ca.SX, ra: float, Q: ca.SX, rb: float) -> Contact:
    n = _unit(Q - P, ca.DM([0.0, 0.0, 1.0]))
    return Contact(ca.norm_2(Q - P) - ra - rb, P + ra * n, Q - rb * n, n)


def _box_point(half: ca.DM | ca.SX, x: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Signed distance from the box (half extents ``half``, box frame) to the point x (box
    frame), the box's witness point and the outward unit normal there (box frame)."""
    inside = _clamp(x, -half, half)
    gap = x - inside
    outside = ca.norm_2(gap)
    depths = [half[i] - ca.fabs(x[i]) for i in range(3)]  # to each face pair, >= 0 inside
    nearest = ca.if_else(
        depths[0] <= ca.fmin(depths[1], depths[2]), 0, ca.if_else(depths[1] <= depths[2], 1, 2)
    )
    face_normal = ca.vertcat(*[ca.if_else(nearest == i, ca.sign(x[i]) + (x[i] == 0), 0.0) for i in range(3)])
    face_point = ca.vertcat(*[ca.if_else(nearest == i, face_normal[i] * half[i], x[i]) for i in range(3)])
    out = outside > 0
    signed = ca.if_else(out, outside, -ca.fmin(depths[0], ca.fmin(depths[1], depths[2])))
    witness = ca.if_else(out, inside, face_point)
    normal = ca.if_else(out, gap / ca.fmax(outside, _TINY), face_normal)
    return signed, witness, normal


def _half(box: Box) -> ca.DM | ca.SX:
    """The box's half extents (symbols when its size is symbolic)."""
    return 0.5 * box.size if isinstance(box.size, ca.SX) else ca.DM(box.half)


def _sorted(values: list[ca.SX]) -> list[ca.SX]:
    """``values`` in increasing order (odd–even transposition: n rounds of fmin/fmax pairs)."""
    values = list(values)
    for round_ in range(len(values)):
        for i in range(round_ % 2, len(values) - 1, 2):
            values[i], values[i + 1] = ca.fmin(values[i], values[i + 1]), ca.fmax(values[i], values[i + 1])
    return values


def _box_segment_parameter(half: ca.DM | ca.SX, u: ca.SX, w: ca.SX) -> ca.SX:
    r"""The t in [0, 1] that minimises the signed box distance φ of x(t) = u + t w (box frame).

    Outside: :math:`f(t) = \sum_i \max(|x_i| - h_i, 0)^2` is convex and piecewise quadratic
    between the (sorted) crossings of the face planes, so :math:`f'` is continuous,
    nondecreasing and linear between them: its zero is found exactly by bracketing it
    between two consecutive crossings and interpolating (or is an end of [0, 1]).
    Inside: the depth :math:`\psi(t) = \max_i(|x_i| - h_i)` is convex and piecewise
    linear, least at an end, a mid-plane crossing (a kink of :math:`|x_i|`) or where two
    faces are equally deep. As :math:`\psi \le \varphi` everywhere and :math:`\psi < 0`
    only inside, the least ψ of those candidates, when negative, is the deepest point of
    a segment that enters the box; otherwise the outside minimiser is the answer."""

    def crossing(numerator: ca.SX, slope: ca.SX) -> ca.SX:
        return ca.if_else(ca.fabs(slope) > 1e-15, numerator / ca.if_else(slope == 0, 1.0, slope), 0.0)

    def slope_at(t: ca.SX) -> ca.SX:  # f'(t) / 2
        x = u + t * w
        return ca.sum1(
            ca.vertcat(*[ca.fmax(ca.fabs(x[i]) - half[i], 0.0) * ca.sign(x[i]) * w[i] for i in range(3)])
        )

    faces = [_clamp(crossing(sign * half[i] - u[i], w[i])) for i in range(3) for sign in (1, -1)]
    breaks = _sorted([ca.SX(0.0), ca.SX(1.0), *faces])
    slopes = [slope_at(t) for t in breaks]
    outside = ca.if_else(slopes[0] >= 0, 0.0, 1.0)  # f' > 0 at 0: t = 0; f' < 0 throughout: t = 1
    for (lo, hi), (s_lo, s_hi) in zip(itertools.pairwise(breaks), itertools.pairwise(slopes), strict=True):
        bracket = ca.logic_and(s_lo < 0, s_hi >= 0)
        rise = s_hi - s_lo
        t = lo - s_lo * (hi - lo) / ca.if_else(rise > 0, rise, 1.0)
        outside = ca.if_else(bracket, _clamp(t, lo, hi), outside)
    inside = [ca.SX(0.0), ca.SX(1.0)]
    inside += [_clamp(crossing(-u[i], w[i])) for i in range(3)]  # mid-planes
    for i, j in itertools.combinations(range(3), 2):  # equally deep below two faces
        for si, sj in itertools.product((1, -1), repeat=2):
            inside.append(_clamp(crossing(half[i] - half[j] - si * u[i] + sj * u[j], si * w[i] - sj * w[j])))
    deepest_t, deepest = ca.SX(0.0), ca.SX(ca.inf)
    for t in inside:
        x = u + t * w
        depth = ca.fmax(ca.fabs(x[0]) - half[0], ca.fmax(ca.fabs(x[1]) - half[1], ca.fabs(x[2]) - half[2]))
        better = depth < deepest
        deepest_t, deepest = ca.if_else(better, t, deepest_t), ca.if_else(better, depth, deepest)
    return ca.if_else(deepest < 0, deepest_t, outside)


def _box_round(box: Box, T_box: ca.SX, shape: Sphere | Capsule, T: ca.SX) -> Contact:
    R, o = T_box[:3, :3], T_box[:3, 3]
    half = _half(box)
    p1, p2 = _segment(shape, T)
    u, w = R.T @ (p1 - o), R.T @ (p2 - p1)
    t = _box_segment_parameter(half, u, w) if isinstance(shape, Capsule) else ca.SX(0.0)
    signed, witness, normal = _box_point(half, u + t * w)
    n = R @ normal
    centre = p1 + t * (p2 - p1)
    return Contact(signed - shape.radius, o + R @ witness, centre - shape.radius * n, n)


def _half_space(T_plane: ca.SX, shape: Shape, T: ca.SX) -> Contact:
    n, o = T_plane[:3, 2], T_plane[:3, 3]
    if isinstance(shape, Box):
        R = T[:3, :3]
        towards = -ca.sign(R.T @ n)  # the corner that reaches lowest along n
        lowest = T[:3, 3] + R @ (towards * _half(shape))
        radius = 0.0
    elif isinstance(shape, (Sphere, Capsule)):
        p1, p2 = _segment(shape, T)
        lowest = ca.if_else(ca.dot(n, p1 - o) <= ca.dot(n, p2 - o), p1, p2)
        radius = shape.radius
    else:
        raise InvalidInputError(f"no closed-form distance between a HalfSpace and a {type(shape).__name__}")
    height = ca.dot(n, lowest - o)
    return Contact(height - radius, lowest - height * n, lowest - radius * n, n)


def contact(shape_a: Shape, T_a: ca.SX, shape_b: Shape, T_b: ca.SX) -> Contact:
    """The signed distance, witness points and normal of two shapes, symbolically.

    Args:
        shape_a, shape_b: the shapes (a pair :func:`closed_form` accepts).
        T_a, T_b: their 4×4 world poses (SX, m).

    Returns:
        Contact: distance, witness points and the normal from a to b.

    Raises:
        InvalidInputError: the pair has no closed-form distance.
    """
    round_ = (Sphere, Capsule)
    if isinstance(shape_a, round_) and isinstance(shape_b, round_):
        P, Q = closest_segment_points(*_segment(shape_a, T_a), *_segment(shape_b, T_b))
        return _round_round(P, shape_a.radius, Q, shape_b.radius)
    if isinstance(shape_a, Box) and isinstance(shape_b, round_):
        return _box_round(shape_a, T_a, shape_b, T_b)
    if isinstance(shape_b, Box) and isinstance(shape_a, round_):
        return _box_round(shape_b, T_b, shape_a, T_a).swapped()
    if isinstance(shape_a, HalfSpace) and not isinstance(shape_b, HalfSpace):
        return _half_space(T_a, shape_b, T_b)
    if isinstance(shape_b, HalfSpace) and not isinstance(shape_a, HalfSpace):
        return _half_space(T_b, shape_a, T_a).swapped()
    raise InvalidInputError(
        f"no closed-form distance between a {type(shape_a).__name__} and a {type(shape_b).__name__}"
    )


def closed_form(shape_a: Shape | None, shape_b: Shape | None) -> bool:
    """Whether :func:`contact` has a closed form for the two shapes: round shapes, boxes and
    half-spaces, except two boxes and two half-spaces (None: a shape of no such kind)."""
    kinds = (Sphere, Capsule, Box, HalfSpace)
    if not (isinstance(shape_a, kinds) and isinstance(shape_b, kinds)):
        return False
    return not (isinstance(shape_a, Box) and isinstance(shape_b, Box)) and not (
        isinstance(shape_a, HalfSpace) and isinstance(shape_b, HalfSpace)
    )


def piece_names(shape_a: Shape, shape_b: Shape) -> list[str]:
    """The names of the :func:`pieces` of a pair, in order."""
    names = [""]
    for side, shape in (("a", shape_a), ("b", shape_b)):
        if isinstance(shape, Capsule):
            names += [f"{side} end 1", f"{side} end 2"]
    return names


def pieces(shape_a: Shape, T_a: ca.SX, shape_b: Shape, T_b: ca.SX) -> list[tuple[str, Contact]]:
    r"""The distance of two shapes as the least of smooth pieces, each a :class:`Contact`:
    the closest points (``""``), then each end of a capsule's segment against the other
    shape (``"a end 1"``, …). Where the closest points jump (a capsule parallel to a
    face or to another capsule: the nearest set is an interval, and its ends are ends
    of a segment), the end pieces are smooth, so rows on every piece near contact hold
    the distance where a row on the closest points alone would let the far end in.

    Args:
        shape_a, shape_b: the shapes (a pair :func:`closed_form` accepts).
        T_a, T_b: their 4×4 world poses (SX, m).

    Returns:
        list[tuple[str, Contact]]: each piece's name and contact, the closest points first.
    """
    found = [contact(shape_a, T_a, shape_b, T_b)]
    for side, shape, T, other, T_other in (
        ("a", shape_a, T_a, shape_b, T_b),
        ("b", shape_b, T_b, shape_a, T_a),
    ):
        if isinstance(shape, Capsule):
            for end in _segment(shape, T):
                T_end = ca.vertcat(ca.horzcat(T[:3, :3], end), ca.DM([[0.0, 0.0, 0.0, 1.0]]))
                c = contact(_BALL.with_dimensions(radius=shape.radius), T_end, other, T_other)
                found.append(c if side == "a" else c.swapped())
    return list(zip(piece_names(shape_a, shape_b), found, strict=True))


@dataclass(frozen=True)
class Distance:
    """A numeric :class:`Contact`, in the world frame.

    Attributes:
        distance (float): the signed distance, m (negative: penetration depth).
        point_a (numpy.ndarray): the witness point on a, shape ``(3,)``, m.
        point_b (numpy.ndarray): the witness point on b, shape ``(3,)``, m.
        normal (numpy.ndarray): the unit normal from a to b, shape ``(3,)``.
    """

    distance: float
    point_a: np.ndarray
    point_b: np.ndarray
    normal: np.ndarray


@functools.cache
def _pair_function(shape_a: Shape, shape_b: Shape) -> ca.Function:
    T_a, T_b = ca.SX.sym("T_a", 4, 4), ca.SX.sym("T_b", 4, 4)
    c = contact(shape_a, T_a, shape_b, T_b)
    return ca.Function("contact", [T_a, T_b], [c.distance, c.point_a, c.point_b, c.normal])


def distance(shape_a: Shape, pose_a: Any, shape_b: Shape, pose_b: Any) -> Distance:
    """The signed distance between two shapes, with the witness points and the normal from
    a to b (see :func:`contact`).

    Args:
        shape_a, shape_b: the shapes (a pair with a closed-form distance).
        pose_a, pose_b: their 4×4 world poses (rigid transforms, m).

    Returns:
        Distance: the numeric contact.

    Raises:
        InvalidInputError: not shapes, not rigid transforms, or no closed-form distance.
    """
    for shape, name in ((shape_a, "shape_a"), (shape_b, "shape_b")):
        if not isinstance(shape, Shape):
            raise InvalidInputError(f"{name} must be a qpik.collision shape, got {shape!r}")
    T_a, T_b = rigid_transform(pose_a, "pose_a"), rigid_transform(pose_b, "pose_b")
    d, p_a, p_b, n = _pair_function(shape_a, shape_b)(T_a, T_b)
    return Distance(float(d), np.array(p_a).ravel(), np.array(p_b).ravel(), np.array(n).ravel())
