"""qpik.solve_ik: every method on every built-in arm, the notes' Newton step, the direct
search's weakness, unreachable and bad targets."""

from __future__ import annotations

import numpy as np
import pytest

import qpik
from qpik import spatial

ARMS = ["ur5e", "panda", "iiwa14", "puma560", "planar_2link", "planar_chain"]
TOL = 1e-5
RESTARTS = 50  # a budget of work, not of time: a solve gives the same answer on any machine


def _robot(name: str) -> qpik.Robot:
    return qpik.robots.planar_chain(4) if name == "planar_chain" else qpik.robots.BUILTIN[name]()


def _mid(robot: qpik.Robot) -> np.ndarray:
    finite = np.isfinite(robot.q_min) & np.isfinite(robot.q_max)
    return np.where(finite, 0.5 * (robot.q_min + robot.q_max), 0.0)


def _poses(robot: qpik.Robot, count: int, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [robot.fk(rng.uniform(robot.q_min, robot.q_max)) for _ in range(count)]


@pytest.mark.parametrize("method", ["dls", "newton", "qp"])
@pytest.mark.parametrize("name", ARMS)
def test_random_reachable_poses(name: str, method: str) -> None:
    robot = _robot(name)
    planar = name.startswith("planar")  # a planar arm reaches positions, not full poses
    count = 500 if method != "qp" else 150
    solved = 0
    for k, T in enumerate(_poses(robot, count)):
        result = qpik.solve_ik(
            robot,
            T,
            q0=_mid(robot),
            method=method,
            position_only=planar,
            seed=k,
            timeout=None,
            restarts=RESTARTS,
        )
        assert np.all(result.q >= robot.q_min) and np.all(result.q <= robot.q_max)
        assert result.restarts <= RESTARTS
        if result.success:
            solved += 1
            e = spatial.pose_error(robot.fk(result.q), T)
            assert np.linalg.norm(e[:3]) <= TOL and (planar or np.linalg.norm(e[3:]) <= TOL)
    assert solved >= 0.99 * count, f"{method} on {name}: {solved}/{count}"


def test_newton_takes_the_notes_step() -> None:
    robot = qpik.robots.ur5e()
    q0 = robot.q_neutral + 0.1
    T = robot.fk(q0 + np.array([0.05, -0.04, 0.03, 0.02, -0.05, 0.04]))
    result = qpik.solve_ik(robot, T, q0=q0, method="newton", max_iterations=1, restarts=False)
    T0, J = robot.fk_jacobian(q0)
    dq = spatial.quat_difference(spatial.quat_from_matrix(T[:3, :3]), spatial.quat_from_matrix(T0[:3, :3]))
    dx = np.r_[T[:3, 3] - T0[:3, 3], 2.0 * np.sign(dq[0]) * dq[1:]]  # the notes' §4.4.1 Δx
    np.testing.assert_allclose(result.q, q0 + np.linalg.pinv(J) @ dx, atol=1e-9)


def test_direct_search_is_the_weaker_baseline() -> None:
    """The notes' §2 point as work, not time: from one start, a quasi-Newton descent on the
    Frobenius distance converges no more often than damped least squares and needs many
    times its iterations to get there."""
    robot = qpik.robots.ur5e()
    direct, dls = [], []
    for T in _poses(robot, 40, seed=3):
        direct.append(qpik.solve_ik(robot, T, q0=_mid(robot), method="direct", restarts=False, timeout=None))
        dls.append(qpik.solve_ik(robot, T, q0=_mid(robot), method="dls", restarts=False, timeout=None))
    rate = [np.mean([r.success for r in results]) for results in (direct, dls)]
    work = [np.median([r.iterations for r in results if r.success]) for results in (direct, dls)]
    assert rate[0] <= rate[1] + 0.1 and rate[1] >= 0.5
    assert work[0] >= 3 * work[1], work
    assert all(np.all(r.q >= robot.q_min) and np.all(r.q <= robot.q_max) for r in direct)


@pytest.mark.parametrize("method", ["dls", "newton", "qp", "direct"])
def test_unreachable_target_returns_the_best_q(method: str) -> None:
    robot = qpik.robots.panda()
    T = robot.fk(robot.q_neutral)
    T[:3, 3] = [3.0, 0.0, 0.5]  # 3 m away
    result = qpik.solve_ik(robot, T, method=method, seed=0, timeout=None, restarts=3)
    assert not result.success and result.restarts == 3  # no attempt converged: it spent the budget
    assert np.all(np.isfinite(result.q))
    assert np.all(result.q >= robot.q_min) and np.all(result.q <= robot.q_max)
    assert result.position_error > 1.5


def test_results_are_reproducible_and_bad_input_is_named() -> None:
    robot = qpik.robots.panda()
    T = _poses(robot, 1, seed=5)[0]
    a = qpik.solve_ik(robot, T, q0=robot.q_min + 1e-3, seed=4, timeout=None)
    b = qpik.solve_ik(robot, T, q0=robot.q_min + 1e-3, seed=4, timeout=None)
    np.testing.assert_array_equal(a.q, b.q)
    assert a.method == "dls" and a.iterations >= 1
    with pytest.raises(qpik.InvalidInputError, match="target"):
        qpik.solve_ik(robot, np.full((4, 4), np.nan))
    with pytest.raises(qpik.InvalidInputError, match="target"):
        qpik.solve_ik(robot, 2.0 * np.eye(4))
    with pytest.raises(qpik.InvalidInputError, match="method"):
        qpik.solve_ik(robot, T, method="ccd")
    with pytest.raises(qpik.InvalidInputError, match="constraints"):
        qpik.solve_ik(robot, T, method="dls", constraints=[qpik.constraints.JointPositionLimits()])
    with pytest.raises(qpik.FrameNotFoundError):
        qpik.solve_ik(robot, T, frame="nowhere")
    for method in ("dls", "newton", "qp", "direct"):
        with pytest.raises(qpik.InvalidInputError, match="q0"):
            qpik.solve_ik(robot, T, q0=np.full(7, np.nan), method=method)
        with pytest.raises(qpik.InvalidInputError, match="q0"):
            qpik.solve_ik(robot, T, q0=[0.0, 1.0], method=method)


@pytest.mark.parametrize("method", ["dls", "newton"])
def test_the_loop_in_c_is_the_loop_in_python(method: str) -> None:
    """The C loop of an attempt (qpik.ik.attempt_loop) and the Python loop it replaces give the
    same q, iterations and errors, bit for bit, from starts inside and outside the limits."""
    from qpik.ik.dls import DampedLeastSquares
    from qpik.ik.newton import IteratedJacobian
    from qpik.ik.target import Target

    # private on purpose: the C loop replaces the Python one behind one public call, so the
    # only way to run both on the same attempt is to take the compiled loop out (_iteration)
    kind = DampedLeastSquares if method == "dls" else IteratedJacobian
    robot = qpik.robots.panda()
    rng = np.random.default_rng(3)
    outside = robot.q_max + 0.5
    for i, T in enumerate(_poses(robot, 40, seed=9)):
        solver = kind(Target(robot, T, None, False), TOL)
        iteration = solver._iteration
        if iteration.native is None:
            pytest.skip("no C compiler")
        start = outside if i == 0 else rng.uniform(robot.q_min, robot.q_max)
        native = solver.attempt(start, np.inf, 25)
        iteration.native, loop = None, iteration.native
        try:
            python = solver.attempt(start, np.inf, 25)
        finally:
            iteration.native = loop
        np.testing.assert_array_equal(native.q, python.q)
        assert (native.iterations, native.converged) == (python.iterations, python.converged)
    nan_translation = np.eye(4)
    nan_translation[0, 3] = np.nan
    # both loops refuse a target that is no pose (NaN or inf anywhere, or not rigid)
    for bad in (np.full((4, 4), np.nan), nan_translation, 2.0 * np.eye(4), np.diag([1.0, 1.0, -1.0, 1.0])):
        solver = kind(Target(robot, bad, None, False, checked=False), TOL)
        iteration = solver._iteration
        for loop in (iteration.native, None):
            saved, iteration.native = iteration.native, loop
            try:
                with pytest.raises(qpik.InvalidInputError, match="target"):
                    solver.attempt(robot.q_neutral, np.inf, 25)
            finally:
                iteration.native = saved
        assert (native.position_error, native.orientation_error) == (
            python.position_error,
            python.orientation_error,
        )


def test_qp_keeps_a_collision_distance() -> None:
    from qpik.collision import Box, Obstacle, distances

    robot = qpik.robots.panda()
    box = Obstacle(Box([0.1, 0.1, 0.1]), pose=spatial.translation([0.45, 0.0, 0.35]), name="box")
    avoid = qpik.constraints.CollisionAvoidance([box], self_collision=False, min_distance=0.01)
    T = robot.fk(robot.q_neutral)
    T[:3, 3] = [0.45, 0.0, 0.2]  # right under the box: the arm must reach around it
    reached = 0
    for seed in range(40):  # random restarts start inside the box too: no answer may stay there
        result = qpik.solve_ik(
            robot,
            T,
            method="qp",
            constraints=[avoid],
            position_only=True,
            timeout=None,
            restarts=10,
            seed=seed,
        )
        closest = min(d.distance for d in distances(robot, result.q, [box], self_collision=False))
        assert not result.success or closest >= 0.01 - 1e-5, (seed, closest)
        reached += result.success
    assert reached >= 30, reached
