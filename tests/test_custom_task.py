"""Writing a task: the documented example. A task is its error; qpik differentiates it.

Two custom tasks, each only an ``error``:

- ``Upright`` keeps the tool's z-axis vertical (a carried glass of water);
- ``ElbowHeight`` holds a frame's origin at a height, with the height a parameter the
  user changes while the controller runs.

The base class applies weight, gain, feed-forward and damping; ``A = -de/dq`` comes from
CasADi's automatic differentiation, checked here against central differences.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import qpik
from qpik import constraints as qc


class Upright(qpik.tasks.Task):
    r"""Keep a frame's z-axis vertical: :math:`e = e_z - R(q)\,e_z` (3 rows)."""

    def __init__(self, frame: str | None = None, **options: object) -> None:
        super().__init__(**options)
        self.frame = frame

    def error(self, ctx: qpik.tasks.BuildContext) -> ca.SX:
        frame = ctx.robot.tip if self.frame is None else self.frame
        return ca.DM([0.0, 0.0, 1.0]) - ctx.chain.pose(frame)[:3, 2]


class ElbowHeight(qpik.tasks.Task):
    r"""Hold a frame's origin at height h (m): :math:`e = h - z(q)` (1 row)."""

    def __init__(self, frame: str, height: float, **options: object) -> None:
        super().__init__(**options)
        self.frame = frame
        self.height = self.parameter("height", height)  # a live view: write it in place

    def error(self, ctx: qpik.tasks.BuildContext) -> ca.SX:
        return ctx.params["height"] - ctx.chain.point(self.frame)[2]


def _central_differences(robot: qpik.Robot, task: qpik.tasks.Task, q: np.ndarray, h: float = 1e-6):
    """-de/dq by central differences of the public ``evaluate``."""
    columns = []
    for i in range(robot.n):
        step = np.zeros(robot.n)
        step[i] = h
        plus, minus = task.evaluate(robot, q + step).error, task.evaluate(robot, q - step).error
        columns.append(-(plus - minus) / (2 * h))
    return np.column_stack(columns)


@pytest.mark.parametrize("task", [Upright(), ElbowHeight("link4", 0.5)], ids=["upright", "elbow"])
def test_automatic_A_matches_central_differences(task: qpik.tasks.Task) -> None:
    robot = qpik.robots.panda()
    rng = np.random.default_rng(4)
    for _ in range(5):
        q = robot.q_neutral + rng.normal(size=robot.n) * 0.4
        rows = task.evaluate(robot, q, dt=0.01)
        np.testing.assert_allclose(rows.A, _central_differences(robot, task, q), atol=1e-6)
        np.testing.assert_allclose(rows.b, rows.error / 0.01, atol=1e-12)  # gain None: 1/dt


def test_a_custom_task_drives_a_controller() -> None:
    robot = qpik.robots.panda()
    q = robot.q_neutral + np.array([0.3, 0.2, 0.0, -0.3, 0.4, 0.5, 0.0])  # tool tilted
    upright = Upright(weight=1.0, gain=20.0)
    elbow = ElbowHeight("link4", 0.55, weight=0.5, gain=20.0, priority=1)
    controller = qpik.Controller(
        robot, [upright, elbow], [qc.JointPositionLimits(), qc.JointVelocityLimits()]
    )
    tilt = np.linalg.norm(upright.evaluate(robot, q).error)
    assert tilt > 0.1
    for _ in range(300):
        q = robot.integrate(q, controller.step(q, 0.01), 0.01)
    assert np.linalg.norm(upright.evaluate(robot, q).error) < 1e-6 < tilt
    assert robot.fk(q, "link4")[2, 3] == pytest.approx(0.55, abs=1e-6)
    elbow.height[0] = 0.5  # a parameter written in place reaches the compiled problem
    for _ in range(300):
        q = robot.integrate(q, controller.step(q, 0.01), 0.01)
    assert robot.fk(q, "link4")[2, 3] == pytest.approx(0.5, abs=1e-6)
    assert np.linalg.norm(upright.evaluate(robot, q).error) < 1e-6  # the higher priority held


def test_an_error_of_the_wrong_shape_is_named() -> None:
    class Flat(qpik.tasks.Task):
        def error(self, ctx: qpik.tasks.BuildContext) -> ca.SX:
            return ctx.chain.pose(ctx.robot.tip)[:3, :3]  # a matrix, not a column

    with pytest.raises(qpik.InvalidInputError, match="error must be a column"):
        qpik.Controller(qpik.robots.ur5e(), [Flat()])
    with pytest.raises(qpik.InvalidInputError, match="3 weights for 1 error rows"):
        qpik.Controller(qpik.robots.panda(), [ElbowHeight("link4", 0.5, weight=[1.0, 2.0, 3.0])])


def test_a_parameter_before_the_base_class_or_under_its_names_is_named() -> None:
    class Early(qpik.tasks.Task):
        def __init__(self) -> None:
            self.parameter("height", 0.5)  # before super().__init__()
            super().__init__()

        def error(self, ctx: qpik.tasks.BuildContext) -> ca.SX:
            return ctx.q

    with pytest.raises(qpik.InvalidInputError, match=r"call super\(\)\.__init__\(\.\.\.\) before"):
        Early()
    for reserved in ("weight", "gain", "lm_damping"):

        class Clash(qpik.tasks.Task):
            def __init__(self, name: str = reserved) -> None:
                super().__init__()
                self.parameter(name, 1.0)

            def error(self, ctx: qpik.tasks.BuildContext) -> ca.SX:
                return ctx.q

        with pytest.raises(qpik.InvalidInputError, match=rf"'{reserved}'.*Task base class declares"):
            Clash()


def test_errors_count_only_rows_of_nonzero_weight() -> None:
    """A frame task without orientation weight reports the position error alone (0 here,
    where the target differs only by a turn)."""
    robot = qpik.robots.panda()
    task = qpik.tasks.FrameTask(orientation_weight=0.0)
    turn = np.eye(4)
    turn[:2, :2] = [[0.0, -1.0], [1.0, 0.0]]
    task.set_target(robot.fk(robot.q_neutral) @ turn)
    controller = qpik.Controller(robot, [task])
    controller.step(robot.q_neutral, 0.01)
    assert controller.last.errors[0] == pytest.approx(0.0, abs=1e-12)
    task.orientation_weight = 1.0
    controller.step(robot.q_neutral, 0.01)
    assert controller.last.errors[0] == pytest.approx(np.pi / 2, abs=1e-9)


def test_a_pose_task_reports_its_position_and_orientation_errors_apart() -> None:
    robot = qpik.robots.panda()
    task = qpik.tasks.FrameTask()
    turn = np.eye(4)
    turn[:2, :2] = [[0.0, -1.0], [1.0, 0.0]]
    task.set_target(robot.fk(robot.q_neutral) @ qpik.spatial.translation([0.1, 0.0, 0.0]) @ turn)
    controller = qpik.Controller(robot, [task, qpik.tasks.PostureTask(robot.q_neutral, weight=1e-3)])
    controller.step(robot.q_neutral, 0.01)
    parts = controller.last.error_parts[task]
    assert parts["position"] == pytest.approx(0.1, abs=1e-12)
    assert parts["orientation"] == pytest.approx(np.pi / 2, abs=1e-9)
    assert controller.last.errors[0] == pytest.approx(np.hypot(0.1, np.pi / 2), abs=1e-9)
