"""qpik.MPC: one stage is the per-step controller, rti/sqp/nlp agree, limits hold on every
stage of every plan, the preview anticipates, bad input is named."""

from __future__ import annotations

import numpy as np
import pytest

import qpik
from qpik import constraints as qc
from qpik.demos.mpc import run_square

DT = 0.01


def _tasks(robot: qpik.Robot) -> tuple[qpik.tasks.FrameTask, list[qpik.tasks.Task]]:
    track = qpik.tasks.FrameTask(position_weight=1.0, orientation_weight=0.3, lm_damping=0.0)
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-3)
    return track, [track, posture, qpik.tasks.DampingTask(1e-4)]


def _offset(robot: qpik.Robot, q: np.ndarray, shift: tuple[float, float, float]) -> np.ndarray:
    T = robot.fk(q)
    T[:3, 3] += shift
    return T


@pytest.mark.parametrize("solver", ["qpoases", "daqp"])
def test_one_stage_is_the_per_step_controller(solver: str) -> None:
    robot = qpik.robots.ur5e()
    track, tasks = _tasks(robot)
    limits = [qc.JointPositionLimits(), qc.JointVelocityLimits()]
    mpc = qpik.MPC(robot, tasks, limits, horizon=1, dt=DT, solver=solver, time_budget=None)
    controller = qpik.Controller(robot, tasks, limits)
    q = robot.q_neutral.copy()
    for k in range(40):  # far targets: the velocity limits are active at first
        track.set_target(_offset(robot, robot.q_neutral, (0.3 * np.cos(k / 10), 0.2, -0.1)))
        a, b = mpc.step(q), controller.step(q, DT)
        np.testing.assert_allclose(a, b, atol=1e-6)
        q = robot.integrate(q, a, DT)
    assert np.abs(b).max() >= robot.v_max.min() - 1e-9  # a limit was hit on the way


def _stepped(
    method: str, robot: qpik.Robot, targets: list[np.ndarray], **options: object
) -> list[np.ndarray]:
    track, tasks = _tasks(robot)
    limits = [qc.JointPositionLimits(), qc.JointVelocityLimits(), qc.JointAccelerationLimits(a_max=8.0)]
    mpc = qpik.MPC(robot, tasks, limits, horizon=8, dt=DT, method=method, time_budget=None, **options)  # type: ignore[arg-type]
    q, commands = robot.q_neutral.copy(), []
    for T in targets:
        track.set_target(T)
        qd = mpc.step(q)
        commands.append(np.r_[qd, mpc.plan.qd.reshape(-1)])
        q = robot.integrate(q, qd, DT)
    return commands


def test_sqp_matches_nlp_at_every_step_and_rti_converges_to_it() -> None:
    robot = qpik.robots.ur5e()
    moving = [_offset(robot, robot.q_neutral, (0.1 * np.sin(k / 8), 0.05, -0.002 * k)) for k in range(25)]
    targets = moving + [moving[-1]] * 175  # then the target stops
    nlp = _stepped("nlp", robot, targets)
    sqp = _stepped("sqp", robot, targets, tolerance=1e-11)
    for a, b in zip(sqp, nlp, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-5)
    rti = _stepped("rti", robot, targets)
    np.testing.assert_allclose(rti[-1], nlp[-1], atol=1e-5)
    assert np.max(np.abs(rti[30] - nlp[30])) > 1e-6  # while moving, one QP a step is not converged


def test_plan_is_the_integrated_inputs() -> None:
    robot = qpik.robots.panda()
    track, tasks = _tasks(robot)
    track.set_target(_offset(robot, robot.q_neutral, (0.1, 0.1, 0.0)))
    mpc = qpik.MPC(robot, tasks, [qc.JointVelocityLimits()], horizon=12, dt=DT, time_budget=None)
    q = robot.q_neutral + 0.01
    qd = mpc.step(q)
    plan = mpc.plan
    assert plan.q.shape == (13, robot.n) and plan.qd.shape == (12, robot.n)
    np.testing.assert_allclose(plan.q[0], q)
    np.testing.assert_allclose(np.diff(plan.q, axis=0), DT * plan.qd, atol=1e-12)
    np.testing.assert_allclose(plan.qd[0], qd)
    assert mpc.last.status == "optimal" and mpc.last.qps == 1 and mpc.last.cost >= 0.0
    mpc.reset()
    assert mpc.time == 0.0 and np.all(mpc.plan.qd == 0.0)


def _check_plan(mpc: qpik.MPC, robot: qpik.Robot, q: np.ndarray, previous: np.ndarray, a_max: float) -> None:
    plan, tol = mpc.plan, 1e-6
    lo, hi = np.minimum(robot.q_min, q), np.maximum(robot.q_max, q)
    assert np.all(plan.q >= lo - tol) and np.all(plan.q <= hi + tol)
    assert np.all(np.abs(plan.qd) <= robot.v_max + tol)
    if not mpc.last.relaxed:
        steps = np.diff(np.vstack([previous, plan.qd]), axis=0)
        assert np.all(np.abs(steps) <= a_max * DT + tol)


