"""qpik.MPC under hostile targets: the reproductions of issue 20 (accelerations broken at the
first stage, near a position limit, plans through obstacles), a custom constraint honoured on
every stage, and a short MPC soak (benchmarks/soak.py --mpc). Limits are judged on every stage
of every plan and on every executed command, collision distances by coal (tests/referee.py)."""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Iterator
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import qpik
from qpik import constraints as qc
from qpik.mpc.least_distance import LeastDistanceQP
from tests.referee import coal, least_allowed, pair_distances

DT = 0.01
_NEEDS_PIQP = pytest.mark.skipif(importlib.util.find_spec("piqp") is None, reason="the stage form needs piqp")
_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "soak.py"
_SPEC = importlib.util.spec_from_file_location("qpik_soak_mpc", _PATH)
assert _SPEC is not None and _SPEC.loader is not None
soak = importlib.util.module_from_spec(_SPEC)
sys.modules["qpik_soak_mpc"] = soak
_SPEC.loader.exec_module(soak)
_BENCH = importlib.util.spec_from_file_location("qpik_bench_mpc", _PATH.with_name("mpc.py"))
assert _BENCH is not None and _BENCH.loader is not None
bench = importlib.util.module_from_spec(_BENCH)
sys.modules["qpik_bench_mpc"] = bench
_BENCH.loader.exec_module(bench)


