"""The one-call native step (qpik.native_step) gives what the Python step gives, to 1e-12,
and the same named errors: two controllers of one set-up, one with the native step and
one without (QPIK_NATIVE_STEP=0), stepped in lockstep from the same states."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

import qpik
from qpik import constraints as qc
from qpik import spatial
from qpik.demos.circle import circle
from qpik.demos.obstacle import TARGETS, obstacle_scene
from qpik.native_step import RANK, STATUS
from tests.conftest import requires_compiler

pytestmark = requires_compiler
DT = 0.01
Build = Callable[[], tuple[qpik.Controller, Callable[[int], None]]]  # controller, set the targets of step k


def _twins(build: Build, monkeypatch: pytest.MonkeyPatch) -> tuple[tuple, tuple]:
    native = build()
    with monkeypatch.context() as patch:
        patch.setenv("QPIK_NATIVE_STEP", "0")
        python = build()
    assert native[0].native and not python[0].native
    return native, python


def _lockstep(native: tuple, python: tuple, robot: qpik.Robot, q: np.ndarray, steps: int) -> int:
    """Step both from the native controller's states; the steps the native call took."""
    (fast, aim_fast), (slow, aim_slow) = native, python
    taken = 0
    for k in range(steps):
        aim_fast(k)
        aim_slow(k)
        qd = fast.step(q, DT)
        taken += fast.last_native
        np.testing.assert_allclose(qd, slow.step(q, DT), rtol=0.0, atol=1e-12, err_msg=f"step {k}")
        assert fast.last.status == slow.last.status
        q = robot.integrate(q, qd, DT)
    return taken


def _circle(robot: qpik.Robot) -> Build:
    center = robot.fk(robot.q_neutral)[:3, 3] - np.array([0.1, 0.0, 0.0])

    def build() -> tuple[qpik.Controller, Callable[[int], None]]:
        track = qpik.tasks.PositionTask(gain=20.0)
        posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1.0, gain=2.0, priority=1)
        controller = qpik.Controller(
            robot, [track, posture], [qc.JointPositionLimits(), qc.JointVelocityLimits()]
        )

        def aim(k: int) -> None:
            track.set_target(*circle(center, 0.1, 4.0, k * DT))

        return controller, aim

    return build