def test_limits_hold_on_every_stage_of_every_plan_in_a_hostile_run() -> None:
    robot = qpik.robots.ur5e()
    rng = np.random.default_rng(7)
    track, tasks = _tasks(robot)
    a_max = 6.0
    limits = [qc.JointPositionLimits(), qc.JointVelocityLimits(), qc.JointAccelerationLimits(a_max=a_max)]
    mpc = qpik.MPC(robot, tasks, limits, horizon=10, dt=DT, time_budget=None)
    q = robot.q_neutral.copy()
    q[1] = robot.q_max[1] + 0.05  # start past a limit
    previous = np.zeros(robot.n)
    for k in range(2000):
        if k % 40 == 0:  # a new target, a third of them out of reach
            T = robot.fk(rng.uniform(robot.q_min, robot.q_max))
            if k % 120 == 0:
                T[:3, 3] *= 3.0
            track.set_target(T)
        qd = mpc.step(q)
        _check_plan(mpc, robot, q, previous, a_max)
        assert np.all(np.isfinite(qd))
        previous, q = qd, robot.integrate(q, qd, DT)
        if k == 0:
            assert q[1] <= robot.q_max[1] + 0.05 + 1e-12  # never further out
    assert np.all(q >= robot.q_min - 1e-9) and np.all(q <= robot.q_max + 1e-9)


def test_preview_halves_the_errors_on_the_square() -> None:
    """Against the per-step controller as it comes (its damping on): the RMS error, and the
    largest error once both have left the start from rest (which the acceleration limit
    makes the same for both), at least halve; the largest over the run does not grow."""
    controller, mpc = run_square(laps=1.0)
    rms = [np.sqrt(np.mean(run.error**2)) for run in (controller, mpc)]
    later = [run.error[run.t > 0.3].max() for run in (controller, mpc)]
    assert rms[1] <= 0.5 * rms[0] and later[1] <= 0.5 * later[0]
    assert mpc.error.max() <= controller.error.max()
    assert np.abs(mpc.qd).max() <= 1.0 + 1e-6 and np.abs(mpc.acceleration).max() <= 4.0 + 1e-4


def test_reference_targets_per_stage() -> None:
    robot = qpik.robots.ur5e()
    track, tasks = _tasks(robot)
    track.set_target(robot.fk(robot.q_neutral))
    mpc = qpik.MPC(robot, tasks, [qc.JointVelocityLimits()], horizon=5, dt=DT, time_budget=None)
    poses = [_offset(robot, robot.q_neutral, (0.01 * k, 0.0, 0.0)) for k in range(1, 6)]
    mpc.set_reference(track, poses)
    mpc.step(robot.q_neutral)
    # private on purpose: what each stage was given is the MPC's inner state, which no public
    # attribute shows (mpc.plan shows what it did with it, checked below)
    written = mpc.stage.params[mpc.stage.owners.index(track)]
    np.testing.assert_allclose(written[1:, track._slices["target"]], np.array(poses).reshape(5, 16))
    assert mpc.plan.qd[0].any()  # the preview moved the arm although the target is here
    mpc.clear_reference(track)
    mpc.step(robot.q_neutral)
    np.testing.assert_allclose(
        written[1:, track._slices["target"]], np.tile(track.target.reshape(-1), (5, 1))
    )


def test_bad_input_is_named() -> None:
    robot = qpik.robots.ur5e()
    track, tasks = _tasks(robot)
    track.set_target(robot.fk(robot.q_neutral))
    with pytest.raises(qpik.InvalidInputError, match="horizon"):
        qpik.MPC(robot, tasks, horizon=0)
    with pytest.raises(qpik.InvalidInputError, match="dt"):
        qpik.MPC(robot, tasks, dt=0.0)
    with pytest.raises(qpik.InvalidInputError, match="method"):
        qpik.MPC(robot, tasks, method="ddp")  # type: ignore[arg-type]

    with pytest.raises(qpik.InvalidInputError, match="constraints"):
        qpik.MPC(robot, tasks, [object()])  # type: ignore[list-item]
    box = qpik.collision.Obstacle(qpik.collision.Box([0.1, 0.1, 0.1]), pose=np.eye(4))
    with pytest.raises(qpik.InvalidInputError, match="nlp"):
        qpik.MPC(robot, tasks, [qc.CollisionAvoidance([box])], method="nlp")
    mpc = qpik.MPC(robot, tasks, horizon=3)
    with pytest.raises(qpik.InvalidInputError, match=r"3 (targets|poses)"):
        mpc.set_reference(track, [np.eye(4)] * 2)
    bad = [np.eye(4)] * 3
    bad[1] = np.full((4, 4), np.nan)
    with pytest.raises(qpik.InvalidInputError, match="targets"):
        mpc.set_reference(track, bad)
    with pytest.raises(qpik.InvalidInputError, match="no target to preview"):
        mpc.set_reference(tasks[2], [np.zeros(6)] * 3)
    with pytest.raises(qpik.InvalidInputError, match="not one of this MPC"):
        mpc.set_reference(qpik.tasks.FrameTask(), [np.eye(4)] * 3)
    with pytest.raises(qpik.InvalidInputError, match="q"):
        mpc.step(np.zeros(3))


