"""Whatever a backend raises or returns arrives as a qpik error, and the next step works."""

from __future__ import annotations

import math

import numpy as np
import pytest

import qpik
from qpik import constraints as qc
from qpik.solvers import QP, QPSolver, make_solver, register_backend, unregister_backend
from tests.conftest import RegisterBackend

DT = 0.01


class FaultyBackend(QPSolver):
    """daqp, except on chosen calls: ``"raise"`` an arbitrary exception, return ``"nan"``,
    or return a point ``"outside"`` the bounds."""

    name = "faulty"

    def __init__(self, faults: dict[int, str]) -> None:
        super().__init__()
        self.faults = faults
        self.calls = 0
        self.inner = make_solver("daqp")

    def _solve(self, qp: QP, fresh: bool) -> np.ndarray:
        fault = self.faults.get(self.calls)
        self.calls += 1
        if fault == "raise":
            raise RuntimeError("injected failure")
        x = self.inner.solve(qp)
        self.status = self.inner.status
        if fault == "nan":
            return x * math.nan
        if fault == "outside":
            return qp.ub + 1.0
        return x


def _panda_controller(solver: str, hierarchy: bool = False) -> tuple[qpik.Controller, qpik.Robot]:
    robot = qpik.robots.panda()
    track = qpik.tasks.FrameTask(gain=10.0, lm_damping=0.0)  # undamped, so that
    T = robot.fk(robot.q_neutral)
    T[:3, 3] += [0.3, -0.2, 0.1]  # far: velocity limits bind
    track.set_target(T)
    posture = qpik.tasks.PostureTask(robot.q_neutral - 0.3, weight=1e-2, priority=int(hierarchy))
    limits = [qc.JointPositionLimits(), qc.JointVelocityLimits()]
    return qpik.Controller(robot, [track, posture], limits, solver=solver), robot


def test_injected_faults_become_solver_errors_and_the_next_step_works(
    registered_backend: RegisterBackend,
) -> None:
    faults = {2: "raise", 4: "nan", 6: "outside", 7: "raise", 8: "nan"}
    registered_backend("faulty", lambda: FaultyBackend(faults))
    controller, robot = _panda_controller("faulty")
    reference, _ = _panda_controller("daqp")
    q = robot.q_neutral.copy()
    messages = {
        "raise": "faulty raised RuntimeError: injected failure",
        "nan": "faulty returned a non-finite q̇",
        "outside": "outside its bounds",
    }
    for k in range(12):
        expected = reference.step(q, DT)
        if k in faults:
            with pytest.raises(qpik.SolverError, match=messages[faults[k]]):
                controller.step(q, DT)
            reference.problem.qd_prev[...] = controller.problem.qd_prev  # both keep the last command
            continue
        qd = controller.step(q, DT)
        np.testing.assert_allclose(qd, expected, atol=1e-9)
        assert np.all(np.abs(qd) <= robot.v_max + 1e-12)
        q = robot.integrate(q, qd, DT)
    assert np.any(np.isclose(np.abs(expected), robot.v_max))  # the bounds were active


def test_a_fault_in_a_lower_level_keeps_the_higher_levels_rates(registered_backend: RegisterBackend) -> None:
    made: list[int] = []

    def factory() -> QPSolver:
        made.append(1)
        return make_solver("daqp") if len(made) % 2 else FaultyBackend({k: "raise" for k in range(100)})

    registered_backend("faulty-lower", factory)
    controller, robot = _panda_controller("faulty-lower", hierarchy=True)
    alone, _ = _panda_controller("daqp")
    alone.remove_task(alone.tasks[1])
    for hand in (controller.tasks[0], alone.tasks[0]):  # the hand's position alone: the posture
        hand.orientation_weight = 0.0  # below it has four directions, solved by its backend
    q = robot.q_neutral.copy()
    for _ in range(5):
        qd = controller.step(q, DT)
        assert "level 1 kept the rates of level 0" in controller.last.status
        np.testing.assert_allclose(qd, alone.step(q, DT), atol=1e-9)
        q = robot.integrate(q, qd, DT)


def test_a_failed_daqp_setup_is_reported_and_the_controller_recovers() -> None:
    # an indefinite cost (a weight written past its check) makes daqp's setup fail; the
    # weight is a rate task's, whose cost has no Levenberg–Marquardt damping (an error
    # task's damping μ·ℓ·‖W^½e‖ would be NaN, which the step names before any backend runs)
    robot = qpik.robots.panda()
    track = qpik.tasks.FrameTask(gain=10.0, lm_damping=0.0)
    T = robot.fk(robot.q_neutral)
    T[:3, 3] += [0.3, -0.2, 0.1]
    track.set_target(T)
    damping = qpik.tasks.DampingTask(1e-2)
    limits = [qc.JointPositionLimits(), qc.JointVelocityLimits()]
    controller = qpik.Controller(robot, [track, damping], limits, solver="daqp")
    q = robot.q_neutral.copy()
    qd = controller.step(q, DT)
    damping.parameters["weight"][...] = -50.0
    for _ in range(3):  # every attempt reports daqp's own verdict; nothing is left half set up
        with pytest.raises(qpik.SolverError, match="daqp reports"):
            controller.step(q, DT)
    damping.parameters["weight"][...] = 1e-2
    np.testing.assert_allclose(controller.step(q, DT), qd, atol=1e-9)


def test_a_backend_name_cannot_shadow_a_builtin() -> None:
    with pytest.raises(qpik.InvalidInputError, match="cannot register a backend named 'daqp'"):
        register_backend("daqp", lambda: make_solver("osqp"))
    with pytest.raises(qpik.InvalidInputError, match="unknown solver 'nope'"):
        make_solver("nope")


def test_an_unregistered_backend_is_unknown_again() -> None:
    register_backend("for-a-moment", lambda: make_solver("osqp"))
    assert make_solver("for-a-moment").name == "osqp"
    unregister_backend("for-a-moment")
    with pytest.raises(qpik.InvalidInputError, match="unknown solver 'for-a-moment'"):
        make_solver("for-a-moment")
    with pytest.raises(qpik.InvalidInputError, match="no backend 'for-a-moment' was registered"):
        unregister_backend("for-a-moment")
