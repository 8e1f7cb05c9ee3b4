"""Milliseconds per MPC step: qpik's rti, sqp and nlp against the same horizon written
directly with ``casadi.Opti`` + ipopt and for fatrop.

    python benchmarks/mpc.py [--steps N] [--hostile-steps N] [--hostile-solvers daqp ...] [--no-circle]
                             [--stage-form]

Scenario: the UR5e's tool follows a moving circle (radius 0.1 m, 2 rad/s in a vertical
plane; full pose, position weight 1, orientation weight 0.25, damping 1e-4) with joint
position, velocity and acceleration limits (5 rad/s²), dt = 10 ms, the circle
previewed over the horizon. Every row runs the same problem; rows run one after the
other on one machine (medians and p90 of the wall time of a step, and the largest
tool position error after the first 0.5 s). ``Opti`` is what a user writes without
qpik: states and inputs as variables, the dynamics as equality constraints, warm-started
from the last solution, ipopt with its default tolerance (qpik's nlp asks for 1e-12).

The hostile table (issue 20's run 1, :func:`jumping`) gives each row's wall and CPU step
times, fallbacks and limit excess; ``--stage-form`` adds the sparse stage form solved by
PIQP (``qp_form="stage"``) beside the condensed DAQP path. A loaded machine stretches the
wall times (the CPU columns are the step's own thread's time); compare rows of one run.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

import qpik
from qpik import constraints as qc
from qpik import spatial
from qpik.mpc.budget import TIME_MARGIN

DT, A_MAX = 0.01, 5.0
POSITION, ORIENTATION, DAMPING = 1.0, 0.25, 1e-4


def circle(T0: np.ndarray) -> Callable[[float], np.ndarray]:
    def pose(t: float) -> np.ndarray:
        T = T0.copy()
        T[:3, 3] += 0.1 * np.array([0.0, np.sin(2 * t), np.cos(2 * t) - 1.0])
        return T

    return pose


def _limits() -> list[qc.Constraint]:
    return [qc.JointPositionLimits(), qc.JointVelocityLimits(), qc.JointAccelerationLimits(A_MAX)]


def poses(robot: qpik.Robot, count: int) -> np.ndarray:
    """The circle's poses at t = 0, dt, 2 dt, …: (count, 4, 4)."""
    pose = circle(robot.fk(robot.q_neutral))
    return np.array([pose(k * DT) for k in range(count)])


def qpik_stepper(
    robot: qpik.Robot, horizon: int, method: str, path: np.ndarray, structured: bool = True
) -> Callable[[np.ndarray], np.ndarray]:
    track = qpik.tasks.FrameTask(position_weight=POSITION, orientation_weight=ORIENTATION)
    track.set_target(path[0])
    mpc = qpik.MPC(
        robot,
        [track, qpik.tasks.DampingTask(DAMPING)],
        _limits(),
        horizon=horizon,
        dt=DT,
        method=method,  # type: ignore[arg-type]
        structured=structured,
    )
    k = 0

    def step(q: np.ndarray) -> np.ndarray:
        nonlocal k
        mpc.set_reference(track, path[k + 1 : k + 1 + horizon])
        k += 1
        return mpc.step(q)

    return step


