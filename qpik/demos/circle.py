r"""The main demo: an arm tracks a Cartesian circle under joint limits, with strict priorities.

Level 0: a :class:`~qpik.tasks.PositionTask` follows the circle, with its velocity as
feed-forward and a drift-correcting gain. Level 1: a :class:`~qpik.tasks.PostureTask`
pulls the joints towards the neutral pose, acting only in what the circle leaves free
(for a 6-DOF arm tracking a point, a 3-D self-motion that shapes elbow and wrist).
Constraints: joint position limits (no overshoot) and joint velocity limits.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from qpik.constraints import JointPositionLimits, JointVelocityLimits
from qpik.controller import Controller
from qpik.manipulability import manipulability
from qpik.robot import Robot
from qpik.tasks import PositionTask, PostureTask


@dataclass
class CircleRun:
    """Time series of one run (one row per step)."""

    robot: Robot
    solver: str
    dt: float
    radius: float  # m
    period: float  # s
    t: np.ndarray
    q: np.ndarray  # steps × n, after each step
    qd: np.ndarray  # steps × n
    error: np.ndarray  # m, tip position error after each step
    manipulability: np.ndarray  # Yoshikawa's, of the position rows the tip can move along
    step_time: np.ndarray  # s, wall time of Controller.step
    solve_time: np.ndarray  # s, as the backend reports it
    iterations: np.ndarray  # the backends' iterations (0: no level's QP needed a backend)


def circle(center: np.ndarray, radius: float, period: float, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity on a horizontal circle through ``center + [radius, 0, 0]``."""
    w = 2.0 * np.pi / period
    p = center + radius * np.array([np.cos(w * t), np.sin(w * t), 0.0])
    v = radius * w * np.array([-np.sin(w * t), np.cos(w * t), 0.0])
    return p, v


def run_circle(
    robot: Robot,
    solver: str = "daqp",
    steps: int = 1000,
    dt: float = 0.01,
    radius: float = 0.1,
    period: float = 4.0,
    gain: float = 20.0,
) -> CircleRun:
    """Run the demo and record everything the report and the plot need."""
    q = robot.q_neutral.copy()
    center = robot.fk(q)[:3, 3] - np.array([radius, 0.0, 0.0])
    track = PositionTask(gain=gain)
    posture = PostureTask(robot.q_neutral, weight=1.0, gain=2.0, priority=1)
    controller = Controller(
        robot, [track, posture], [JointPositionLimits(), JointVelocityLimits()], solver=solver
    )
    moving = list(robot.twist_rows(position_only=True))  # a planar arm's x and y
    rows: dict[str, list[Any]] = {
        k: [] for k in ("q", "qd", "error", "manipulability", "step_time", "solve_time", "iterations")
    }
    for k in range(steps):
        p, v = circle(center, radius, period, k * dt)
        track.set_target(p, v)
        start = time.perf_counter()
        qd = controller.step(q, dt)
        rows["step_time"].append(time.perf_counter() - start)
        rows["solve_time"].append(controller.last.solve_time)
        rows["iterations"].append(controller.last.iterations)
        q = robot.integrate(q, qd, dt)
        T, J = robot.fk_jacobian(q)
        rows["q"].append(q)
        rows["qd"].append(qd)
        rows["error"].append(np.linalg.norm(T[:3, 3] - circle(center, radius, period, (k + 1) * dt)[0]))
        rows["manipulability"].append(manipulability(J[moving]))
    arrays = {name: np.array(values) for name, values in rows.items()}
    t = dt * np.arange(1, steps + 1)
    return CircleRun(robot=robot, solver=solver, dt=dt, radius=radius, period=period, t=t, **arrays)


def report(run: CircleRun) -> str:
    """The demo's table."""
    robot = run.robot
    speed = np.abs(run.qd) / robot.v_max
    j_speed = int(np.unravel_index(np.argmax(speed), speed.shape)[1])
    room = np.minimum(run.q - robot.q_min, robot.q_max - run.q)
    j_room = int(np.unravel_index(np.argmin(room), room.shape)[1])
    us = 1e6
    lines = [
        f"{robot.name} tracks a circle (radius {run.radius:g} m, one lap in {run.period:g} s) for "
        f"{len(run.t) * run.dt:.1f} s with '{run.solver}' ({len(run.t)} steps of {run.dt * 1e3:.0f} ms); "
        "posture at priority 1",
        f"  {'quantity':<38}{'value':>14}",
        f"  {'tracking error RMS':<38}{np.sqrt(np.mean(run.error**2)) * 1e3:>11.4f} mm",
        f"  {'tracking error max':<38}{np.max(run.error) * 1e3:>11.4f} mm",
        f"  {'peak joint speed / its limit':<38}{speed.max() * 100:>12.1f} %"
        f"  ({robot.joint_names[j_speed]}: {np.abs(run.qd[:, j_speed]).max():.3f} of "
        f"{robot.v_max[j_speed]:.3f} rad/s)",
        f"  {'closest approach to a joint limit':<38}{room.min():>10.4f} rad  ({robot.joint_names[j_room]})",
        f"  {'manipulability (position) min / max':<38}{run.manipulability.min():>7.4f} / "
        f"{run.manipulability.max():.4f}",
        f"  {'step time median / p99':<38}{np.median(run.step_time) * us:>7.1f} / "
        f"{np.percentile(run.step_time, 99) * us:.1f} µs",
        f"  {'backend solve time median / p99':<38}{_solve_times(run.solve_time, run.iterations)}",
    ]
    return "\n".join(lines)


def _solve_times(seconds: np.ndarray, iterations: np.ndarray) -> str:
    """The backend's solve times, median / p99 in µs over the steps that called it; "n/a"
    when none did (every level's minimiser met its bounds: the step needs no backend) or
    it timed none of its solves (a backend that cannot time its solve reports 0)."""
    ran = iterations > 0
    if not np.any(ran):
        return f"{'n/a':>7} (no step needed the backend: each level's minimiser met its bounds)"
    timed = seconds[ran]
    if not np.any(timed > 0.0):
        return f"{'n/a':>7} (the backend does not time its solves)"
    us = 1e6
    return (
        f"{np.median(timed) * us:>7.1f} / {np.percentile(timed, 99) * us:.1f} µs "
        f"({np.count_nonzero(ran)} of {ran.size} steps called it)"
    )
