"""qpik.MPC with qp_form="stage": the horizon's QP in its sparse stage form, solved by PIQP
(qpik.mpc.stage_form). It has the condensed QP's minimiser (DAQP's, linearised along the
same plan), keeps every limit on every stage (tests/test_mpc_hostile.py runs the
reproductions with it too), and a solve stopped at its iteration limit falls back."""

from __future__ import annotations

import pickle
import sys

import numpy as np
import pytest

import qpik
from qpik import constraints as qc
from qpik.mpc import FALLBACKS
from tests.test_mpc_hostile import DT, _excess, _panda_jumping, bench

pytest.importorskip("piqp")


def test_the_stage_form_has_the_condensed_qps_minimiser() -> None:
    """Both forms linearised along the same plan on the hostile run (every QP to its end):
    the same first input to PIQP's tolerance, on QPs with many bounds active."""
    condensed, aim = bench.jumping(time_budget=None)
    stage, aim_too = bench.jumping(time_budget=None, qp_form="stage")
    robot = condensed.robot
    q, differences, crowded = robot.q_neutral.copy(), [], 0
    for k in range(200):
        aim(k, q)
        aim_too(k, q)
        stage._inputs, stage._states = condensed._inputs.copy(), condensed._states.copy()
        stage._previous = condensed._previous.copy()
        qd = condensed.step(q)
        if condensed.last.qps > condensed.last.structured:  # a dense QP
            differences.append(float(np.max(np.abs(stage.step(q) - qd))))
            plan = condensed.plan.qd
            crowded += np.sum(np.isclose(np.abs(plan), robot.v_max)) > 10
        q = robot.integrate(q, qd, DT)
    assert len(differences) > 100 and crowded > 10, (len(differences), crowded)  # not vacuous
    assert max(differences) < 1e-6, max(differences)


def test_a_stage_form_solve_stopped_at_its_iteration_limit_falls_back_keeping_every_limit() -> None:
    """The time budget's iteration limit, fixed here: PIQP stops there, the step executes the
    per-step command and says so, and every plan and command keep every limit."""
    worst, fallbacks = np.full(3, -np.inf), 0
    for mpc, q, previous, _ in _panda_jumping(200, time_budget=None, qp_iteration_limit=8, qp_form="stage"):
        robot = mpc.robot
        worst = np.maximum(worst, _excess(mpc, q, previous, robot.v_max, robot.a_max))
        if mpc.last.fallback:
            fallbacks += 1
            assert mpc.last.fallback == FALLBACKS[1]
            assert "piqp" in mpc.last.status and FALLBACKS[1] in mpc.last.status, mpc.last.status
        assert mpc.last.iteration_limit in (0, 8)
    assert fallbacks > 10, fallbacks  # not vacuous: 8 iterations are too few for some QPs
    assert np.all(worst <= 1e-9), worst


def test_qp_form_is_checked_and_needs_piqp(monkeypatch: pytest.MonkeyPatch) -> None:
    robot = qpik.robots.planar_2link()
    tasks = [qpik.tasks.PostureTask(robot.q_neutral)]
    with pytest.raises(qpik.InvalidInputError, match="qp_form"):
        qpik.MPC(robot, tasks, [qc.JointVelocityLimits()], qp_form="dense")
    monkeypatch.setitem(sys.modules, "piqp", None)  # as if it were not installed
    with pytest.raises(qpik.InvalidInputError, match="piqp"):
        qpik.MPC(robot, tasks, [qc.JointVelocityLimits()], qp_form="stage")


def test_a_copy_keeps_the_stage_form() -> None:
    robot = qpik.robots.ur5e()
    track = qpik.tasks.FrameTask()
    target = robot.fk(robot.q_neutral)
    target[:3, 3] += [0.3, 0.0, 0.0]
    track.set_target(target)
    limits = [qc.JointVelocityLimits(0.5), qc.JointAccelerationLimits(2.0)]
    mpc = qpik.MPC(robot, [track], limits, horizon=5, structured=False, time_budget=None, qp_form="stage")
    q = robot.q_neutral.copy()
    for _ in range(5):
        q = robot.integrate(q, mpc.step(q), DT)
    copy = pickle.loads(pickle.dumps(mpc))
    np.testing.assert_allclose(copy.step(q), mpc.step(q), atol=1e-9)
    assert copy.last.qps == 1 and copy.last.structured == 0 and copy.last.status == "optimal"