def opti_stepper(robot: qpik.Robot, horizon: int, path: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """The same horizon as a user writes it with Opti (multiple shooting: states and inputs
    as variables, the dynamics as equality constraints), warm-started from the last
    solution, ipopt with its default tolerance."""
    n, N = robot.n, horizon
    chain = robot.symbolic
    fk = ca.Function("fk", [chain.q], [chain.pose(robot.tip)])
    opti = ca.Opti()
    Q, U = opti.variable(n, N + 1), opti.variable(n, N)
    q0, previous = opti.parameter(n), opti.parameter(n)
    targets = [opti.parameter(4, 4) for _ in range(N)]
    cost = 0
    for k in range(N):
        T = fk(Q[:, k + 1])
        e_p = targets[k][:3, 3] - T[:3, 3]
        e_R = spatial.so3_log(targets[k][:3, :3] @ T[:3, :3].T)
        cost += 0.5 * (POSITION * ca.sumsqr(e_p) + ORIENTATION * ca.sumsqr(e_R)) / DT**2
        cost += 0.5 * (DAMPING + 1e-9) * ca.sumsqr(U[:, k])
        opti.subject_to(Q[:, k + 1] == Q[:, k] + DT * U[:, k])
        opti.subject_to(opti.bounded(robot.q_min, Q[:, k + 1], robot.q_max))
        opti.subject_to(opti.bounded(-robot.v_max, U[:, k], robot.v_max))
        before = previous if k == 0 else U[:, k - 1]
        opti.subject_to(opti.bounded(-A_MAX * DT, U[:, k] - before, A_MAX * DT))
    opti.subject_to(Q[:, 0] == q0)
    opti.minimize(cost)
    opti.solver("ipopt", {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"})
    state: dict[str, object] = {"k": 0, "u": np.zeros(n), "Q": None, "U": None}

    def step(q: np.ndarray) -> np.ndarray:
        k0 = int(state["k"])  # type: ignore[call-overload]
        opti.set_value(q0, q)
        opti.set_value(previous, state["u"])
        for k in range(N):
            opti.set_value(targets[k], path[k0 + k + 1])
        if state["U"] is not None:
            opti.set_initial(Q, state["Q"])
            opti.set_initial(U, state["U"])
        solution = opti.solve()
        state["Q"], state["U"] = solution.value(Q), solution.value(U)
        u = np.array(state["U"]).reshape(n, N)[:, 0]
        state["k"], state["u"] = k0 + 1, u
        return u

    return step


def fatrop_stepper(robot: qpik.Robot, horizon: int, path: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """The same horizon for fatrop (nlpsol, structure given): per stage the state
    (q_k, the previous input) and the input u_k in stage order, the gap
    x_{k+1} - F(x_k, u_k) and the rate change as each stage's constraints, positions and
    rates as bounds; warm-started from the last solution."""
    n, N = robot.n, horizon
    chain = robot.symbolic
    fk = ca.Function("fk", [chain.q], [chain.pose(robot.tip)])
    xs = [ca.SX.sym(f"x{k}", 2 * n) for k in range(N + 1)]
    us = [ca.SX.sym(f"u{k}", n) for k in range(N)]
    targets = ca.SX.sym("targets", 16, N)
    variables, rows, cost = [], [], 0
    for k in range(N + 1):
        variables += [xs[k], us[k]] if k < N else [xs[k]]
    for k in range(N):
        x, u = xs[k], us[k]
        rows += [xs[k + 1] - ca.vertcat(x[:n] + DT * u, u), u - x[n:]]
        T, T_d = fk(xs[k + 1][:n]), ca.reshape(targets[:, k], 4, 4).T
        e_p, e_R = T_d[:3, 3] - T[:3, 3], spatial.so3_log(T_d[:3, :3] @ T[:3, :3].T)
        cost += 0.5 * (POSITION * ca.sumsqr(e_p) + ORIENTATION * ca.sumsqr(e_R)) / DT**2
        cost += 0.5 * (DAMPING + 1e-9) * ca.sumsqr(u)
    problem = {"x": ca.vertcat(*variables), "p": ca.vec(targets), "f": cost, "g": ca.vertcat(*rows)}
    structure = {"N": N, "nx": [2 * n] * (N + 1), "nu": [n] * N + [0], "ng": [n] * N + [0]}
    options = {"structure_detection": "manual", "fatrop": {"print_level": 0}, "print_time": False}
    solver = ca.nlpsol("horizon", "fatrop", problem, options | structure)
    size = problem["x"].numel()
    lbx, ubx = np.full(size, -np.inf), np.full(size, np.inf)
    for k in range(N + 1):
        at = k * 3 * n
        if k > 0:
            lbx[at : at + n], ubx[at : at + n] = robot.q_min, robot.q_max
        if k < N:
            lbx[at + 2 * n : at + 3 * n], ubx[at + 2 * n : at + 3 * n] = -robot.v_max, robot.v_max
    change = np.r_[np.zeros(2 * n), np.full(n, A_MAX * DT)]
    lbg, ubg = np.tile(-change, N), np.tile(change, N)
    state = {"k": 0, "u": np.zeros(n), "x": np.zeros(size)}

    def step(q: np.ndarray) -> np.ndarray:
        k0 = int(state["k"])  # type: ignore[call-overload]
        lbx[: 2 * n] = ubx[: 2 * n] = np.r_[q, state["u"]]
        p = np.stack([path[k0 + 1 + i].reshape(-1) for i in range(N)], axis=1).reshape(-1, order="F")
        solution = np.array(solver(x0=state["x"], p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)["x"]).ravel()
        u = solution[2 * n : 3 * n]
        state["k"], state["u"], state["x"] = k0 + 1, u, solution
        return u

    return step


def run(
    robot: qpik.Robot, step: Callable[[np.ndarray], np.ndarray], path: np.ndarray, steps: int
) -> tuple[float, float, float]:
    q = robot.q_neutral.copy()
    times, errors = [], []
    for k in range(steps):
        start = time.perf_counter()
        qd = step(q)
        times.append(time.perf_counter() - start)
        q = robot.integrate(q, qd, DT)
        errors.append(np.linalg.norm(robot.fk(q)[:3, 3] - path[k + 1, :3, 3]))
    skip = min(50, steps // 2)
    return 1e3 * np.median(times[skip:]), 1e3 * np.percentile(times[skip:], 90), 1e3 * max(errors[skip:])


@dataclass
class Hostile:
    """One hostile run: step times (ms), the worst relative excess of an acceleration limit
    over every stage of every plan and every command, the steps that fell back and that ran
    past their budget plus qpik.mpc.budget.TIME_MARGIN, the dense QPs' iterations per step
    and the tool's mean distance to its target (m)."""

    times: np.ndarray
    cpu: np.ndarray  # ms, the step's own CPU time (its wall time less the machine's other work)
    excess: float
    fallbacks: int
    late: int
    iterations: float
    error: float


def jumping(**options: object) -> tuple[qpik.MPC, Callable[[int, np.ndarray], np.ndarray]]:
    """Issue 20's run 1 on the Panda (N = 20, dt = 10 ms, position, velocity and acceleration
    limits): the MPC (``options`` go to it) and ``aim(k, q)``, which sets step k's target and
    returns it: a new one every 100 steps, half the pose of a random in-limit q, half the
    current pose moved by normal(0, 1.5 m) per axis (seed 11), every other one previewed
    from the current pose to the goal."""
    robot = qpik.robots.panda()
    track = qpik.tasks.FrameTask("tool", position_weight=1, orientation_weight=0.5)
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-3)
    limits = [qc.JointPositionLimits(), qc.JointVelocityLimits(), qc.JointAccelerationLimits()]
    mpc = qpik.MPC(robot, [track, posture], limits, horizon=20, dt=DT, **options)  # type: ignore[arg-type]
    rng = np.random.default_rng(11)
    target = robot.fk(robot.q_neutral)

    def aim(k: int, q: np.ndarray) -> np.ndarray:
        nonlocal target
        if k % 100:
            return target
        if rng.random() < 0.5:
            target = robot.fk(rng.uniform(robot.q_min, robot.q_max))
        else:
            target = robot.fk(q)
            target[:3, 3] += rng.normal(0, 1.5, 3)
        track.set_target(target)
        if k // 100 % 2:
            start, poses = robot.fk(q), []
            for i in range(1, 21):
                pose = target.copy()
                pose[:3, 3] = start[:3, 3] + (target[:3, 3] - start[:3, 3]) * i / 20
                poses.append(pose)
            mpc.set_reference(track, poses)
        else:
            mpc.clear_reference(track)
        return target

    return mpc, aim


def hostile(steps: int = 1000, solver: str = "daqp", **options: object) -> Hostile:
    """:func:`jumping`'s run with ``solver``, timed: ``options`` go to the MPC."""
    mpc, aim = jumping(solver=solver, **options)
    robot = mpc.robot
    budget = math.inf if mpc.time_budget is None else mpc.time_budget + TIME_MARGIN
    q, previous, times, cpu, worst = robot.q_neutral.copy(), np.zeros(robot.n), [], [], -np.inf
    fallbacks = late = iterations = 0
    error = 0.0
    for k in range(steps):
        T = aim(k, q)
        begin, begin_cpu = time.perf_counter(), time.thread_time()
        qd = mpc.step(q)
        took = time.perf_counter() - begin
        times.append(took)
        cpu.append(time.thread_time() - begin_cpu)
        change = np.abs(np.diff(np.vstack([previous, mpc.plan.qd]), axis=0)) / DT
        worst = max(worst, float(np.max((change - robot.a_max) / robot.a_max)))
        fallbacks += bool(mpc.last.fallback)
        late += took > budget
        iterations += mpc.last.iterations
        previous, q = qd, robot.integrate(q, qd, DT)
        error += float(np.linalg.norm(robot.fk(q)[:3, 3] - T[:3, 3]))
    return Hostile(
        1e3 * np.array(times), 1e3 * np.array(cpu), worst, fallbacks, late, iterations / steps, error / steps
    )


def circle_table(steps: int) -> None:
    """The moving circle: every row, its build, median and p90 step time, worst error."""
    robot = qpik.robots.ur5e()
    path = poses(robot, steps + 42)
    rows: list[tuple[str, Callable[[], Callable[[np.ndarray], np.ndarray]]]] = [
        ("qpik rti, N=20", lambda: qpik_stepper(robot, 20, "rti", path)),
        ("qpik rti, N=20, dense QP", lambda: qpik_stepper(robot, 20, "rti", path, structured=False)),
        ("qpik sqp, N=20", lambda: qpik_stepper(robot, 20, "sqp", path)),
        ("qpik nlp (ipopt), N=20", lambda: qpik_stepper(robot, 20, "nlp", path)),
        ("Opti + ipopt, N=20", lambda: opti_stepper(robot, 20, path)),
        ("nlpsol + fatrop, N=20", lambda: fatrop_stepper(robot, 20, path)),
        ("qpik rti, N=10", lambda: qpik_stepper(robot, 10, "rti", path)),
        ("qpik rti, N=40", lambda: qpik_stepper(robot, 40, "rti", path)),
        ("qpik rti, N=40, dense QP", lambda: qpik_stepper(robot, 40, "rti", path, structured=False)),
    ]
    print(f"UR5e, moving circle, dt {DT * 1e3:.0f} ms, {steps} steps per row")
    print(
        f"| {'row':26} | {'build (s)':>9} | {'median (ms)':>11} | {'p90 (ms)':>9} | {'max error (mm)':>14} |"
    )
    print(f"|{'-' * 28}|{'-' * 11}|{'-' * 13}|{'-' * 11}|{'-' * 16}|")
    results = {}
    for name, make in rows:
        start = time.perf_counter()
        try:
            step = make()
            build = time.perf_counter() - start
            median, p90, error = run(robot, step, path, steps)
        except RuntimeError as exc:  # a CasADi plugin that cannot solve this problem
            print(f"| {name:26} | not run: {str(exc).splitlines()[0][:80]}")
            continue
        results[name] = median
        print(f"| {name:26} | {build:9.2f} | {median:11.3f} | {p90:9.3f} | {error:14.4f} |")
    rti = results["qpik rti, N=20"]
    for other in ("Opti + ipopt, N=20", "nlpsol + fatrop, N=20", "qpik rti, N=20, dense QP"):
        if other in results:
            print(f"{other} / qpik rti, N=20: {results[other] / rti:.1f}×")


def hostile_table(steps: int, solvers: list[str], stage_form: bool) -> None:
    """The hostile run's rows: without a budget, each backend at the default budget, DAQP at
    1.5 ms and with cold QPs, and (``stage_form``) the sparse stage form solved by PIQP
    (``qp_form="stage"``) without a budget and at the default one."""
    budget = f"{DT / 2 * 1e3:g} ms"
    print(
        f"\nHostile (issue 20, run 1): Panda, N=20, {steps} steps, jumping and previewed "
        f"targets; late: steps past their budget + {TIME_MARGIN * 1e3:g} ms (wall time); CPU: the step's own"
    )
    header = ["median ms", "p99 ms", "max ms", "CPU median ms", "CPU p99 ms", "CPU max ms"]
    header += ["fallbacks", "late", "QP iter/step", "error m", "a excess"]
    print("| row | " + " | ".join(header) + " |")
    print("|---|" + "---|" * len(header))
    variants: list[tuple[str, str, dict[str, object]]] = [("daqp, no budget", "daqp", {"time_budget": None})]
    if stage_form:
        variants += [("piqp stage form, no budget", "daqp", {"time_budget": None, "qp_form": "stage"})]
        variants += [(f"piqp stage form, budget {budget}", "daqp", {"qp_form": "stage"})]
    variants += [(f"{solver}, budget {budget}", solver, {}) for solver in solvers]
    variants += [("daqp, budget 1.5 ms", "daqp", {"time_budget": 1.5e-3})]
    variants += [("daqp, no budget, cold QPs", "daqp", {"time_budget": None, "warm_start": False})]
    for name, solver, options in variants:
        r = hostile(steps, solver, **options)  # type: ignore[arg-type]
        t, cpu = r.times, r.cpu
        cells = [
            np.median(t),
            np.percentile(t, 99),
            t.max(),
            np.median(cpu),
            np.percentile(cpu, 99),
            cpu.max(),
        ]
        print(
            f"| {name} | "
            + " | ".join(f"{x:.3f}" for x in cells)
            + f" | {r.fallbacks} | {r.late} | {r.iterations:.1f} | {r.error:.4f} | {max(r.excess, 0.0):.1e} |"
        )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--hostile-steps", type=int, default=1000)
    parser.add_argument(
        "--hostile-solvers",
        nargs="+",
        default=["daqp"],
        help="backends of the hostile row (daqp qpoases proxsuite)",
    )
    parser.add_argument("--no-circle", action="store_true", help="the hostile rows alone")
    parser.add_argument(
        "--stage-form",
        action="store_true",
        help="a hostile row with PIQP on the sparse stage form (needs piqp)",
    )
    args = parser.parse_args()
    if not args.no_circle:
        circle_table(args.steps)
    hostile_table(args.hostile_steps, args.hostile_solvers, args.stage_form)


if __name__ == "__main__":
    main()
