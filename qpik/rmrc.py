r"""Resolved-rate motion control along a Cartesian path: the notes' §3 and §4.4, side by side.

``follow(robot, path, dt, method)`` drives the frame along ``path`` with one of the
notes' laws and records what happened:

- ``"euler"`` (§3, §4.4): :math:`\dot q = J^\dagger \dot x_d`, integrated with Euler
  steps. Nothing measures the pose, so the error of every step adds up: it drifts.
- ``"iterated"`` (§4.4.1): the Euler step, then Newton iterations
  :math:`q \leftarrow q + J^\dagger \Delta x` (position and quaternion difference) on the
  pose of the end of the step until :math:`\|\Delta q\| < 10^{-10}` (at most 20).
- ``"error_correction"`` (§4.4.2): :math:`\dot q = J^\dagger(\dot x_d + \gamma\,\Delta x)`,
  with :math:`\Delta x` the pose error at the start of the step and :math:`\gamma` =
  ``gain`` (1/s; default :math:`1/\Delta t`).
- ``"qp"`` (§4.4.3): the per-step QP of :class:`~qpik.Controller`, a frame task with the
  same feed-forward and gain, under the joint position and velocity limits.

The first three use the Moore–Penrose pseudo-inverse and know nothing of the limits;
the QP does. ``path`` is a callable ``t -> pose`` or ``t -> (pose, twist)`` (twist
``[v; ω]`` in the world frame; without one it is taken from a central difference), or
an array of poses (K, 4, 4), one per step from t = 0.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from qpik import spatial
from qpik._checks import joint_vector, non_negative, positive, rigid_transform
from qpik.constraints import JointPositionLimits, JointVelocityLimits
from qpik.controller import Controller
from qpik.exceptions import InvalidInputError
from qpik.robot import Robot
from qpik.tasks import FrameTask

METHODS = ("euler", "iterated", "error_correction", "qp")
_NEWTON_STEP, _NEWTON_ITERATIONS = 1e-10, 20


@dataclass(frozen=True)
class Trajectory:
    """A run of :func:`follow` of K steps.

    Attributes:
        t (numpy.ndarray): the times, shape ``(K+1,)``, s, from 0.
        q (numpy.ndarray): the joint values, shape ``(K+1, n)``, rad or m.
        qd (numpy.ndarray): the commanded rates, shape ``(K, n)``, rad/s or m/s.
        position_error (numpy.ndarray): the frame's position error against the path,
            shape ``(K+1,)``, m.
        orientation_error (numpy.ndarray): its orientation error, shape ``(K+1,)``, rad.
        method (str): the law that ran.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray
    method: str


def circle(start: Any, radius: float, period: float) -> Callable[[float], tuple[np.ndarray, np.ndarray]]:
    """A path for :func:`follow`: from the pose ``start`` (4×4), a horizontal circle of
    ``radius`` (m) run once every ``period`` (s), counter-clockwise seen from above, the
    orientation held; ``t -> (pose, twist)``.

    Args:
        start: the 4×4 pose at t = 0 (m).
        radius: > 0, m.
        period: > 0, s.

    Returns:
        a function of t (s) giving the 4×4 pose and its twist ``[v; ω]`` (m/s, rad/s).

    Raises:
        InvalidInputError: ``start`` is not a rigid transform, or radius or period not positive.
    """
    T0 = rigid_transform(start, "start")
    r, w = positive(radius, "radius"), 2.0 * np.pi / positive(period, "period")

    def path(t: float) -> tuple[np.ndarray, np.ndarray]:
        pose = T0.copy()
        pose[:3, 3] += r * np.array([np.cos(w * t) - 1.0, np.sin(w * t), 0.0])
        return pose, np.r_[r * w * np.array([-np.sin(w * t), np.cos(w * t), 0.0]), np.zeros(3)]

    return path


def _sampler(
    path: Any, dt: float, steps: int | None
) -> tuple[Callable[[float], tuple[np.ndarray, np.ndarray]], int]:
    """``t -> (pose, twist)`` and the number of steps."""
    if callable(path):
        if steps is None:
            raise InvalidInputError("a path given as a function needs steps=")

        def sample(t: float) -> tuple[np.ndarray, np.ndarray]:
            value = path(t)
            if isinstance(value, tuple):
                pose, twist = value
                return rigid_transform(pose, "path pose"), np.asarray(twist, dtype=float).reshape(6)
            before, after = (
                rigid_transform(path(t - 1e-6), "path pose"),
                rigid_transform(path(t + 1e-6), "path pose"),
            )
            return rigid_transform(value, "path pose"), _twist(before, after, 2e-6)

        return sample, steps
    poses = np.asarray(path, dtype=float)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4) or len(poses) < 2:
        raise InvalidInputError(
            f"path must be a function of time or poses (K, 4, 4), got shape {poses.shape}"
        )
    for k in range(len(poses)):
        rigid_transform(poses[k], f"path[{k}]")
    count = len(poses) - 1 if steps is None else steps

    def sample_array(t: float) -> tuple[np.ndarray, np.ndarray]:
        k = min(round(t / dt), len(poses) - 1)
        a, b = poses[max(k - 1, 0)], poses[min(k + 1, len(poses) - 1)]
        span = dt * (min(k + 1, len(poses) - 1) - max(k - 1, 0))
        return poses[k], _twist(a, b, span)

    return sample_array, count


