"""The backends agree, swap at run time, and report infeasibility as InfeasibleError."""

from __future__ import annotations

import numpy as np
import pytest

import qpik
from qpik import constraints as qc
from tests.conftest import RegisterBackend

BACKENDS = ["daqp", "proxsuite", "osqp", "qpoases", "qpsolvers:clarabel", "qpsolvers:quadprog"]
DT = 0.01


def _scenario(
    robot: qpik.Robot, solver: str, hierarchy: bool
) -> tuple[qpik.Controller, qpik.tasks.FrameTask]:
    track = qpik.tasks.FrameTask(position_weight=1.0, orientation_weight=0.5, gain=10.0, lm_damping=0.0)
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-2, priority=1 if hierarchy else 0)
    controller = qpik.Controller(
        robot, [track, posture], [qc.JointPositionLimits(), qc.JointVelocityLimits()], solver=solver
    )
    return controller, track


def _targets(robot: qpik.Robot, count: int) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    out = []
    for _ in range(count):
        T = robot.fk(robot.q_neutral)
        T[:3, 3] += rng.normal(size=3) * 0.4  # far enough that velocity limits bind
        out.append(T)
    return out


@pytest.mark.parametrize("hierarchy", [False, True])
@pytest.mark.parametrize("name", ["ur5e", "panda"])
def test_backends_agree_on_the_same_steps(name: str, hierarchy: bool) -> None:
    robot = qpik.robots.BUILTIN[name]()
    controllers = {s: _scenario(robot, s, hierarchy) for s in BACKENDS}
    rng = np.random.default_rng(1)
    active = 0
    for T in _targets(robot, 20):
        q = np.clip(robot.q_neutral + rng.normal(size=robot.n) * 0.3, robot.q_min, robot.q_max)
        results = {}
        for solver, (controller, track) in controllers.items():
            track.set_target(T)
            results[solver] = controller.step(q, DT)
        for solver, qd in results.items():
            np.testing.assert_allclose(qd, results["daqp"], atol=1e-5, err_msg=solver)
        active += int(np.any(np.isclose(np.abs(results["daqp"]), robot.v_max)))
    assert active > 5  # bounds were active in many of the compared steps


def test_swapping_the_backend_at_run_time() -> None:
    robot = qpik.robots.ur5e()
    controller, track = _scenario(robot, "daqp", hierarchy=True)
    q = robot.q_neutral.copy()
    track.set_target(_targets(robot, 1)[0])
    reference = controller.step(q, DT)
    for solver in ("osqp", "proxsuite", "qpsolvers:quadprog", "daqp"):
        controller.solver = solver
        assert controller.solver == solver
        np.testing.assert_allclose(controller.step(q, DT), reference, atol=1e-5)
        assert controller.last.status != "not run"
        assert controller.last.levels == 2


def test_unknown_backends_are_named() -> None:
    robot = qpik.robots.ur5e()
    with pytest.raises(qpik.InvalidInputError, match="unknown solver 'gurobi'"):
        _scenario(robot, "gurobi", hierarchy=False)
    with pytest.raises(qpik.InvalidInputError, match="qpsolvers backend 'nosuch' is not installed"):
        _scenario(robot, "qpsolvers:nosuch", hierarchy=False)


class _Contradiction(qc.Constraint):
    """Two rows no rate can satisfy: x1 + x2 >= 1 and x1 + x2 <= -1."""

    def build(self, ctx):
        import casadi as ca

        row = ca.DM([[1.0, 1.0] + [0.0] * (ctx.q.numel() - 2)])
        return qc.ConstraintRows(C=ca.vertcat(row, row), l=ca.DM([1.0, -np.inf]), u=ca.DM([np.inf, -1.0]))


@pytest.mark.parametrize("solver", BACKENDS)
def test_infeasible_rows_raise_a_named_error(solver: str) -> None:
    """Whatever the backend says (proxsuite runs out of iterations, quadprog and clarabel
    find nothing), infeasible rows are an InfeasibleError naming the constraint."""
    robot = qpik.robots.ur5e()
    posture = qpik.tasks.PostureTask(robot.q_neutral)
    controller = qpik.Controller(robot, [posture], [_Contradiction()], solver=solver)
    with pytest.raises(qpik.InfeasibleError, match=solver) as info:
        controller.step(robot.q_neutral, DT)
    assert "_Contradiction" in str(info.value) and info.value.conflicts


class _Flaky(qpik.solvers.QPSolver):
    """A backend that fails on every problem, feasible or not."""

    name = "flaky"

    def _solve(self, qp: qpik.solvers.QP, fresh: bool) -> np.ndarray:
        raise qpik.solvers.BackendError("gave up")


