r"""How far ahead of the minimum distance a pair must be watched for the arm to brake in time.

A pair's rows hold its distance only where they exist, within the influence distance.
With joint acceleration limits, an arm that enters that zone fast cannot slow down to
what the rows allow at once, and the QP has no answer. The room braking needs is
bounded per pair: along its row r (the rate of change of distance per joint rate,
:math:`\dot d = r^T\dot q`) the arm approaches at most at :math:`V = \sum_j |r_j| v_j`
and brakes at :math:`\beta = \sum_j |r_j| a_j`, so braking at half of that (the rows'
own rule, :func:`~qpik.constraints.collision_avoidance._rate`) takes

.. math:: \frac{V^2}{\beta} \le \tau V, \qquad \tau = \max_j \frac{v_j}{a_j}

(the mediant inequality: :math:`V/\beta \le \max_j v_j/a_j`). :math:`|r_j|` is at most the
norm of column j of the pair's relative point Jacobian, which :func:`braking_reach`
bounds at the shapes' origins plus each shape's bounding radius times the joint's
angular rate, and takes the largest over random configurations.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from qpik.collision.obstacle import Obstacle
from qpik.collision.pairs import Pair
from qpik.collision.screening import bounding_radius

SAMPLES = 64  # random configurations (fixed seed, within the joint limits)
MOST = 0.5  # m: no pair is watched farther ahead than this
STEP = 0.01  # m: one more step of travel, at the sampled speeds, for a discrete controller


def braking_reach(
    robot: Any, pairs: Sequence[Pair], v_max: Sequence[float], a_max: Sequence[float]
) -> list[float]:
    """For each pair, the distance (m) beyond the minimum distance from which braking at
    half the acceleration limits ``a_max`` stops the arm approaching at up to ``v_max``
    (see the module docstring), at most :data:`MOST`; 0 where a joint has no limit."""
    v, a = np.asarray(v_max, dtype=float), np.asarray(a_max, dtype=float)
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(a))):
        return [0.0] * len(pairs)
    tau = float(np.max(v / a))
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    samples = np.random.default_rng(1).uniform(lo, hi, (SAMPLES, robot.n))
    frames = sorted({p.a.frame for p in pairs} | {p.b.frame for p in pairs if not isinstance(p.b, Obstacle)})
    fastest = np.zeros(len(pairs))
    for q in samples:
        jacobian = {f: robot.jacobian(q, f) for f in frames}
        for k, pair in enumerate(pairs):
            columns = _columns(robot, q, pair.a, jacobian)
            if not isinstance(pair.b, Obstacle):
                linear, angular = columns
                other_linear, other_angular = _columns(robot, q, pair.b, jacobian)
                columns = (linear - other_linear, angular + other_angular)
            linear, angular = columns
            speed = float((np.linalg.norm(linear, axis=0) + angular) @ v)
            fastest[k] = max(fastest[k], speed)
    return [min(MOST, tau * s + STEP) for s in fastest]


def _columns(
    robot: Any, q: np.ndarray, item: Any, jacobian: dict[str, np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """The linear Jacobian (3×n) of the shape's origin, and its bounding radius times each
    joint's angular rate (n): together they bound the speed of any point of the shape."""
    J = jacobian[item.frame]
    T = robot.fk(q, item.frame)
    centre = (T @ item.offset)[:3, 3]
    arm = centre - T[:3, 3]
    linear = J[:3] - np.cross(arm, J[3:].T).T
    return linear, bounding_radius(item.shape) * np.linalg.norm(J[3:], axis=0)
