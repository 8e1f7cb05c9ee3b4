"""IK as a process sees it: one input check for every method, the clock started after the
build, solves from several threads at once."""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
import pytest

import qpik
from qpik.ik.dls import DampedLeastSquares
from qpik.ik.solve import METHODS


@pytest.fixture(scope="module")
def arm() -> qpik.Robot:
    return qpik.robots.ur5e()


def _bad_targets(arm: qpik.Robot) -> dict[str, np.ndarray]:
    good = arm.fk(arm.q_neutral + 0.2)
    cases = {}
    for name, (row, column, value) in {
        "NaN in the translation": (0, 3, np.nan),
        "inf in the translation": (1, 3, np.inf),
        "-inf in the translation": (2, 3, -np.inf),
        "NaN in the rotation": (0, 0, np.nan),
        "inf in the last row": (3, 3, np.inf),
    }.items():
        T = good.copy()
        T[row, column] = value
        cases[name] = T
    return cases


@pytest.mark.parametrize("method", METHODS)
def test_every_method_refuses_a_non_finite_target_before_any_work(arm: qpik.Robot, method: str) -> None:
    """The issue's reproduction: dls and newton took a NaN translation and spent the whole
    timeout (or 100 restarts) before ``success=False, position_error=nan``."""
    for name, T in _bad_targets(arm).items():
        with pytest.raises(qpik.InvalidInputError, match="target contains NaN or inf"):
            qpik.solve_ik(arm, T, method=method)
        with pytest.raises(qpik.InvalidInputError, match="target contains NaN or inf"):
            qpik.solve_ik(arm, T, method=method, timeout=None, restarts=100)
        assert name


@pytest.mark.parametrize("method", METHODS)
def test_every_method_refuses_a_non_finite_start(arm: qpik.Robot, method: str) -> None:
    T = arm.fk(arm.q_neutral + 0.2)
    for value in (np.nan, np.inf, -np.inf):
        q0 = arm.q_neutral.copy()
        q0[2] = value
        with pytest.raises(qpik.InvalidInputError, match="q0 contains NaN or inf"):
            qpik.solve_ik(arm, T, q0=q0, method=method)
        with pytest.raises(qpik.InvalidInputError, match="q0 contains NaN or inf"):
            qpik.solve_ik(arm, T, q0=list(q0), method=method)


def test_a_batch_refuses_non_finite_targets_and_starts(arm: qpik.Robot) -> None:
    targets = np.array([arm.fk(arm.q_neutral)] * 3)
    targets[1, 0, 3] = np.nan
    with pytest.raises(qpik.InvalidInputError, match="targets contains NaN or inf"):
        qpik.solve_ik_batch(arm, targets, progress=False)
    with pytest.raises(qpik.InvalidInputError, match="q0 contains NaN or inf"):
        qpik.solve_ik_batch(arm, targets[[0, 2]], q0=[np.inf] * 6, progress=False)


def test_the_first_constrained_solve_builds_outside_its_timeout(arm: qpik.Robot) -> None:
    """The issue's reproduction: the first ``method="qp"`` solve with collision avoidance
    counted its build (the controller, the distance measures) in its timeout and failed
    with 0 restarts, where the identical second call succeeded. Here the timeout (50 ms)
    is far shorter than the build of new constraints and far longer than an attempt."""
    T = arm.fk(arm.q_neutral + 0.3)
    box = qpik.collision.Obstacle(
        qpik.collision.Box([0.1, 0.1, 0.1]), pose=qpik.spatial.translation(T[:3, 3] + [0.0, 0.22, 0.0])
    )
    for self_collision in (False, True):
        avoid = qpik.constraints.CollisionAvoidance([box], self_collision=self_collision)
        first = qpik.solve_ik(arm, T, method="qp", constraints=[avoid], seed=0, timeout=0.05)
        second = qpik.solve_ik(arm, T, method="qp", constraints=[avoid], seed=0, timeout=0.05)
        assert first.success and second.success
        assert (first.restarts, first.iterations) == (second.restarts, second.iterations)


@pytest.mark.parametrize("method", METHODS)
def test_solves_from_four_threads_equal_the_serial_ones(arm: qpik.Robot, method: str) -> None:
    rng = np.random.default_rng(4)
    targets = [arm.fk(rng.uniform(-1.0, 1.0, arm.n) * 0.4 + arm.q_neutral) for _ in range(12)]
    options = {"method": method, "timeout": None, "restarts": 3}
    serial = [qpik.solve_ik(arm, T, seed=i, **options) for i, T in enumerate(targets)]
    found: dict[int, qpik.IKResult] = {}

    def work(k: int) -> None:
        for i in range(k, len(targets), 4):
            found[i] = qpik.solve_ik(arm, targets[i], seed=i, **options)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for i, result in enumerate(serial):
        assert found[i].success == result.success
        if method == "qp":  # its backend's warm start follows each controller's history
            np.testing.assert_allclose(found[i].q, result.q, atol=1e-6)
        else:
            np.testing.assert_array_equal(found[i].q, result.q)


def test_a_registered_method_solves_and_unregistered_is_unknown_again(arm: qpik.Robot) -> None:
    calls: list[int] = []

    def counted(target: Any, tol: float, constraints: Any) -> Any:
        calls.append(1)
        return DampedLeastSquares(target, tol, constraints)

    T = arm.fk(arm.q_neutral + 0.2)
    qpik.ik.register_method("counted", qpik.ik.IKMethod(counted, iterations=25))
    try:
        result = qpik.solve_ik(arm, T, method="counted", timeout=None, restarts=3, seed=0)
        reference = qpik.solve_ik(arm, T, method="dls", timeout=None, restarts=3, seed=0)
        assert calls == [1] and result.success and result.method == "counted"
        np.testing.assert_array_equal(result.q, reference.q)
        with pytest.raises(qpik.InvalidInputError, match="only method='qp' takes constraints"):
            qpik.solve_ik(arm, T, method="counted", constraints=[qpik.constraints.JointVelocityLimits()])
        with pytest.raises(qpik.InvalidInputError, match="cannot register"):
            qpik.ik.register_method("dls", qpik.ik.IKMethod(counted, iterations=1))
    finally:
        qpik.ik.unregister_method("counted")
    with pytest.raises(qpik.InvalidInputError, match="method must be one of"):
        qpik.solve_ik(arm, T, method="counted")