def _twist(a: np.ndarray, b: np.ndarray, span: float) -> np.ndarray:
    """The twist that carries pose a to pose b in ``span`` seconds (world frame)."""
    return np.r_[(b[:3, 3] - a[:3, 3]) / span, spatial.so3_log(b[:3, :3] @ a[:3, :3].T) / span]


def _errors(robot: Robot, q: np.ndarray, frame: str | None, pose: np.ndarray) -> tuple[float, float]:
    e = spatial.pose_error(robot.fk(q, frame), pose)
    return float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))


def follow(
    robot: Robot,
    path: Any,
    dt: float,
    method: str = "euler",
    gain: float | None = None,
    q0: Any = None,
    steps: int | None = None,
    frame: str | None = None,
) -> Trajectory:
    r"""Follow ``path`` with the law ``method`` (module docstring) for ``steps`` steps of ``dt``
    seconds (an array of poses sets them), from ``q0`` (default the robot's neutral
    configuration).

    Args:
        robot: the robot.
        path: ``t -> pose`` or ``t -> (pose, twist)`` (4×4 in m; twist ``[v; ω]`` in m/s and
            rad/s, world frame), or poses of shape ``(K+1, 4, 4)``, one per step from t = 0.
        dt: the step, s.
        method: ``"euler"``, ``"iterated"``, ``"error_correction"`` or ``"qp"``.
        gain: :math:`\gamma`, 1/s, for ``"error_correction"`` and ``"qp"`` (default 1/dt).
        q0: the start, shape ``(n,)`` (rad or m).
        steps: the number of steps (required for a path given as a function).
        frame: the frame that follows the path (default the tip).

    Returns:
        Trajectory: times, joints, rates and errors.

    Raises:
        InvalidInputError: an unknown method, a bad path, ``dt`` or ``gain``, or a function
            path without ``steps``.
    """
    if method not in METHODS:
        raise InvalidInputError(f"method must be one of {METHODS}, got {method!r}")
    dt = positive(dt, "dt")
    gamma = 1.0 / dt if gain is None else non_negative(gain, "gain")
    sample, count = _sampler(path, dt, steps)
    q = robot.q_neutral.copy() if q0 is None else joint_vector(q0, robot.n, "q0")
    controller, task = None, None
    if method == "qp":
        task = FrameTask(frame, gain=gain, lm_damping=0.0)  # the notes' QP, undamped
        controller = Controller(robot, [task], [JointPositionLimits(), JointVelocityLimits()])
    qs, qds, errors = [q.copy()], [], [_errors(robot, q, frame, sample(0.0)[0])]
    for k in range(count):
        t, t_next = k * dt, (k + 1) * dt
        pose, twist = sample(t)
        if method == "qp":
            assert task is not None and controller is not None
            task.set_target(pose, twist)  # as error correction: the error at the start of the step
            qd = controller.step(q, dt)
        else:
            T, J = robot.fk_jacobian(q, frame)
            command = twist if method != "error_correction" else twist + gamma * spatial.pose_error(T, pose)
            qd = np.linalg.pinv(J) @ command
        q = robot.integrate(q, qd, dt)
        if method == "iterated":
            q = _newton(robot, q, frame, sample(t_next)[0])
            qd = (q - qs[-1]) / dt
        qs.append(q.copy())
        qds.append(qd)
        errors.append(_errors(robot, q, frame, sample(t_next)[0]))
    e = np.array(errors)
    return Trajectory(dt * np.arange(count + 1), np.array(qs), np.array(qds), e[:, 0], e[:, 1], method)


def _newton(robot: Robot, q: np.ndarray, frame: str | None, pose: np.ndarray) -> np.ndarray:
    """The notes' iterated Jacobian to ``pose`` from q (no limits, as the notes have it)."""
    for _ in range(_NEWTON_ITERATIONS):
        T, J = robot.fk_jacobian(q, frame)
        dx = np.r_[pose[:3, 3] - T[:3, 3], spatial.orientation_error(T[:3, :3], pose[:3, :3], "quaternion")]
        dq = np.linalg.pinv(J) @ dx
        q = q + dq
        if np.linalg.norm(dq) < _NEWTON_STEP:
            break
    return q