def _excess(mpc: qpik.MPC, q: np.ndarray, previous: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """The worst relative excess (positions, rates, rate changes) of the last plan."""
    robot, plan = mpc.robot, mpc.plan
    lo, hi = np.minimum(robot.q_min, q), np.maximum(robot.q_max, q)
    position = np.max(np.maximum(plan.q - hi, lo - plan.q) / np.maximum(1.0, np.abs(hi)))
    rate = np.max((np.abs(plan.qd) - v) / np.maximum(1.0, v))
    change = np.abs(np.diff(np.vstack([previous, plan.qd]), axis=0)) / DT
    return np.array([position, rate, np.max((change - a) / np.maximum(1.0, a))])


def _panda_jumping(
    steps: int, **options: object
) -> Iterator[tuple[qpik.MPC, np.ndarray, np.ndarray, np.ndarray]]:
    """Reproduction 1's run (``benchmarks/mpc.py``'s ``jumping``), step by step: (mpc, q,
    previous command, command); ``options`` go to the MPC."""
    mpc, aim = bench.jumping(**options)
    robot = mpc.robot
    q, previous = robot.q_neutral.copy(), np.zeros(robot.n)
    for k in range(steps):
        aim(k, q)
        qd = mpc.step(q)
        yield mpc, q, previous, qd
        previous, q = qd, robot.integrate(q, qd, DT)


@pytest.mark.parametrize("form", ["condensed", pytest.param("stage", marks=_NEEDS_PIQP)])
def test_panda_jumping_targets_keep_every_limit_on_every_stage(form: str) -> None:
    """Reproduction 1: no limit excess on any stage of any plan (every QP to its end: the
    fallback's own test is below), with either form of the constrained QP."""
    worst, dense, steepest = np.full(3, -np.inf), 0, 0.0
    for mpc, q, previous, qd in _panda_jumping(600, time_budget=None, qp_form=form):
        robot = mpc.robot
        worst = np.maximum(worst, _excess(mpc, q, previous, robot.v_max, robot.a_max))
        dense += mpc.last.qps - mpc.last.structured
        steepest = max(steepest, float(np.max(np.abs(qd - previous) / DT / robot.a_max)))
    assert np.all(worst <= 1e-9), worst
    assert steepest > 1.0 - 1e-9 and dense > 100  # not vacuous: braking at the limit, the dense QP ran


def test_a_qp_stopped_by_its_iteration_limit_falls_back_keeping_every_limit() -> None:
    """The time budget's iteration limit, fixed here (the machine's speed is not tested):
    no dense QP runs past it, a stopped one gives the per-step command, and the command and
    every plan keep every limit."""
    limit = 50
    worst, fallbacks, capped = np.full(3, -np.inf), 0, 0
    for mpc, q, previous, _ in _panda_jumping(300, time_budget=None, qp_iteration_limit=limit):
        last, robot = mpc.last, mpc.robot
        attempts = last.qps - last.structured + bool(last.fallback)
        assert last.iterations <= limit * attempts, (last.iterations, attempts)
        if attempts > last.qps - last.structured:
            assert last.iteration_limit == limit
        worst = np.maximum(worst, _excess(mpc, q, previous, robot.v_max, robot.a_max))
        fallbacks += last.fallback == qpik.mpc.FALLBACKS[1]
        capped += last.iterations == limit
        assert not last.fallback or "executed at the time budget" in last.status
    assert np.all(worst <= 1e-9), worst
    assert 10 < fallbacks < 290 and capped >= fallbacks  # not vacuous: QPs were stopped, and not all


def test_warm_started_qps_take_fewer_iterations_than_cold_ones() -> None:
    """DAQP's working set carried from step to step against an empty one at every QP, on the
    same hostile run (counts of iterations, not times)."""
    counts = {}
    for warm in (True, False):
        runs = _panda_jumping(200, time_budget=None, warm_start=warm)
        counts[warm] = sum(mpc.last.iterations for mpc, *_ in runs)
    assert counts[True] < 0.6 * counts[False], counts


def test_the_least_distance_form_is_the_condensed_qp() -> None:
    """The problem handed to DAQP (y = Lᵀ U, rows that cannot bind left out) has the
    condensed QP's minimiser, on QPs of the hostile run with limits active on many stages."""
    checked = 0
    for mpc, *_ in _panda_jumping(150, time_budget=None):
        if mpc.last.qps == mpc.last.structured or mpc.time % 0.25 > DT / 2:  # a dense QP, now and then
            continue
        qp = mpc.condensed.qp
        form = LeastDistanceQP.of(mpc.condensed, mpc.rows.first)
        if form is None:
            pytest.skip("no C compiler")
        count = form.write()
        n, rows = qp.g.size, qp.l.size
        assert count < n + rows  # not vacuous: rows were left out
        np.testing.assert_allclose(form.T.T @ qp.H @ form.T, np.eye(n), atol=1e-9)
        U = qpik.solvers.make_solver("daqp").solve(qp)
        solver = qpik.solvers.make_solver("daqp")
        assert solver.use_rows(count)
        V = form.inputs(solver.solve(form.qp))
        np.testing.assert_allclose(V, U, atol=1e-7)
        values = qp.C @ V  # the rows left out hold too
        assert np.all(values >= qp.l - 1e-7) and np.all(values <= qp.u + 1e-7)
        checked += np.sum(np.isclose(U, qp.ub) | np.isclose(U, qp.lb)) > 10  # bounds active
    assert checked >= 3


def test_ur5e_braking_before_a_position_limit_keeps_its_acceleration_limit() -> None:
    """Reproduction 2: the wrist driven towards q_min + 1 rad at 1 rad/s, 4 rad/s²."""
    robot = qpik.robots.ur5e()
    q = robot.q_neutral.copy()
    q[5] = robot.q_min[5] + 1.0
    posture = qpik.tasks.PostureTask(np.r_[q[:5], -7.0], weight=1)
    v, a = np.full(6, 1.0), np.full(6, 4.0)
    limits = [qc.JointPositionLimits(), qc.JointVelocityLimits(1.0), qc.JointAccelerationLimits(4.0)]
    mpc = qpik.MPC(robot, [posture], limits, time_budget=None)  # the same answer on any machine
    previous, worst, relaxed = np.zeros(6), np.full(3, -np.inf), 0
    for _ in range(300):
        qd = mpc.step(q)
        worst = np.maximum(worst, _excess(mpc, q, previous, v, a))
        relaxed += mpc.last.relaxed
        previous, q = qd, robot.integrate(q, qd, DT)
    assert np.all(worst <= 1e-9), worst
    assert relaxed == 0
    assert q[5] - robot.q_min[5] < 1e-3 and abs(qd[5]) < 1e-6  # not vacuous: it stopped at the limit


@pytest.mark.skipif(coal is None, reason="needs coal, the referee")
@pytest.mark.parametrize(
    "method, options",
    [
        ("rti", {}),
        ("sqp", {}),
        ("rti", {"time_budget": None, "qp_iteration_limit": 4}),
        pytest.param("rti", {"time_budget": None, "qp_form": "stage"}, marks=_NEEDS_PIQP),
    ],
    ids=["rti", "sqp", "rti-falling-back", "rti-stage-form"],
)
def test_ur5e_under_a_box_keeps_clear_of_it_and_of_itself(method: str, options: dict) -> None:
    """Reproduction 3: the tool sent under a box, self-collision on; the executed distances
    hold min_distance - 0.1 mm by coal's judgement, also when QPs stopped by their
    iteration limit leave the steps to the per-step command."""
    robot = qpik.robots.ur5e()
    box = qpik.collision.Obstacle(
        qpik.collision.Box([0.1, 0.3, 0.2]), pose=qpik.spatial.translation(np.array([0.45, 0.0, 0.35]))
    )
    avoid = qc.CollisionAvoidance([box], min_distance=0.01)
    track = qpik.tasks.FrameTask(orientation_weight=0)
    T = robot.fk(robot.q_neutral)
    T[:3, 3] = [0.45, 0.0, 0.1]
    track.set_target(T)
    limits = [qc.JointVelocityLimits(1.0), qc.JointAccelerationLimits(4.0), avoid]
    tasks = [track, qpik.tasks.DampingTask(1e-4)]
    mpc = qpik.MPC(robot, tasks, limits, horizon=20, method=method, **options)  # type: ignore[arg-type]
    pairs = avoid.pairs(robot)
    allowed = least_allowed(pairs, avoid.min_distance)
    q, closest, near, fallbacks = robot.q_neutral.copy(), np.inf, 0, 0
    for _ in range(250):
        q = robot.integrate(q, mpc.step(q), DT)
        fallbacks += bool(mpc.last.fallback)
        margin = pair_distances(robot, pairs, q) - allowed
        closest = min(closest, float(margin.min()))
        near += float(margin.min()) < 0.02
    assert closest >= -1e-4, closest
    assert near > 10  # not vacuous: the arm pressed on a limit distance
    assert fallbacks > 10 or "qp_iteration_limit" not in options  # and the fallback ran


class TablePlane(qc.Constraint):
    r"""A custom constraint: the tool stays above the plane z = h, as a velocity damper on
    the tool's height, :math:`\dot z \ge -\gamma (z - h)`, γ = 10/s (a symbolic row)."""

    def __init__(self, height: float) -> None:
        super().__init__()
        self.parameter("height", height)

    def build(self, ctx: qpik.context.BuildContext) -> qc.ConstraintRows:
        z = ctx.chain.pose(ctx.robot.tip)[2, 3]
        row = ca.jacobian(z, ctx.q)
        return qc.ConstraintRows(C=row, l=-10.0 * (z - ctx.params["height"]), u=ca.inf)


def test_a_custom_constraint_that_works_in_a_controller_holds_on_every_stage() -> None:
    robot = qpik.robots.ur5e()
    start = robot.fk(robot.q_neutral)
    height = start[2, 3] - 0.05
    track = qpik.tasks.FrameTask(orientation_weight=0.1)
    low = start.copy()
    low[2, 3] -= 0.3  # the target lies under the plane
    track.set_target(low)
    tasks = [track, qpik.tasks.DampingTask(1e-4)]
    plane = TablePlane(height)
    limits = [qc.JointPositionLimits(), qc.JointVelocityLimits(1.0)]
    controller = qpik.Controller(robot, tasks, [*limits, plane])
    q = robot.q_neutral.copy()
    for _ in range(100):
        q = robot.integrate(q, controller.step(q, DT), DT)
    assert robot.fk(q)[2, 3] >= height - 1e-4  # it works in a Controller
    mpc = qpik.MPC(robot, tasks, [*limits, plane], horizon=10)
    q, lowest_plan, lowest = robot.q_neutral.copy(), np.inf, np.inf
    for _ in range(150):
        q = robot.integrate(q, mpc.step(q), DT)
        lowest = min(lowest, robot.fk(q)[2, 3])
        lowest_plan = min(lowest_plan, min(robot.fk(x)[2, 3] for x in mpc.plan.q[1:]))
    assert lowest >= height - 5e-4, lowest - height  # the row's own first-order error at full speed
    assert lowest_plan >= height - 2e-3, lowest_plan - height  # the plan's own states, linearised
    assert lowest <= height + 2e-3  # not vacuous: the tool pressed on the plane


@pytest.fixture(scope="module")
def mpc_reports() -> list:
    """The short soak without a time budget, so that it repeats on any machine (what the
    budget's fallbacks do is counted, not timed, by the tests above)."""
    combos = [
        (name, method, collision)
        for name in ("ur5e", "panda", "planar_2link")
        for method in ("rti", "sqp")
        for collision in (False, True)
    ]
    return [soak.mpc_soak(*combo, steps=150, seed=2, time_budget=None) for combo in combos]


def test_short_mpc_soak_no_exception_and_no_limit_excess(mpc_reports: list) -> None:
    for r in mpc_reports:
        assert r.steps == 150 and not r.exceptions, r
        assert np.all(r.plan <= 1e-9) and np.all(r.executed <= 1e-9), r
        if r.collision and coal is not None:
            assert r.closest >= -1e-4, r
    assert any(r.executed[2] > -1e-9 for r in mpc_reports)  # not vacuous: an acceleration limit bound


@pytest.mark.skipif(coal is None, reason="the referee is coal")
def test_collision_soak_softened_rows_keep_the_margin() -> None:
    """A pair caught closing faster than it can brake is softened, not planned into: each
    stage's collision rows read the input before it (the last command at the first stage),
    so a hard floor asks for half a braking step from there, and a softened step cuts the
    demands first to what the inputs admit. With the floors read after each stage's own
    planned input, the Panda's collision soak went 7.4, 14.3 and 25.1 mm inside the margin
    at seeds 0, 2 and 3, softened step after step. No time budget: a fallback at the budget
    would make the run depend on the machine's speed."""
    runs = [("panda", 0), ("panda", 2), ("panda", 3), ("ur5e", 0), ("ur5e", 1)]
    reports = [
        soak.mpc_soak(name, "rti", True, steps=150, seed=seed, time_budget=None) for name, seed in runs
    ]
    for r in reports:
        assert r.steps == 150 and not r.exceptions and not r.fallback, r
        assert r.closest >= -1e-4, r
    assert sum(r.softened for r in reports[:3]) > 0  # not vacuous: demands were cut
    assert min(r.closest for r in reports) <= 1e-3  # and the margin was reached
