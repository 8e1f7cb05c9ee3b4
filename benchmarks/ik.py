"""IK on the TRAC-IK protocol (Beeson & Ames 2015): qpik's methods, and the Robotics
Toolbox's C++ solvers when installed (the ``bench`` extra), on the same arms and targets.

    python benchmarks/ik.py [--targets N] [--direct N]

For each arm: N random configurations within the joint limits, their tip poses as
targets, every solve from the mid-range seed with tolerance 1e-5 (m and rad) and a 5 ms
timeout; success = position and orientation errors within tolerance and q within the
limits (checked here, the same way for every solver). The Robotics Toolbox loads
qpik's own URDF of each arm (``robot.to_urdf()``), so the kinematics are the same; its
``ik_LM`` (Chan's damping) and ``ik_NR`` run with a residual tolerance of 1e-12
(½‖e‖², which puts each error below 1e-5 or near it) and up to 100 searches, and
their result is judged by the same test. The direct search runs on the first
``--direct`` targets only (it is slow).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections.abc import Callable

import numpy as np

import qpik
from qpik import spatial

TOL, TIMEOUT = 1e-5, 5e-3
Solver = Callable[[np.ndarray], tuple[np.ndarray, int]]  # target -> (q, iterations)


def _ok(robot: qpik.Robot, q: np.ndarray, T: np.ndarray) -> bool:
    if not (np.all(q >= robot.q_min - 1e-12) and np.all(q <= robot.q_max + 1e-12)):
        return False
    e = spatial.pose_error(robot.fk(q), T)
    return bool(np.linalg.norm(e[:3]) <= TOL and np.linalg.norm(e[3:]) <= TOL)


def _mid(robot: qpik.Robot) -> np.ndarray:
    finite = np.isfinite(robot.q_min) & np.isfinite(robot.q_max)
    return np.where(finite, 0.5 * (robot.q_min + robot.q_max), 0.0)


def qpik_solver(robot: qpik.Robot, method: str) -> Solver:
    mid = _mid(robot)
    seed = iter(range(10**9))

    def solve(T: np.ndarray) -> tuple[np.ndarray, int]:
        result = qpik.solve_ik(robot, T, q0=mid, method=method, tol=TOL, timeout=TIMEOUT, seed=next(seed))
        return result.q, result.iterations

    return solve


def rtb_solvers(robot: qpik.Robot) -> dict[str, Solver] | str:
    try:
        import roboticstoolbox as rtb
    except ImportError as exc:
        return f"not run: {exc}"
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, f"{robot.name}.urdf")
        with open(path, "w") as file:
            file.write(robot.to_urdf())
        arm = rtb.Robot.URDF(path)
    mid = _mid(robot)

    def make(name: str) -> Solver:
        ik = getattr(arm, name)

        def solve(T: np.ndarray) -> tuple[np.ndarray, int]:
            solution = ik(T, q0=mid, tol=1e-12, slimit=100, joint_limits=True)
            return np.asarray(solution.q, dtype=float), int(solution.iterations)

        return solve

    return {"RTB ik_LM (C++)": make("ik_LM"), "RTB ik_NR (C++)": make("ik_NR")}


def run(robot: qpik.Robot, solve: Solver, targets: np.ndarray) -> tuple[float, float, float, float]:
    solve(targets[0])  # builds or loads what the solver compiles
    times, iterations, successes = [], [], 0
    for T in targets:
        start = time.perf_counter()
        q, count = solve(T)
        times.append(time.perf_counter() - start)
        iterations.append(count)
        successes += _ok(robot, q, T)
    return (
        100.0 * successes / len(targets),
        1e3 * np.median(times),
        1e3 * np.mean(times),
        np.median(iterations),
    )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--targets", type=int, default=10_000)
    parser.add_argument("--direct", type=int, default=300)
    args = parser.parse_args()
    print(
        f"TRAC-IK protocol: {args.targets} random targets per arm, tol {TOL:g}, timeout {TIMEOUT * 1e3:g} ms"
    )
    head = f"| {'arm':7} | {'solver':18} | {'targets':>7} | {'success %':>9} | {'median ms':>9} | "
    print(head + f"{'mean ms':>8} | {'median it':>9} |")
    print(f"|{'-' * 9}|{'-' * 20}|{'-' * 9}|{'-' * 11}|{'-' * 11}|{'-' * 10}|{'-' * 11}|")
    for name in ("ur5e", "panda", "iiwa14"):
        robot = qpik.robots.BUILTIN[name]()
        rng = np.random.default_rng(0)
        targets = np.array([robot.fk(rng.uniform(robot.q_min, robot.q_max)) for _ in range(args.targets)])
        rows: list[tuple[str, Solver, np.ndarray]] = [
            (f"qpik {m}", qpik_solver(robot, m), targets) for m in ("dls", "newton", "qp")
        ]
        rows.append(("qpik direct", qpik_solver(robot, "direct"), targets[: args.direct]))
        others = rtb_solvers(robot)
        if isinstance(others, str):
            print(f"| {name:7} | {'Robotics Toolbox':18} | {others}")
        else:
            rows += [(label, solver, targets) for label, solver in others.items()]
        medians = {}
        for label, solver, chosen in rows:
            success, median, mean, its = run(robot, solver, chosen)
            medians[label] = median
            cells = f"{len(chosen):7} | {success:9.2f} | {median:9.4f} | {mean:8.4f} | {its:9.0f}"
            print(f"| {name:7} | {label:18} | {cells} |")
        if "RTB ik_LM (C++)" in medians:
            ratio = medians["RTB ik_LM (C++)"] / medians["qpik dls"]
            print(f"  {name}: RTB ik_LM / qpik dls median time: {ratio:.2f}×")


if __name__ == "__main__":
    main()
