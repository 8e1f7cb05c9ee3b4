r"""How far beyond the influence distance pairs must be watched for the arm to brake in time.

A pair's rows hold its distance only where they exist, within the influence distance.
With joint acceleration limits, an arm that enters that zone fast cannot slow down at
once to what the rows allow, and the QP has no answer. The rows let a pair approach at
most as fast as it can still brake at :math:`\beta/4`, with :math:`\beta = \sum_j |r_j|
a_j` its braking deceleration (r its row, :math:`\dot d = r^T\dot q`;
:func:`~qpik.constraints.collision_avoidance._rate`); from its speed
:math:`s = |r^T\dot q|` that takes the distance

.. math:: \frac{2 s^2}{\beta} \le 2\tau s, \qquad \tau = \max_j \frac{|\dot q_j|}{a_j}

(the mediant inequality: :math:`s/\beta \le \max_j |\dot q_j|/a_j`), plus a step of
travel :math:`s\Delta t`. Any two points of the robot separate or close at most at
:math:`S = 2\sum_j \ell_j |\dot q_j|`, with :math:`\ell_j` the largest distance of a robot
shape from joint j's axis (its lever; 1 for a prismatic joint). So every pair is
watched out to the influence distance plus :math:`S(2\tau + \Delta t)`, computed at
every step from the last command: nothing extra at rest, the room braking needs when
fast (:func:`room_function`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from qpik.collision.extent import bounding_radius
from qpik.collision.geometry import LinkGeometry

SAMPLES = 64  # random configurations (fixed seed, within the joint limits) for the levers


def levers(robot: Any, shapes: Sequence[LinkGeometry]) -> np.ndarray:
    """For each joint, the largest distance (m) of any of ``shapes`` from its axis over
    random configurations (1 for a prismatic joint: its rate is a speed already), grown
    by a tenth for the configurations not sampled."""
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    samples = np.random.default_rng(1).uniform(lo, hi, (SAMPLES, robot.n))
    axes_of = ca.Function("axes", [robot.symbolic.q], list(robot.symbolic.joint_axes()))
    frames = sorted({s.frame for s in shapes})
    longest = np.zeros(robot.n)
    for q in samples:
        axes, points = (np.array(x) for x in axes_of(q))
        poses = {f: robot.fk(q, f) for f in frames}
        for shape in shapes:
            centre = (poses[shape.frame] @ shape.offset)[:3, 3]
            arm = np.linalg.norm(np.cross(centre[:, None] - points, axes, axis=0), axis=0)
            longest = np.maximum(longest, arm + bounding_radius(shape.shape))
    prismatic = np.array([joint.kind == "prismatic" for joint in robot.joints])
    return np.where(prismatic, 1.0, 1.1 * longest)


def room_function(
    name: str, robot: Any, shapes: Sequence[LinkGeometry], a_max: Sequence[float]
) -> ca.Function:
    r"""``(qd_prev, dt)`` → the distance (m) beyond the influence distance to watch (see the
    module docstring); 0 where a joint has no acceleration limit (none given: 0)."""
    qd, dt = ca.SX.sym("qd_prev", robot.n), ca.SX.sym("dt")
    a = np.asarray(a_max, dtype=float)
    if a.size != robot.n or not np.all(np.isfinite(a)):
        return ca.Function(f"{name}_room", [qd, dt], [ca.SX(0.0)])
    speed = 2.0 * ca.dot(ca.DM(levers(robot, shapes)), ca.fabs(qd))
    stopping = ca.mmax(ca.fabs(qd) / ca.DM(a))
    return ca.Function(f"{name}_room", [qd, dt], [speed * (2.0 * stopping + dt)])