@pytest.mark.parametrize("name", ["ur5e", "panda"])
def test_the_circle_demo_steps_natively_as_in_python(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    robot = qpik.robots.BUILTIN[name]()
    native, python = _twins(_circle(robot), monkeypatch)
    assert _lockstep(native, python, robot, robot.q_neutral.copy(), 1000) > 990


def test_the_obstacle_demo_steps_natively_as_in_python(monkeypatch: pytest.MonkeyPatch) -> None:
    robot = qpik.robots.panda()

    def build() -> tuple[qpik.Controller, Callable[[int], None]]:
        scene = obstacle_scene()

        def aim(k: int) -> None:
            scene.hand.set_target(scene.target(k // 250 % len(TARGETS)))

        return scene.controller, aim

    native, python = _twins(build, monkeypatch)
    steps = 250 * len(TARGETS)
    assert _lockstep(native, python, robot, robot.q_neutral.copy(), steps) > 0.95 * steps


def test_three_strict_levels_step_natively_as_in_python(monkeypatch: pytest.MonkeyPatch) -> None:
    """A frame task, the posture at priority 1 and damping at 2, from random states."""
    robot = qpik.robots.panda()
    rng = np.random.default_rng(3)
    targets = [robot.fk(robot.q_neutral) @ spatial.translation(rng.normal(0, 0.1, 3)) for _ in range(50)]

    def build() -> tuple[qpik.Controller, Callable[[int], None]]:
        track = qpik.tasks.FrameTask(orientation_weight=0.5)
        posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-2, priority=1)
        damping = qpik.tasks.DampingTask(weight=1e-3, priority=2)
        limits = [qc.JointPositionLimits(), qc.JointVelocityLimits()]
        controller = qpik.Controller(robot, [track, posture, damping], limits)

        def aim(k: int) -> None:
            track.set_target(targets[k // 10])

        return controller, aim

    native, python = _twins(build, monkeypatch)
    assert native[0].last.levels == 0 and _lockstep(native, python, robot, robot.q_neutral.copy(), 500) > 400


def _raised(controller: qpik.Controller, q: np.ndarray) -> str:
    with pytest.raises(qpik.QpikError) as info:
        controller.step(q, DT)
    return f"{type(info.value).__name__}: {info.value}"


def test_faults_raise_the_same_named_errors(monkeypatch: pytest.MonkeyPatch) -> None:
    """Infeasible limits (an arm fast towards its limits, braking at 1 rad/s² too late) and
    a NaN q: the same error, then both step on alike."""
    robot = qpik.robots.ur5e()

    def build() -> tuple[qpik.Controller, Callable[[int], None]]:
        posture = qpik.tasks.PostureTask(robot.q_max + 1.0, weight=1.0)
        limits = [qc.JointPositionLimits(), qc.JointAccelerationLimits(1.0, braking=False)]
        return qpik.Controller(robot, [posture], limits), lambda k: None

    native, python = _twins(build, monkeypatch)
    _lockstep(native, python, robot, robot.q_neutral.copy(), 20)
    assert native[0].last_native
    at_limit = robot.q_max - 1e-4
    infeasible = _raised(native[0], at_limit)
    assert infeasible.startswith("InfeasibleError") and infeasible == _raised(python[0], at_limit)
    nan = robot.q_neutral.copy()
    nan[2] = np.nan
    assert _raised(native[0], nan) == _raised(python[0], nan)
    assert "InvalidInputError" in _raised(python[0], nan)
    _lockstep(native, python, robot, robot.q_neutral.copy(), 20)


def test_the_extension_call_takes_usual_input_and_leaves_the_rest_to_python() -> None:
    """Controller.step calls the step as an extension function (checks in C) with a float64
    array and the last dt, and leaves other input (a list, a view with strides, another
    dtype or byte order, a NaN, a new or a numpy dt) to the Python checks before the native
    step: the same answers, bit for bit, as a twin that never takes the extension call, and
    the same named errors."""
    robot = qpik.robots.ur5e()
    build = _circle(robot)
    (fast, aim_fast), (slow, aim_slow) = build(), build()
    if fast._fast is None:
        pytest.skip("no Python headers to build the extension call with")
    slow._fast = None
    call, answered = fast._fast, [0]

    def counted(*args: object) -> np.ndarray | None:
        qd = call(*args)
        answered[0] += qd is not None
        return qd

    fast._fast = counted
    q, wide = robot.q_neutral.copy(), np.zeros((robot.n, 2))
    for k in range(200):
        aim_fast(k)
        aim_slow(k)
        wide[:, 0] = q
        given = [q, q.tolist(), q.astype(">f8"), wide[:, 0], q.astype(np.longdouble)][k % 5] if k < 100 else q
        dt = DT if k < 100 else [DT, np.float64(DT), 0.5 * DT, 0.5 * DT][k % 4]
        qd = fast.step(given, dt)
        assert np.array_equal(qd, slow.step(given, dt)), k
        assert (fast.last_native and slow.last_native) or k == 0
        q = robot.integrate(q, qd, DT)
    # the usual ones, an array at the last dt: 19 of the first 100 steps, 26 of the others
    assert answered[0] == 19 + 26
    nan = q.copy()
    nan[1] = np.nan
    assert _raised(fast, nan) == _raised(slow, nan)
    assert fast.step(q, DT) is not fast.step(q, DT)  # a new array each step


def test_steps_left_to_python_midway_go_on_as_a_python_step(monkeypatch: pytest.MonkeyPatch) -> None:
    """Three strict levels with collision avoidance, the target jumping out of reach: a native
    step that stops at a change of rank of the frozen rows (the Python step goes on from
    that level) or at a solve other than optimal (the Python step solves it again from the
    top: softening, relaxing) leaves the controller stepping as one that never stepped
    natively, to 1e-12, through those steps and the ones after."""
    robot = qpik.robots.panda()
    rng = np.random.default_rng(6)
    start = robot.fk(robot.q_neutral)
    targets = [start @ spatial.translation(rng.normal(0.0, 0.25, 3)) for _ in range(20)]

    def build() -> tuple[qpik.Controller, Callable[[int], None]]:
        scene = obstacle_scene()
        damping = qpik.tasks.DampingTask(weight=1e-3, priority=2)
        limits = [qc.JointPositionLimits(), qc.JointVelocityLimits(), qc.JointAccelerationLimits(5.0)]
        hand = qpik.tasks.FrameTask(orientation_weight=0.5)
        posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-2, priority=1)
        controller = qpik.Controller(robot, [hand, posture, damping], [*limits, scene.avoid])

        def aim(k: int) -> None:
            hand.set_target(targets[k // 100])

        return controller, aim

    (fast, aim_fast), (slow, aim_slow) = _twins(build, monkeypatch)
    statuses: dict[tuple[int, int], int] = {}
    q = robot.q_neutral.copy()
    for k in range(2000):
        aim_fast(k)
        aim_slow(k)
        qd = fast.step(q, DT)
        np.testing.assert_allclose(qd, slow.step(q, DT), rtol=0.0, atol=1e-12, err_msg=f"step {k}")
        assert fast.last.status == slow.last.status
        assert fast._native is not None
        key = (int(fast._native.outcome[1]), int(fast._native.report[3]))
        statuses[key] = statuses.get(key, 0) + 1
        q = robot.integrate(q, qd, DT)
    solve = next(code for code, what in STATUS.items() if what == "a solve other than optimal")
    resumed = sum(count for (status, level), count in statuses.items() if status == RANK and level > 0)
    assert resumed >= 1 and statuses.get((solve, 0), 0) >= 5, statuses


def test_a_level_left_one_direction_takes_the_minimiser_on_its_segment() -> None:
    """The Panda's posture below its hand (six frozen rows of seven joints: one direction
    free), pulled past the joint limits so that the velocity bounds bind: the level's
    answer from the closed form on the free segment (native/step.c, qpik_line_minimiser)
    is the level's QP's minimiser as quadprog (a dense active-set solver) finds it."""
    import qpsolvers

    robot = qpik.robots.panda()
    hand = qpik.tasks.FrameTask()
    posture = qpik.tasks.PostureTask(robot.q_max + 1.0, weight=1.0, gain=50.0, priority=1)
    controller = qpik.Controller(robot, [hand, posture], [qc.JointPositionLimits(), qc.JointVelocityLimits()])
    hand.set_target(robot.fk(robot.q_neutral))
    q, binding = robot.q_neutral.copy(), 0
    for _ in range(40):
        qd = controller.step(q, DT)
        level = controller.problem.levels[1]
        qp = level.qp
        assert qp.A.shape[0] == robot.n - 1
        rows = np.isfinite(qp.l) | np.isfinite(qp.u)
        G = np.vstack([qp.C[rows], -qp.C[rows]]) if rows.any() else None
        h = np.concatenate([qp.u[rows], -qp.l[rows]]) if rows.any() else None
        finite = np.isfinite(h) if h is not None else None
        reference = qpsolvers.solve_qp(
            qp.H, qp.g, None if G is None else G[finite], None if h is None else h[finite],
            qp.A, qp.b, controller.problem.lb, controller.problem.ub, solver="quadprog",
        )  # fmt: skip
        np.testing.assert_allclose(qd, reference, rtol=0.0, atol=1e-9)
        binding += bool(np.any(np.isclose(np.abs(qd), controller.problem.ub, rtol=0.0, atol=1e-12)))
        q = robot.integrate(q, qd, DT)
    assert controller.last_native and binding >= 10


def test_a_top_level_whose_unconstrained_minimiser_is_inside_takes_it() -> None:
    """The UR5e tracking a circle, its target jumping now and then so that velocity bounds
    bind: where the unconstrained minimiser meets every bound the step takes it without
    DAQP (no iterations), elsewhere DAQP solves; either is the QP's minimiser as quadprog
    finds it."""
    import qpsolvers

    robot = qpik.robots.ur5e()
    track = qpik.tasks.FrameTask()
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-3)
    limits = [qc.JointPositionLimits(), qc.JointVelocityLimits()]
    controller = qpik.Controller(robot, [track, posture], limits)
    start = robot.fk(robot.q_neutral)
    q, solved = robot.q_neutral.copy(), {True: 0, False: 0}
    for k in range(120):
        jump = 0.4 if k % 40 == 0 else 0.0  # far: the bounds bind for a few steps
        track.set_target(start @ spatial.translation([0.05 * np.sin(0.05 * k) + jump, 0.0, 0.0]))
        qd = controller.step(q, DT)
        qp, problem = controller.problem.levels[0].qp, controller.problem
        reference = qpsolvers.solve_qp(qp.H, qp.g, lb=problem.lb, ub=problem.ub, solver="quadprog")
        np.testing.assert_allclose(qd, reference, rtol=0.0, atol=1e-9, err_msg=f"step {k}")
        solved[controller.last.iterations > 0] += 1
        q = robot.integrate(q, qd, DT)
    assert controller.last_native and solved[False] > 60 and solved[True] >= 3, solved
