"""The traps a new user fell into, each made loud or fixed: limits that bounded nothing,
robot attributes that changed behind a controller's back, a log that held one value."""

from __future__ import annotations

import numpy as np
import pytest

import qpik
from qpik import constraints as qc
from qpik import tasks

DT = 0.01


def test_a_robot_without_acceleration_limits_asks_for_them() -> None:
    robot = qpik.robots.ur5e()
    assert np.all(np.isinf(robot.a_max))
    posture = tasks.PostureTask(robot.q_neutral + 1.0)
    with pytest.raises(qpik.InvalidInputError, match=r"no acceleration limit.*pass a_max"):
        qpik.Controller(robot, [posture], [qc.JointAccelerationLimits()])
    with pytest.raises(qpik.InvalidInputError, match="a_max"):
        qpik.MPC(robot, [posture], [qc.JointAccelerationLimits()], horizon=5)
    # given explicitly, or on the robot, the limit holds from rest
    for arm, limit in (
        (robot, qc.JointAccelerationLimits(5.0)),
        (robot.with_limits(a_max=5.0), qc.JointAccelerationLimits()),
    ):
        controller = qpik.Controller(arm, [posture], [limit])
        assert np.max(np.abs(controller.step(arm.q_neutral, DT))) <= 5.0 * DT + 1e-9


