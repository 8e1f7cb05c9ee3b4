r"""The MPC scene: the UR5e's tool follows a square with sharp corners under tight
velocity and acceleration limits, once with the per-step :class:`~qpik.Controller`
and once with :class:`~qpik.MPC`, which sees the path coming.

The square (side :data:`SIDE`, in the vertical plane in front of the arm) is run at a
constant speed, so the target's velocity turns by 90° at each corner. A per-step
controller learns of the turn when it happens and, its joint accelerations bounded,
overshoots; the MPC's preview (:meth:`~qpik.MPC.set_reference` with the path as a
function of time) starts turning before the corner. Both get the same tasks (a frame
task, position weight 1 and orientation weight 0.1, and a small damping task) and
the same joint position, velocity and acceleration limits; the controller also gets
the path's velocity as feed-forward.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from qpik.constraints import JointAccelerationLimits, JointPositionLimits, JointVelocityLimits
from qpik.controller import Controller
from qpik.mpc import MPC
from qpik.robot import Robot
from qpik.robots import ur5e
from qpik.tasks import DampingTask, FrameTask

SIDE = 0.2  # m
SPEED = 0.25  # m/s along the square
V_MAX = 1.0  # rad/s, every joint
A_MAX = 4.0  # rad/s², every joint
DT = 0.01  # s
HORIZON = 20


@dataclass
class TrackingRun:
    """One controller's run: one row per step."""

    name: str
    t: np.ndarray
    target: np.ndarray  # (steps, 3) m
    tool: np.ndarray  # (steps, 3) m, after the step
    error: np.ndarray  # m
    qd: np.ndarray  # (steps, n)
    step_time: np.ndarray  # s

    @property
    def acceleration(self) -> np.ndarray:
        """Joint accelerations between consecutive commands (rad/s²), from rest."""
        return np.diff(self.qd, axis=0, prepend=np.zeros((1, self.qd.shape[1]))) / DT


class SquarePath:
    """The square as a function of time: position, velocity and the pose (the start
    orientation held)."""

    def __init__(self, start: np.ndarray) -> None:
        self.start = start
        corner = start[:3, 3]
        self.corners = corner + SIDE * np.array([[0, 0, 0], [0, 1, 0], [0, 1, -1], [0, 0, -1], [0, 0, 0]])
        self.lap = 4 * SIDE / SPEED

    def position(self, t: float) -> np.ndarray:
        s = (t % self.lap) / self.lap * 4
        k = min(int(s), 3)
        return self.corners[k] + (s - k) * (self.corners[k + 1] - self.corners[k])

    def velocity(self, t: float) -> np.ndarray:
        k = min(int((t % self.lap) / self.lap * 4), 3)
        edge = self.corners[k + 1] - self.corners[k]
        return SPEED * edge / np.linalg.norm(edge)

    def pose(self, t: float) -> np.ndarray:
        T = self.start.copy()
        T[:3, 3] = self.position(t)
        return T


def _limits() -> list:
    return [JointPositionLimits(), JointVelocityLimits(V_MAX), JointAccelerationLimits(A_MAX)]


def run_square(
    laps: float = 1.0, robot: Robot | None = None, solver: str | None = None
) -> tuple[TrackingRun, TrackingRun]:
    """Both runs over ``laps`` of the square: (per-step controller, MPC with ``solver``,
    default qpOASES)."""
    robot = robot or ur5e()
    q_start = robot.q_neutral.copy()
    path = SquarePath(robot.fk(q_start))
    steps = round(laps * path.lap / DT)
    runs = []
    for name in ("per-step controller", f"MPC, horizon {HORIZON}"):
        track = FrameTask(position_weight=1.0, orientation_weight=0.1)
        tasks = [track, DampingTask(1e-4)]
        track.set_target(path.pose(0.0))
        mpc, controller = None, None
        if name.startswith("MPC"):
            mpc = MPC(robot, tasks, _limits(), horizon=HORIZON, dt=DT, solver=solver or "qpoases")
            mpc.set_reference(track, path.pose)  # stage k's target: the path at t + k·dt
        else:
            controller = Controller(robot, tasks, _limits())
        q = q_start.copy()
        rows = []
        for k in range(steps):
            t = (k + 1) * DT  # where the target is at the end of the step
            begin = time.perf_counter()
            if mpc is not None:
                qd = mpc.step(q)
            else:
                assert controller is not None
                track.set_target(path.pose(t), np.r_[path.velocity(t), np.zeros(3)])
                qd = controller.step(q, DT)
            elapsed = time.perf_counter() - begin
            q = robot.integrate(q, qd, DT)
            tool, target = robot.fk(q)[:3, 3], path.position(t)
            rows.append((t, target, tool, qd.copy(), elapsed))
        runs.append(
            TrackingRun(
                name,
                np.array([r[0] for r in rows]),
                np.array([r[1] for r in rows]),
                np.array([r[2] for r in rows]),
                np.linalg.norm(np.array([r[2] - r[1] for r in rows]), axis=1),
                np.array([r[3] for r in rows]),
                np.array([r[4] for r in rows]),
            )
        )
    return runs[0], runs[1]


def report(runs: tuple[TrackingRun, TrackingRun]) -> str:
    """A plain-text comparison of the two runs."""
    lines = [
        f"UR5e on a {SIDE * 100:.0f} cm square at {SPEED:.2f} m/s, joint limits "
        f"{V_MAX:g} rad/s and {A_MAX:g} rad/s², dt {DT * 1e3:.0f} ms",
        f"  {'':24} {'RMS error':>10} {'max error':>10} {'peak |q̇|':>10} {'peak |q̈|':>10} {'step (med)':>11}",
    ]
    for run in runs:
        lines.append(
            f"  {run.name:24} {np.sqrt(np.mean(run.error**2)) * 1e3:8.2f}mm {run.error.max() * 1e3:8.2f}mm "
            f"{np.abs(run.qd).max():6.3f}/{V_MAX:g} {np.abs(run.acceleration).max():6.2f}/{A_MAX:g} "
            f"{np.median(run.step_time) * 1e3:8.3f} ms"
        )
    ratio = runs[0].error.max() / max(runs[1].error.max(), 1e-12)
    later = [run.error[run.t > 0.3].max() for run in runs]  # after the start from rest
    lines.append(
        f"  the preview cuts the largest error {ratio:.1f}×; after the start from rest (t > 0.3 s), "
        f"{later[0] * 1e3:.1f} mm against {later[1] * 1e3:.1f} mm"
    )
    return "\n".join(lines)
