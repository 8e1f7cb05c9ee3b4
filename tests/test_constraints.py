"""Joint position, velocity and acceleration limits hold; infeasibility is named or relaxed."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import qpik
from qpik import constraints as qc

DT = 0.01


def _random_target(robot: qpik.Robot, rng: np.random.Generator) -> np.ndarray:
    """A pose from random joints, pushed up to 0.6 m away: often out of reach."""
    q = rng.uniform(np.maximum(robot.q_min, -np.pi), np.minimum(robot.q_max, np.pi))
    T = robot.fk(q)
    T[:3, 3] += rng.normal(size=3) * 0.3
    return T


@pytest.mark.parametrize("name", ["panda", "ur5e"])
def test_position_limits_hold_over_10000_steps_of_random_targets(name: str) -> None:
    robot = qpik.robots.BUILTIN[name]()
    rng = np.random.default_rng(0)
    task = qpik.tasks.FrameTask(position_weight=1.0, orientation_weight=0.3, gain=20.0)
    controller = qpik.Controller(robot, [task], [qc.JointPositionLimits(), qc.JointVelocityLimits()])
    q = robot.q_neutral.copy()
    worst = -np.inf
    for k in range(10_000):
        if k % 200 == 0:
            task.set_target(_random_target(robot, rng))
        qd = controller.step(q, DT)
        q = q + DT * qd
        worst = max(worst, float(np.max(q - robot.q_max)), float(np.max(robot.q_min - q)))
        assert np.all(np.abs(qd) <= robot.v_max + 1e-9)
    assert worst <= 1e-12, f"overshot a joint limit by {worst}"
    assert worst > -1e-3, "the targets never drove a joint to its limit: the test proves nothing"


def test_margin_keeps_a_distance() -> None:
    robot = qpik.robots.panda()
    posture = qpik.tasks.PostureTask(robot.q_max + 1.0, weight=1.0)  # pulls every joint past q_max
    controller = qpik.Controller(robot, [posture], [qc.JointPositionLimits(margin=0.1)])
    q = robot.q_neutral.copy()
    for _ in range(500):
        q = robot.integrate(q, controller.step(q, DT), DT)
    np.testing.assert_allclose(q, robot.q_max - 0.1, atol=1e-9)


def test_a_start_past_a_limit_returns_inside_without_error() -> None:
    robot = qpik.robots.panda()
    q = robot.q_neutral.copy()
    q[3] = robot.q_max[3] + 0.1
    q[5] = robot.q_min[5] - 0.1
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1.0, gain=2.0)
    controller = qpik.Controller(
        robot, [posture], [qc.JointPositionLimits(), qc.JointVelocityLimits(), qc.JointAccelerationLimits()]
    )
    distance = []
    for _ in range(300):
        qd = controller.step(q, DT)
        q = robot.integrate(q, qd, DT)
        distance.append(max(q[3] - robot.q_max[3], robot.q_min[5] - q[5]))
    assert all(b <= a + 1e-15 for a, b in itertools.pairwise(distance))  # never further out
    assert np.all(q >= robot.q_min) and np.all(q <= robot.q_max)


def test_outside_a_limit_the_bound_never_pushes_further_out_or_forces_a_move() -> None:
    robot = qpik.robots.ur5e()
    q = robot.q_neutral.copy()
    q[0] = robot.q_max[0] + 0.1
    away = qpik.tasks.PostureTask(q + np.r_[1.0, np.zeros(5)], weight=1.0)  # pulls joint 1 further out
    controller = qpik.Controller(robot, [away], [qc.JointPositionLimits()])
    np.testing.assert_allclose(controller.step(q, DT)[0], 0.0, atol=1e-12)


def test_velocity_and_acceleration_limits_hold() -> None:
    robot = qpik.robots.panda()
    rng = np.random.default_rng(1)
    task = qpik.tasks.FrameTask(gain=50.0)
    controller = qpik.Controller(
        robot, [task], [qc.JointPositionLimits(), qc.JointVelocityLimits(), qc.JointAccelerationLimits()]
    )
    q = robot.q_neutral.copy()
    previous = np.zeros(robot.n)
    saturated = 0
    for k in range(2000):
        if k % 100 == 0:
            task.set_target(_random_target(robot, rng))
        qd = controller.step(q, DT)
        assert np.all(np.abs(qd) <= robot.v_max + 1e-9)
        assert np.all(np.abs(qd - previous) <= robot.a_max * DT + 1e-9)
        saturated += int(np.any(np.abs(qd - previous) > robot.a_max * DT - 1e-9))
        previous = qd
        q = robot.integrate(q, qd, DT)
    assert saturated > 50  # the limits were actually reached


def test_braking_keeps_position_and_acceleration_limits_feasible_together() -> None:
    robot = qpik.robots.panda()
    posture = qpik.tasks.PostureTask(robot.q_max + 1.0, weight=1.0)  # drive every joint into its limit
    controller = qpik.Controller(
        robot, [posture], [qc.JointPositionLimits(margin=0.05), qc.JointAccelerationLimits(margin=0.05)]
    )
    q = robot.q_neutral.copy()
    for _ in range(600):
        q = robot.integrate(q, controller.step(q, DT), DT)
        assert np.all(q <= robot.q_max - 0.05 + 1e-12)
    np.testing.assert_allclose(q, robot.q_max - 0.05, atol=1e-3)  # it arrived and stopped


def test_custom_velocity_limits_and_reset() -> None:
    robot = qpik.robots.ur5e()
    posture = qpik.tasks.PostureTask(robot.q_neutral + 1.0, weight=1.0)
    controller = qpik.Controller(
        robot, [posture], [qc.JointVelocityLimits(0.2), qc.JointAccelerationLimits(5.0)]
    )
    qd = controller.step(robot.q_neutral, DT)
    np.testing.assert_allclose(qd, 0.05)  # acceleration-limited from rest: 5 * 0.01
    for _ in range(10):
        qd = controller.step(robot.q_neutral, DT)
    np.testing.assert_allclose(qd, 0.2)
    controller.reset()
    np.testing.assert_allclose(controller.step(robot.q_neutral, DT), 0.05)


def _fast_toward_limit(robot: qpik.Robot) -> tuple[qpik.Controller, np.ndarray]:
    posture = qpik.tasks.PostureTask(robot.q_max + 1.0, weight=1.0)
    controller = qpik.Controller(
        robot, [posture], [qc.JointPositionLimits(), qc.JointAccelerationLimits(1.0, braking=False)]
    )
    q = robot.q_neutral.copy()
    for _ in range(20):  # build up speed
        q = robot.integrate(q, controller.step(q, DT), DT)
    q = robot.q_max - 1e-4  # now right at the limits, still moving fast towards them
    return controller, q


def test_infeasible_bounds_raise_naming_the_constraints() -> None:
    robot = qpik.robots.ur5e()
    controller, q = _fast_toward_limit(robot)
    with pytest.raises(qpik.InfeasibleError) as info:
        controller.step(q, DT)
    message = str(info.value)
    assert "JointPositionLimits" in message and "JointAccelerationLimits" in message
    assert "joint1" in message
    assert len(info.value.conflicts) == 2


@pytest.mark.parametrize("position_first", [True, False])
def test_relax_policy_never_relaxes_position_limits(position_first: bool) -> None:
    robot = qpik.robots.ur5e()
    posture = qpik.tasks.PostureTask(robot.q_max + 1.0, weight=1.0)
    limits = [qc.JointPositionLimits(), qc.JointAccelerationLimits(1.0, braking=False)]
    controller = qpik.Controller(
        robot, [posture], limits if position_first else limits[::-1], on_infeasible="relax"
    )
    q = robot.q_neutral.copy()
    for _ in range(20):  # build up speed towards the limits
        q = robot.integrate(q, controller.step(q, DT), DT)
    q = robot.q_max - 1e-4
    qd = controller.step(q, DT)
    assert controller.last.relaxed
    assert np.all(q + DT * qd <= robot.q_max + 1e-12)  # position limits still hold


def test_numeric_rows_from_a_custom_constraint() -> None:
    # the path collision constraints will take: data written by update(q), rows built symbolically
    class FloorConstraint(qc.Constraint):
        """Keep the tool above a height computed outside CasADi."""

        def __init__(self, height: float) -> None:
            super().__init__()
            self.height = height
            self.parameter("clearance", 0.0)
            self.calls = 0

        def update(self, q: np.ndarray) -> None:
            self.calls += 1
            self.set_parameter("clearance", robot.fk(q)[2, 3] - self.height)

        def build(self, ctx):
            J = ctx.chain.jacobian("tool")
            return qc.ConstraintRows(C=J[2:3, :], l=-ctx.params["clearance"] / ctx.dt, u=np.inf)

    robot = qpik.robots.ur5e()
    T = robot.fk(robot.q_neutral)
    T[2, 3] = 0.0  # a target below the floor
    calls = 0
    for solver in ("daqp", "proxsuite", "osqp", "qpsolvers:clarabel"):
        floor = FloorConstraint(height=0.3)
        task = qpik.tasks.FrameTask(orientation_weight=0.0)
        task.set_target(T)
        controller = qpik.Controller(robot, [task], [floor, qc.JointVelocityLimits()], solver=solver)
        q = robot.q_neutral.copy()
        for _ in range(300):
            q = robot.integrate(q, controller.step(q, DT), DT)
        assert robot.fk(q)[2, 3] == pytest.approx(0.3, abs=2e-3), solver
        assert robot.fk(q)[2, 3] >= 0.3 - 1e-4, solver
        calls += floor.calls
    assert calls == 1200


def test_a_scalar_side_holds_on_every_row_it_bounds() -> None:
    """``l`` and ``u`` given as one number bound each of the rows of C, in the controller
    as in the MPC (the controller once read the number as one row's)."""

    class FirstTwoJoints(qc.Constraint):
        def build(self, ctx):
            return qc.ConstraintRows(C=np.eye(ctx.robot.n)[:2], l=-0.1, u=0.1)

    robot = qpik.robots.ur5e()
    task = qpik.tasks.FrameTask()
    T = robot.fk(robot.q_neutral)
    T[:3, 3] += [0.3, -0.2, 0.1]
    task.set_target(T)
    controller = qpik.Controller(robot, [task], [FirstTwoJoints()])
    mpc = qpik.MPC(robot, [task], [FirstTwoJoints()], horizon=3, dt=DT, time_budget=None)
    for qd in (controller.step(robot.q_neutral, DT), mpc.step(robot.q_neutral)):
        assert np.max(np.abs(qd[:2])) == pytest.approx(0.1, abs=1e-6)  # reached, and held