def test_robot_limits_are_read_only_and_with_limits_makes_a_new_robot() -> None:
    robot = qpik.robots.panda()
    neutral = robot.q_neutral.copy()
    with pytest.raises(ValueError, match="read-only"):
        robot.q_neutral[0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        robot.q_max[0] = 1.0
    for name in ("q_min", "q_max", "v_max", "a_max", "q_neutral"):
        with pytest.raises(AttributeError, match=f"{name}.*with_limits"):
            setattr(robot, name, "abc")
    np.testing.assert_array_equal(robot.q_neutral, neutral)

    slow = robot.with_limits(v_max=0.5)
    np.testing.assert_array_equal(slow.v_max, np.full(7, 0.5))
    np.testing.assert_array_equal(robot.v_max, qpik.robots.panda().v_max)  # the original is unchanged
    assert len(slow.geometry) == len(robot.geometry)
    controller = qpik.Controller(slow, [tasks.PostureTask(neutral + 1.0)], [qc.JointVelocityLimits()])
    assert np.max(np.abs(controller.step(neutral, DT))) <= 0.5 + 1e-9
    upper = robot.q_max.copy()
    upper[3] = -2.5
    narrow = robot.with_limits(q_max=upper)
    assert narrow.q_neutral[3] <= -2.5  # moved inside the new limits
    with pytest.raises(qpik.InvalidInputError, match="v_max"):
        robot.with_limits(v_max=-1.0)
    with pytest.raises(qpik.InvalidInputError, match="v_max"):
        robot.with_limits(v_max=[1.0, 2.0])
    with pytest.raises(qpik.InvalidInputError, match="v_max"):
        robot.with_limits(v_max="abc")
    with pytest.raises(qpik.InvalidInputError, match="with_limits takes"):
        robot.with_limits(speed=1.0)


def test_last_holds_copies_a_log_can_keep() -> None:
    robot = qpik.robots.panda()
    task = tasks.FrameTask(robot.tip)
    task.set_target(qpik.spatial.translation([0.1, 0.0, 0.0]) @ robot.fk(robot.q_neutral))
    controller = qpik.Controller(robot, [task], [qc.JointVelocityLimits()])
    q, log = robot.q_neutral, []
    for _ in range(5):
        q = robot.integrate(q, controller.step(q, DT), DT)
        log.append(controller.last)
    errors = [info.errors[0] for info in log]
    assert len(set(errors)) == 5 and errors == sorted(errors, reverse=True)
    assert log[0] is not log[1]


def test_every_backend_solves_the_trivial_case() -> None:
    """The Panda's frame task at its current pose under position limits only: the answer
    is q̇ = 0. Clarabel gave 0.68 rad/s (the centre of the wide bounds: its cost is flat
    along the nullspace), or "not found" with tighter tolerances."""
    robot = qpik.robots.panda()
    backends = [
        "daqp",
        "proxsuite",
        "osqp",
        "qpoases",
        *(f"qpsolvers:{b}" for b in __import__("qpsolvers").available_solvers),
    ]
    rng = np.random.default_rng(0)
    for q in (robot.q_neutral, rng.uniform(robot.q_min, robot.q_max)):
        for solver in backends:
            task = tasks.FrameTask(robot.tip)
            task.set_target(robot.fk(q))
            controller = qpik.Controller(robot, [task], [qc.JointPositionLimits()], solver=solver)
            np.testing.assert_allclose(controller.step(q, DT), 0.0, atol=1e-6, err_msg=solver)


def _unreachable_example():  # type: ignore[no-untyped-def]
    import importlib.util
    from pathlib import Path

    path = Path(__file__).parents[1] / "examples" / "unreachable_target.py"
    spec = importlib.util.spec_from_file_location("unreachable_target", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", ["panda", "ur5e"])
def test_an_unreachable_target_brings_the_arm_to_rest(name: str) -> None:
    """3.35 m away: by default the arm gets as close as it can and stops (‖q̇‖ < 1e-3
    within 3 s of getting no closer, no sign flip in the last second); the undamped QP
    chatters at the velocity limits instead."""
    example = _unreachable_example()
    robot = qpik.robots.BUILTIN[name]()
    rates, distances = example.run_qpik(robot)
    closest = int(np.argmax(distances <= distances.min() + 1e-3))  # no closer than 1 mm from here
    settled = closest + round(3.0 / example.DT)
    assert settled < len(rates)
    assert np.all(np.linalg.norm(rates[settled:], axis=1) < 1e-3)
    assert example.sign_flips(rates[-100:]) == 0
    # it rests where the frame task's error (position and orientation) is least, which is
    # within a few mm of the closest position the hand passed
    assert distances[-1] <= distances.min() + 5e-3
    undamped, _ = example.run_qpik(robot, lm_damping=0.0)
    assert example.sign_flips(undamped[-100:]) > 100


class _Constant(tasks.Task):
    def error(self, ctx):  # type: ignore[no-untyped-def]
        return np.ones(3)  # not built from ctx.q


class _Text(tasks.Task):
    def error(self, ctx):  # type: ignore[no-untyped-def]
        return "abc"


class _Square(tasks.Task):
    def error(self, ctx):  # type: ignore[no-untyped-def]
        return ctx.q[:4].reshape((2, 2))


class _NaN(tasks.Task):
    def error(self, ctx):  # type: ignore[no-untyped-def]
        return ctx.q[:2] * np.nan


class _Undeclared(tasks.Task):
    def error(self, ctx):  # type: ignore[no-untyped-def]
        return ctx.q[:2] - ctx.params["goal"]


class _NotAPair(tasks.RateTask):
    def rates(self, ctx):  # type: ignore[no-untyped-def]
        return 1.0


class _NarrowRows(qc.Constraint):
    def build(self, ctx):  # type: ignore[no-untyped-def]
        import casadi as ca

        return qc.ConstraintRows(C=ca.DM.ones(2, 3), l=ca.DM.zeros(2), u=ca.DM.ones(2))


class _NoRows(qc.Constraint):
    def build(self, ctx):  # type: ignore[no-untyped-def]
        return 5


class _ShortBounds(qc.Constraint):
    def build(self, ctx):  # type: ignore[no-untyped-def]
        import casadi as ca

        return qc.ConstraintRows(lb=-ca.DM.ones(2))


@pytest.mark.parametrize(
    ("task", "constraint", "message"),
    [
        (_Constant(), None, "does not depend on q"),
        (_Text(), None, "must be a CasADi SX expression.*got str"),
        (_Square(), None, "error must be a column"),
        (_NaN(), None, "_NaN.*non-finite A"),
        (_Undeclared(), None, "no parameter 'goal'.*self.parameter"),
        (_NotAPair(), None, r"rates\(\) must return a pair"),
        (None, _NarrowRows(), "C must have 6 columns"),
        (None, _NoRows(), "must return ConstraintRows, got int"),
        (None, _ShortBounds(), "lb must have 6 values"),
    ],
)
def test_a_custom_task_or_constraint_mistake_is_named(task, constraint, message) -> None:  # type: ignore[no-untyped-def]
    """Each of these gave numpy's, CasADi's or daqp's words ('float' object has no
    attribute 'shape', a dimension mismatch, a NaN q̇), not the culprit's name."""
    robot = qpik.robots.ur5e()
    chosen = [task or tasks.PostureTask(robot.q_neutral)]
    with pytest.raises(qpik.InvalidInputError, match=message):
        qpik.Controller(robot, chosen, [] if constraint is None else [constraint]).step(robot.q_neutral, DT)


def test_planar_manipulability_is_measured_on_the_rows_it_moves_in() -> None:
    """The notes' two-link arm: w = l1 l2 |sin θ2| on its position rows; on all six twist
    rows Yoshikawa's measure was 0 everywhere."""
    robot = qpik.robots.planar_2link()
    assert robot.twist_rows() == (0, 1, 5) and robot.twist_rows(position_only=True) == (0, 1)
    assert qpik.robots.ur5e().twist_rows() == tuple(range(6))
    rows = list(robot.twist_rows(position_only=True))
    for theta2 in (0.3, 1.0, 2.5):
        J = robot.jacobian(np.array([0.4, theta2]))
        assert qpik.manipulability(J) == 0.0
        assert qpik.manipulability(J[rows]) == pytest.approx(abs(np.sin(theta2)), rel=1e-12)
    from qpik.demos.circle import run_circle

    run = run_circle(qpik.robots.planar_chain(4), steps=50)
    assert run.manipulability.min() > 0.0
