"""Every public object pickles and copies, and the copy behaves as the original: robots,
tasks, constraints, obstacles, controllers and MPCs; IK batches with any method and
constraint travel to a process pool and to Dask."""

from __future__ import annotations

import copy
import pickle
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

import qpik
from qpik import constraints as qc
from qpik import tasks as qt
from qpik.collision import Box, Obstacle, Sphere

Copier = Callable[[Any], Any]
COPIERS: dict[str, Copier] = {
    "pickle": lambda thing: pickle.loads(pickle.dumps(thing)),
    "deepcopy": copy.deepcopy,
}


@pytest.fixture(params=list(COPIERS))
def twin(request: pytest.FixtureRequest) -> Copier:
    return COPIERS[request.param]


@pytest.fixture(scope="module")
def arm() -> qpik.Robot:
    return qpik.robots.ur5e()


def _box() -> Obstacle:
    return Obstacle(Box([0.1, 0.3, 0.3]), pose=qpik.spatial.translation([0.55, 0.0, 0.35]), name="box")


def _tasks(robot: qpik.Robot) -> list[qt.Task]:
    """One of every task, with targets set."""
    T = robot.fk(robot.q_neutral + 0.1)
    frame, position, orientation = qt.FrameTask(), qt.PositionTask(), qt.OrientationTask(priority=1)
    frame.set_target(T)
    position.set_target(T[:3, 3])
    orientation.set_target(T[:3, :3])
    drift = qt.DriftCorrectionTask(0.5, priority=1)
    drift.set_reference(robot.q_neutral)
    return [
        frame,
        position,
        orientation,
        qt.PostureTask(robot.q_neutral, weight=1e-2, priority=1),
        qt.DampingTask(1e-4),
        drift,
        qt.ManipulabilityTask(weight=1e-3, priority=1),
    ]


def _constraints() -> list[qc.Constraint]:
    return [
        qc.JointPositionLimits(),
        qc.JointVelocityLimits(),
        qc.JointAccelerationLimits(20.0),
        qc.CollisionAvoidance([_box()], self_collision=True, min_distance=0.01),
    ]


def test_a_robot_copies_with_its_model(twin: Copier) -> None:
    robot = qpik.robots.ur5e().with_limits(v_max=1.5)
    robot.attach("link3", Sphere(0.05), name="extra")
    robot.disable_collisions([("link1", "link2")])
    robot.fk(robot.q_neutral)  # compiled functions do not travel; the copy loads its own
    copied = twin(robot)
    q = robot.q_neutral + 0.3
    np.testing.assert_array_equal(copied.fk(q), robot.fk(q))
    np.testing.assert_array_equal(copied.jacobian(q, "link4"), robot.jacobian(q, "link4"))
    assert copied.v_max.tolist() == robot.v_max.tolist()
    assert [(g.name, g.frame, repr(g.shape)) for g in copied.geometry] == [
        (g.name, g.frame, repr(g.shape)) for g in robot.geometry
    ]
    for mine, theirs in zip(copied.geometry, robot.geometry, strict=True):
        np.testing.assert_array_equal(mine.offset, theirs.offset)
    assert copied.disabled_collisions == robot.disabled_collisions


def test_every_task_copies_with_its_parameters_live(arm: qpik.Robot, twin: Copier) -> None:
    tasks = _tasks(arm)
    qpik.Controller(arm, tasks, _constraints()[:2]).step(arm.q_neutral, 0.01)  # used: bound, cached
    q = arm.q_neutral + 0.05
    for task in tasks:
        copied = twin(task)
        assert type(copied) is type(task) and copied.priority == task.priority
        before, after = task.evaluate(arm, q), copied.evaluate(arm, q)
        np.testing.assert_array_equal(after.A, before.A)
        np.testing.assert_array_equal(after.b, before.b)
        # the copy's parameters share no memory with the original's
        for name, view in copied.parameters.items():
            assert not any(np.shares_memory(view, other) for other in task.parameters.values()), name
        copied.parameters["weight"][...] = 7.0
        assert copied.parameters["weight"][0] == 7.0 and task.parameters["weight"][0] != 7.0


def test_every_constraint_and_obstacle_copies(arm: qpik.Robot, twin: Copier) -> None:
    constraints = _constraints()
    controller = qpik.Controller(arm, [_tasks(arm)[0]], constraints)
    controller.step(arm.q_neutral, 0.01)
    q = arm.q_neutral
    for constraint in constraints:
        copied = twin(constraint)
        assert repr(copied) == repr(constraint)
        assert copied.violation(arm, q) == constraint.violation(arm, q)
    avoid = twin(constraints[-1])
    box = avoid.obstacles[0]
    assert box is not constraints[-1].obstacles[0] and np.array_equal(box.pose, _box().pose)
    box.set_pose(qpik.spatial.translation([0.5, 0.1, 0.3]), twist=[0, 0.1, 0, 0, 0, 0])
    assert box.parameters["twist"][1] == 0.1 and constraints[-1].obstacles[0].twist[1] == 0.0


