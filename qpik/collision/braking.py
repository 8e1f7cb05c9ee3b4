r"""How far beyond the influence distance pairs must be watched for the arm to brake in time.

A pair's rows hold its distance only where they exist, within the influence distance.
With joint acceleration limits, an arm that enters that zone fast cannot slow down at
once to what the rows allow, and the QP has no answer. The rows let a pair close at
most as fast as it can still brake at :math:`\beta' = \kappa\beta` (κ = :data:`SHARE`),
with :math:`\beta = \sum_j |r_j| a_j` its braking deceleration (r its row, :math:`\dot d =
r^T\dot q + n^T v_b`; :func:`~qpik.constraints.collision_avoidance._rate`): from a closing
speed c, braking at β' in steps of Δt stops within :math:`g` of the minimum distance where
:math:`\sqrt{2\beta' g} - \beta'\Delta t/2 \ge c`, i.e. from

.. math:: g \ \ge\ \frac{c^2}{2\beta'} + \frac{c\,\Delta t}{2} + \frac{\beta'\Delta t^2}{8}

(the last term, under 0.1 mm for any arm, the influence distance holds). The closing
speed has two parts, :math:`c = s + w`: the arm's own, :math:`s = -r^T\dot q \le S`, and
a moving obstacle's approach along the normal, :math:`w = -n^T v_b \le W`. Then, with
:math:`m = 1/(2\kappa)`,

.. math:: \frac{c^2}{2\beta'} = m\,\frac{s^2 + 2 s w + w^2}{\beta}
          \ \le\ m\,\tau s + 2m\,\tau w + m\,T_v w,
          \qquad \tau = \max_j \frac{|\dot q_j|}{a_j},\quad T_v = \max_j \frac{v_j}{a_j}

by the mediant inequality twice: :math:`s/\beta \le \sum_j |r_j||\dot q_j| / \sum_j |r_j|
a_j \le \tau`, and, for a pair the arm can retreat from at all (:math:`w \le \sum_j
|r_j| v_j`, the fastest it can open within the velocity limits v), :math:`w/\beta \le
T_v`. :math:`w/\beta'` is the time the arm needs to reach the retreat speed w, at
most :math:`2m T_v`; :math:`w^2/(2\beta')` the distance the pair closes meanwhile. Any two
points of the robot separate or close at most at :math:`S = 2\sum_j \ell_j |\dot q_j|`,
with :math:`\ell_j` the largest distance of a robot shape from joint j's axis (its
lever; 1 for a prismatic joint), and a point of an obstacle moves at most at
:math:`W = \|v\| + \|\omega\| R` (its twist; R its bounding radius, 0 for a half-space,
whose rotation is not counted). So a pair of the robot's own shapes is watched out to
the influence distance plus

.. math:: S\,(m\tau + \Delta t)

and a pair with obstacle k out to that plus :math:`W_k\,(2m\tau + m T_v + \Delta t)`, the
obstacle's travel over the arm's reaction time, computed at every step from the last
command and the obstacles' twists (:func:`room_function`): nothing extra at rest beside
a static obstacle, the room braking needs when fast. Without velocity limits
:math:`T_v` is taken as 0 (the retreat's own distance is then not watched for).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from qpik.collision.extent import bounding_radius
from qpik.collision.geometry import LinkGeometry

SAMPLES = 64  # random configurations (fixed seed, within the joint limits) for the levers
# κ: the share of a pair's braking deceleration β its rows plan to brake with (why an
# eighth: qpik.constraints.collision_avoidance._rate)
SHARE = 0.125


@dataclass(frozen=True)
class JointRates:
    """The problem's joint limits that the collision rows read (empty: none in the problem):
    ``accelerations`` a (rad/s² or m/s²) and ``velocities`` v (rad/s or m/s), one per joint."""

    accelerations: tuple[float, ...] = ()
    velocities: tuple[float, ...] = ()

    @staticmethod
    def of(limits: Any, n: int) -> JointRates:
        """From a build context's ``limits`` (``"a_max"``, ``"v_max"``), for ``n`` joints."""
        a, v = (tuple(float(x) for x in limits.get(key, ())) for key in ("a_max", "v_max"))
        return JointRates(a if len(a) == n else (), v if len(v) == n else ())

    @property
    def braking(self) -> bool:
        """Every joint has a finite acceleration limit: pairs have a braking deceleration."""
        return bool(self.accelerations) and all(np.isfinite(self.accelerations))

    @property
    def retreating(self) -> bool:
        """Every joint has a finite velocity limit: pairs have a fastest retreat."""
        return bool(self.velocities) and all(np.isfinite(self.velocities))


NO_RATES = JointRates()  # no joint limits in the problem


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
    name: str,
    robot: Any,
    shapes: Sequence[LinkGeometry],
    rates: JointRates,
    obstacles: Sequence[Any] = (),
) -> ca.Function:
    r"""``(qd_prev, dt, *obstacle arrays)`` → the distance (m) beyond the influence distance
    to watch (see the module docstring): first for the robot's own pairs, then for the
    pairs with each obstacle (its array: pose 16, twist 6); all 0 where a joint has no
    acceleration limit."""
    qd, dt = ca.SX.sym("qd_prev", robot.n), ca.SX.sym("dt")
    data = [ca.SX.sym(f"obstacle{k}", o.parameter_count) for k, o in enumerate(obstacles)]
    if not rates.braking:
        return ca.Function(f"{name}_room", [qd, dt, *data], [ca.DM.zeros(len(obstacles) + 1)])
    a = ca.DM(rates.accelerations)
    speed = 2.0 * ca.dot(ca.DM(levers(robot, shapes)), ca.fabs(qd))
    stopping = ca.mmax(ca.fabs(qd) / a)
    m = 0.5 / SHARE
    own = speed * (m * stopping + dt)
    pairs = zip(rates.velocities, rates.accelerations, strict=True)
    retreat = max(v / a_j for v, a_j in pairs) if rates.retreating else 0.0
    rooms = [own]
    for obstacle, x in zip(obstacles, data, strict=True):
        radius = bounding_radius(obstacle.shape)
        approach = ca.norm_2(x[16:19]) + (ca.norm_2(x[19:22]) * radius if np.isfinite(radius) else 0.0)
        rooms.append(own + approach * (2.0 * m * stopping + m * retreat + dt))
    return ca.Function(f"{name}_room", [qd, dt, *data], [ca.vertcat(*rooms)])