def test_a_failure_on_a_feasible_problem_stays_a_solver_error(registered_backend: RegisterBackend) -> None:
    robot = qpik.robots.ur5e()
    solver = registered_backend("flaky_test", _Flaky)
    controller = qpik.Controller(robot, [qpik.tasks.PostureTask(robot.q_neutral)], solver=solver)
    with pytest.raises(qpik.SolverError, match="flaky reports gave up"):
        controller.step(robot.q_neutral, DT)


def test_step_info_reports_the_solve() -> None:
    robot = qpik.robots.panda()
    controller, track = _scenario(robot, "daqp", hierarchy=True)
    track.set_target(_targets(robot, 1)[0])
    controller.step(robot.q_neutral, DT)
    last = controller.last
    assert last.status == "optimal" and last.levels == 2 and last.iterations >= 1
    assert last.solve_time > 0
    errors = last.task_errors
    assert set(errors) == set(controller.tasks)
    assert errors[track] > 0.1


def test_import_loads_no_backend() -> None:
    import subprocess
    import sys

    heavy = "('daqp', 'proxsuite', 'osqp', 'qpsolvers', 'scipy')"
    code = f"import sys, qpik; print(sorted(m for m in {heavy} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_polish_finds_the_exact_minimiser_or_declines() -> None:
    """Against DAQP (an exact active-set method) on random QPs with active rows: from a
    perturbed answer the polished one is exact; from a wrong active set it declines."""
    from qpik.solvers.daqp_solver import DaqpSolver
    from qpik.solvers.polish import polish

    rng = np.random.default_rng(4)
    active = 0
    for _ in range(50):
        n, r = 6, 8
        M = rng.normal(size=(n, n))
        H, g = M @ M.T + 1e-3 * np.eye(n), rng.normal(size=n)
        G, h = rng.normal(size=(r, n)), rng.uniform(0.0, 0.5, size=r)
        empty = np.zeros((0, n))
        qp = qpik.solvers.QP(
            H, g, np.full(n, -np.inf), np.full(n, np.inf), G, np.full(r, -np.inf), h, empty, np.zeros(0)
        )
        x = DaqpSolver().solve(qp)
        active += int(np.any(np.isclose(G @ x, h)))
        exact = polish(H, g, G, h, empty, np.zeros(0), x + 1e-9 * rng.normal(size=n))
        assert exact is not None
        np.testing.assert_allclose(exact, x, atol=1e-9)
        assert polish(H, g, G, h, empty, np.zeros(0), np.zeros(n) - 10.0) is None or np.allclose(
            polish(H, g, G, h, empty, np.zeros(0), np.zeros(n) - 10.0), x, atol=1e-9
        )
    assert active > 25


def test_daqp_through_its_c_interface_matches_its_python_wrapper() -> None:
    """qpik.solvers.daqp_native drives DAQP's C solver as daqp.Model does (qpik's own build
    of the same sources, qpik.solvers.daqp_build: its sums may round otherwise than the
    package's): the same answers to rounding and the same iteration counts over a
    warm-started sequence, with bounds only, rows, and rows plus equalities."""
    from qpik.solvers import daqp_native
    from qpik.solvers.base import QP
    from qpik.solvers.daqp_solver import DaqpSolver

    if not daqp_native.available():
        pytest.skip("DAQP's C interface is not usable here (no compiler)")
    rng = np.random.default_rng(3)
    n = 7
    for rows, equalities in ((0, 0), (12, 0), (6, 2)):
        native, wrapped = DaqpSolver(native=True), DaqpSolver(native=False)
        C, A = rng.standard_normal((rows, n)), rng.standard_normal((equalities, n))
        l, u, b = np.full(rows, -np.inf), np.full(rows, np.inf), np.zeros(equalities)
        H, g = np.eye(n), np.zeros(n)
        lb, ub = -np.ones(n), np.ones(n)
        qp = QP(H, g, lb, ub, C, l, u, A, b)
        for _ in range(30):  # the QP's arrays are rewritten in place, as a controller does
            M = rng.standard_normal((n, n))
            H[...] = M @ M.T + 0.1 * np.eye(n)
            g[...] = 3 * rng.standard_normal(n)
            C[...] = rng.standard_normal((rows, n))
            l[...] = np.where(rng.random(rows) < 0.5, -0.3 * rng.random(rows), -np.inf)
            b[...] = 0.1 * rng.standard_normal(equalities)
            x_native, x_wrapped = native.solve(qp), wrapped.solve(qp)
            np.testing.assert_allclose(x_native, x_wrapped, rtol=0.0, atol=1e-12)
            assert native.iterations == wrapped.iterations
            assert native.status == wrapped.status == "optimal"
        assert isinstance(native._model, daqp_native.NativeDaqp)  # private: which driver ran is the point