def _controller(robot: qpik.Robot) -> qpik.Controller:
    return qpik.Controller(robot, _tasks(robot)[::3], _constraints())


def _steps(controller: Any, robot: qpik.Robot, q: np.ndarray, steps: int) -> np.ndarray:
    """The commands of ``steps`` steps from q along a moving target, integrated."""
    commands = []
    track = controller.tasks[0]
    for k in range(steps):
        track.set_target(robot.fk(robot.q_neutral + 0.1 + 0.003 * k))
        qd = controller.step(q, 0.01) if isinstance(controller, qpik.Controller) else controller.step(q)
        commands.append(qd)
        q = robot.integrate(q, qd, 0.01)
    return np.array(commands)


def test_a_controller_copy_steps_as_the_original(arm: qpik.Robot, twin: Copier) -> None:
    fresh = _controller(arm)
    copied = twin(fresh)  # neither has stepped: the same steps, bit for bit
    q = arm.q_neutral
    np.testing.assert_array_equal(_steps(copied, arm, q, 30), _steps(fresh, arm, q, 30))
    assert copied.tasks[0] is not fresh.tasks[0] and repr(copied) == repr(fresh)


def test_a_controller_copied_mid_run_keeps_its_last_command(arm: qpik.Robot, twin: Copier) -> None:
    controller = _controller(arm)
    q = arm.q_neutral
    _steps(controller, arm, q, 10)
    copied = twin(controller)
    np.testing.assert_array_equal(copied.problem.qd_prev, controller.problem.qd_prev)
    # the copy's backend starts without the original's warm start: equal to its tolerance
    np.testing.assert_allclose(_steps(copied, arm, q, 20), _steps(controller, arm, q, 20), atol=1e-9)


def test_an_mpc_copy_steps_as_the_original(twin: Copier) -> None:
    arm = qpik.robots.ur5e()
    track = qt.FrameTask(position_weight=1.0, orientation_weight=0.1)
    start = arm.fk(arm.q_neutral)
    track.set_target(start)
    limits = [qc.JointPositionLimits(), qc.JointVelocityLimits(1.0), qc.JointAccelerationLimits(4.0)]
    mpc = qpik.MPC(
        arm, [track, qt.DampingTask(1e-4)], limits, horizon=8, dt=0.01, terminal_weight=3.0, time_budget=None
    )
    mpc.set_reference(track, [start @ qpik.spatial.translation([0, 0, 0.002 * k]) for k in range(8)])
    q = arm.q_neutral
    for _ in range(5):
        q = arm.integrate(q, mpc.step(q), 0.01)
    copied = twin(mpc)
    assert copied.time == mpc.time and copied.condensed.beta[-1] == 3.0
    np.testing.assert_array_equal(copied.plan.q, mpc.plan.q)
    q_a = q_b = q
    for _ in range(20):
        a, b = mpc.step(q_a), copied.step(q_b)
        np.testing.assert_allclose(b, a, atol=1e-9)
        q_a, q_b = arm.integrate(q_a, a, 0.01), arm.integrate(q_b, b, 0.01)


def _batch_case(robot: qpik.Robot) -> tuple[np.ndarray, list[qc.Constraint]]:
    rng = np.random.default_rng(11)
    targets = np.array([robot.fk(rng.uniform(-1.0, 1.0, robot.n) * 0.5 + robot.q_neutral) for _ in range(8)])
    box = Obstacle(Box([0.1, 0.1, 0.1]), pose=qpik.spatial.translation([0.0, 0.6, 0.9]), name="box")
    return targets, [qc.CollisionAvoidance([box], self_collision=False, min_distance=0.01)]


@pytest.mark.parametrize("method", ["dls", "newton", "qp", "direct"])
def test_a_batch_runs_on_a_process_pool_with_every_method(method: str) -> None:
    robot = qpik.robots.ur5e()
    targets, avoid = _batch_case(robot)
    constraints = avoid if method == "qp" else None
    batch = qpik.solve_ik_batch(
        robot, targets[:4], method=method, constraints=constraints, chunk_size=2, progress=False
    )
    serial = [
        qpik.solve_ik(robot, T, method=method, constraints=constraints, seed=i, timeout=None, restarts=20)
        for i, T in enumerate(targets[:4])
    ]
    assert batch.success.tolist() == [r.success for r in serial]
    if method != "qp":  # the qp method's backend warm starts follow each process's history
        np.testing.assert_array_equal(batch.q, [r.q for r in serial])
    if method == "qp":
        for q in batch.q[batch.success]:
            assert avoid[0].violation(robot, q) == 0.0


def test_a_batch_with_collision_avoidance_runs_on_dask() -> None:
    distributed = pytest.importorskip("distributed")
    robot = qpik.robots.ur5e()
    targets, avoid = _batch_case(robot)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        batch = qpik.solve_ik_batch(
            robot,
            targets,
            method="qp",
            constraints=avoid,
            executor=client.get_executor(),
            chunk_size=4,
            progress=False,
        )
    assert batch.success.mean() >= 0.5
    for q in batch.q[batch.success]:
        assert avoid[0].violation(robot, q) == 0.0
