"""The frozen rows of a lower priority level stay independent where a Jacobian is singular."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import qpik
from qpik import constraints as qc
from qpik.problem import orthonormal_rows


def _rows(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return _rows_and_dropped(S)[:2]


def _rows_and_dropped(S: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    x = ca.SX.sym("S", *S.shape)
    Z, keep, dropped = ca.Function("rows", [x], list(orthonormal_rows(x)))(S)
    return np.array(Z), np.array(keep).ravel(), np.array(dropped)


def test_rows_of_a_rank_deficient_stack_span_its_row_space_orthonormally() -> None:
    rng = np.random.default_rng(0)
    S = rng.normal(size=(5, 6))
    S[3] = S[0] + 2 * S[1]  # dependent
    S[4] = 0.0  # a structurally zero row (a planar arm's z row)
    S[1] *= 1e-4  # small but independent: kept
    Z, keep = _rows(S)
    np.testing.assert_array_equal(keep, [1, 1, 1, 0, 0])
    kept = Z[keep == 1]
    np.testing.assert_allclose(kept @ kept.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(Z[keep == 0], 0.0)
    null = np.linalg.svd(S)[2][3:]  # an independent computation of the null space
    np.testing.assert_allclose(kept @ null.T, 0.0, atol=1e-10)
    # a nearly dependent row (remainder 1e-4 of its norm) is dropped, and weighted by its
    # remainder r (its part outside the kept rows' span, here by SVD) as r rᵀ / (1e-6 |S_i|²)
    S[3] += 1e-4 * null[0] * np.linalg.norm(S[3])
    _, keep, dropped = _rows_and_dropped(S)
    assert keep[3] == 0.0
    basis = np.linalg.svd(S[[0, 1, 2]])[2][:3]
    r = S[3] - basis.T @ (basis @ S[3])
    np.testing.assert_allclose(dropped, np.outer(r, r) / (1e-6 * S[3] @ S[3]), atol=1e-9)
    assert np.linalg.eigvalsh(dropped)[-1] == pytest.approx(1e-2, rel=1e-6)  # (1e-4)² / 1e-6
    # one that departs by 1e-2 of its norm is kept
    S[3] += 1e-2 * null[1] * np.linalg.norm(S[3])
    assert _rows(S)[1][3] == 1.0
    full, keep_full = _rows(rng.normal(size=(6, 6)))
    assert keep_full.sum() == 6
    np.testing.assert_allclose(full @ full.T, np.eye(6), atol=1e-12)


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
