"""The frozen rows of a lower priority level stay independent where a Jacobian is singular."""

from __future__ import annotations

import casadi as ca
import numpy as np

import qpik
from qpik import constraints as qc
from qpik.problem import _dependent_free_factor


def _factor(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    x = ca.SX.sym("M", *M.shape)
    R, keep = _dependent_free_factor(x)
    f = ca.Function("factor", [x], [R, keep])
    R_num, keep_num = f(M)
    return np.array(R_num), np.array(keep_num).ravel()


def test_factor_of_a_rank_deficient_matrix_keeps_its_null_space() -> None:
    rng = np.random.default_rng(0)
    S = rng.normal(size=(4, 6))
    S[3] = S[0] + 2 * S[1]  # rank 3
    M = S.T @ S / np.trace(S.T @ S)
    R, keep = _factor(M)
    np.testing.assert_allclose(R.T @ R, M, atol=1e-12)
    assert keep.sum() == 3
    kept = R[keep == 1]
    assert np.linalg.matrix_rank(kept) == 3  # independent rows only
    null = np.linalg.svd(S)[2][3:]  # an independent computation of the null space
    np.testing.assert_allclose(kept @ null.T, 0.0, atol=1e-10)
    full, keep_full = _factor(np.eye(6) + M)
    assert keep_full.sum() == 6
    np.testing.assert_allclose(full.T @ full, np.eye(6) + M, atol=1e-12)


def test_a_singular_wrist_at_its_limit_keeps_both_levels_solvable() -> None:
    # the pose where daqp's workspace once died: q5 = 2π (wrist singular) at its limit
    robot = qpik.robots.ur5e()
    q = np.array([5.802, 5.595, -2.389, 0.764, 2 * np.pi, -1.001])
    assert np.linalg.matrix_rank(robot.jacobian(q), tol=1e-6) == 5
    track = qpik.tasks.FrameTask(position_weight=1, orientation_weight=0.3, lm_damping=1e-6)
    T = robot.fk(q)
    T[:3, 3] += [0.05, 0.0, -0.05]
    track.set_target(T)
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-4, priority=1)
    limits = [qc.JointPositionLimits(), qc.JointVelocityLimits(), qc.JointAccelerationLimits(a_max=10)]
    for solver in ("daqp", "proxsuite", "osqp"):
        controller = qpik.Controller(robot, [track, posture], limits, solver=solver)
        alone = qpik.Controller(robot, [track], limits, solver=solver)
        x = q.copy()
        for k in range(20):
            qd = controller.step(x, 0.004)
            if solver == "daqp":  # the others may fall back to level 0's rates near the singularity
                assert "kept" not in controller.last.status, k
            if k == 0:  # at the singular pose the posture has one direction to act in
                assert "no freedom" not in controller.last.status
            J = robot.jacobian(x)
            np.testing.assert_allclose(J @ qd, J @ alone.step(x, 0.004), atol=1e-6)  # level 0 untouched
            alone.problem.qd_prev[...] = qd
            x = robot.integrate(x, qd, 0.004)
        assert np.max(x - robot.q_max) <= 1e-12