def test_collision_distances_hold_over_the_horizon() -> None:
    from qpik.collision import Box, Obstacle, PairDistances
    from qpik.demos.obstacle import BOX_CENTRE, BOX_SIZE, TARGETS

    robot = qpik.robots.panda()
    box = Obstacle(Box(BOX_SIZE), pose=qpik.spatial.translation(np.array(BOX_CENTRE)), name="box")
    avoid = qc.CollisionAvoidance([box], self_collision=True, min_distance=0.01)
    hand = qpik.tasks.FrameTask(orientation_weight=0.1)
    down = robot.fk(robot.q_neutral)[:3, :3]
    hand.set_target(qpik.spatial.transform(down, np.array(TARGETS[0])))
    tasks = [hand, qpik.tasks.PostureTask(robot.q_neutral, weight=1e-2), qpik.tasks.DampingTask(1e-4)]
    limits = [qc.JointPositionLimits(), qc.JointVelocityLimits(), qc.JointAccelerationLimits(10.0), avoid]
    mpc = qpik.MPC(robot, tasks, limits, horizon=10, dt=DT, time_budget=None)
    on_box = PairDistances(robot, [box], self_collision=False)
    on_self = PairDistances(robot, (), self_collision=True, min_distance=0.01)
    q, closest, touched = robot.q_neutral.copy(), np.inf, 0
    for target in TARGETS[1:3]:  # along the wall and over its end
        hand.set_target(qpik.spatial.transform(down, np.array(target)))
        for _ in range(200):
            q = robot.integrate(q, mpc.step(q), DT)
            on_plan = min(on_box.values(x).min() for x in mpc.plan.q[1:])
            touched += on_box.values(q).min() < avoid.influence_distance  # the box's rows in play
            closest = min(closest, on_box.values(q).min(), on_self.values(q).min())
            assert on_plan >= 0.01 - 2e-3  # the plan's own states, linearised: within 2 mm
    assert closest >= 0.01 - 1e-4
    assert touched > 5  # the wall was in the way


def test_structured_path_equals_the_dense_qp() -> None:
    robot = qpik.robots.ur5e()
    start = robot.fk(robot.q_neutral)

    def path(t: float) -> np.ndarray:  # a circle, previewed; between two steps (0.605 s) it jumps
        T = start.copy()
        T[:3, 3] += 0.1 * np.array([0.0, np.sin(2 * t), np.cos(2 * t) - 1.0]) + (t > 0.605) * 0.1
        return T

    horizon, runs = 15, {}
    for structured in (True, False):
        track, tasks = _tasks(robot)
        track.set_target(path(0.0))
        limits = [qc.JointPositionLimits(), qc.JointVelocityLimits(), qc.JointAccelerationLimits(a_max=5.0)]
        mpc = qpik.MPC(robot, tasks, limits, horizon=horizon, dt=DT, structured=structured, time_budget=None)
        mpc.set_reference(track, path)
        q, commands, fast = robot.q_neutral.copy(), [], []
        for _ in range(120):
            qd = mpc.step(q)
            fast.append(mpc.last.structured)
            commands.append(np.r_[qd, mpc.plan.qd.reshape(-1)])
            q = robot.integrate(q, qd, DT)
        runs[structured] = (np.array(commands), fast)
    (a, structured), (b, dense) = runs[True], runs[False]
    np.testing.assert_allclose(a[:, : robot.n], b[:, : robot.n], atol=1e-7)  # the commands
    np.testing.assert_allclose(a, b, atol=5e-5)  # the plans, to both backends' tolerance
    # not vacuous, and when each path runs follows from the path: the smooth circle, at rates
    # far from their limits, takes the Riccati path from the first step after the start
    # from rest until the jump enters the preview; the jump (17 cm at once, rates that must
    # reach their limits) takes the dense QP; structured=False never takes the Riccati path
    sees_jump = next(k for k in range(120) if (k + horizon) * DT > 0.605)
    assert all(structured[1:sees_jump]) and not any(structured[sees_jump : sees_jump + 10])
    assert not any(dense)
