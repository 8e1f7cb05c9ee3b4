"""The backends agree, swap at run time, and report infeasibility as InfeasibleError."""

from __future__ import annotations

import numpy as np
import pytest

import qpik
from qpik import constraints as qc

BACKENDS = ["daqp", "proxsuite", "osqp", "qpoases", "qpsolvers:clarabel", "qpsolvers:quadprog"]
DT = 0.01


def _scenario(
    robot: qpik.Robot, solver: str, hierarchy: bool
) -> tuple[qpik.Controller, qpik.tasks.FrameTask]:
    track = qpik.tasks.FrameTask(position_weight=1.0, orientation_weight=0.5, gain=10.0)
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


@pytest.mark.parametrize("solver", ["daqp", "osqp", "proxsuite"])
def test_infeasible_rows_raise_a_named_error(solver: str) -> None:
    robot = qpik.robots.ur5e()
    posture = qpik.tasks.PostureTask(robot.q_neutral)
    controller = qpik.Controller(robot, [posture], [_Contradiction()], solver=solver)
    # proxsuite 0.8 runs out of iterations on this problem instead of detecting it
    expected = qpik.SolverError if solver == "proxsuite" else qpik.InfeasibleError
    with pytest.raises(expected, match=solver) as info:
        controller.step(robot.q_neutral, DT)
    if expected is qpik.InfeasibleError:
        assert "_Contradiction" in str(info.value) and info.value.conflicts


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
