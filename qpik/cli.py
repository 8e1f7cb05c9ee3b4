"""The ``qpik`` command: ``qpik demo`` runs the main demo; ``qpik info ROBOT`` reports on an arm."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

import qpik


def _robot(name: str) -> qpik.Robot:
    if name.startswith("planar_chain"):
        _, _, n = name.partition(":")
        return qpik.robots.planar_chain(int(n or 5))
    try:
        return qpik.robots.BUILTIN[name]()
    except KeyError:
        known = ", ".join([*qpik.robots.BUILTIN, "planar_chain[:N]"])
        raise SystemExit(f"qpik: unknown robot {name!r}; built-in robots: {known}") from None


def report(robot: qpik.Robot, q: np.ndarray | None = None, table: bool = True) -> str:
    """A plain-text report: DH table, limits, the tip pose at ``q`` (default neutral),
    manipulability and the directions the arm cannot move in."""
    q = robot.q_neutral if q is None else q
    lines = [f"{robot.name}: {robot.n} joints, frames {', '.join(robot.frame_names)}"]
    if table and robot.dh is not None:
        lines += [
            f"{robot.convention} DH table (m, deg) and limits (deg, deg/s):",
            f"  {'joint':<8}{'a':>9}{'alpha':>8}{'d':>9}{'theta':>8}  {'q_min':>7}{'q_max':>7}{'v_max':>7}",
        ]
        for joint, row in zip(robot.joints, robot.dh, strict=True):
            lines.append(
                f"  {joint.name:<8}{row.a:>9.4f}{math.degrees(row.alpha):>8.1f}{row.d:>9.4f}"
                f"{math.degrees(row.theta):>8.1f}  {math.degrees(row.q_min):>7.1f}"
                f"{math.degrees(row.q_max):>7.1f}{math.degrees(row.v_max):>7.1f}"
            )
    T, J = robot.fk_jacobian(q)
    rpy = np.degrees(qpik.spatial.matrix_to_rpy(T[:3, :3]))
    lines += [
        f"at q = {np.array2string(q, precision=3)} rad:",
        f"  {robot.tip} position {np.array2string(T[:3, 3], precision=4)} m, "
        f"rpy {np.array2string(rpy, precision=1)} deg",
    ]
    for kind in ("yoshikawa", "inverse_condition", "min_singular_value"):
        lines.append(f"  manipulability ({kind}): {qpik.manipulability(J, kind):.4g}")
    directions = qpik.singular_directions(J, tol=1e-6)
    if directions.shape[1] == 0:
        lines.append("  no singular direction: the tip can move along every twist direction")
    for k in range(directions.shape[1]):
        lines.append(f"  cannot move along [v; w] = {np.array2string(directions[:, k], precision=3)}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="qpik", description="qpik: constrained-QP motion control")
    commands = parser.add_subparsers(dest="command", required=True)
    info = commands.add_parser("info", help="report on a built-in robot")
    info.add_argument("robot", nargs="?", default="ur5e")
    info.add_argument("--q", type=float, nargs="+", help="joint values (rad); default neutral")
    demo = commands.add_parser("demo", help="an arm tracks a circle under joint limits (or avoids a box)")
    demo.add_argument("--scene", choices=("circle", "obstacle"), default="circle")
    demo.add_argument(
        "--mpc", action="store_true", help="the UR5e on a square: per-step controller against the MPC"
    )
    demo.add_argument(
        "--robot", default="ur5e", help="for the circle scene (the obstacle scene is the Panda's)"
    )
    demo.add_argument("--solver", default="daqp", help="daqp, proxsuite, osqp or qpsolvers:<name>")
    demo.add_argument("--steps", type=int, default=1000)
    demo.add_argument("--plot", default="qpik-demo.png", help="where to save the plot ('' for none)")
    ik = commands.add_parser("ik", help="joint values that put the tip at a position (and orientation)")
    ik.add_argument("robot", help="a built-in robot")
    ik.add_argument("--xyz", type=float, nargs=3, required=True, metavar=("X", "Y", "Z"), help="position (m)")
    ik.add_argument(
        "--rpy",
        type=float,
        nargs=3,
        metavar=("R", "P", "Y"),
        help="roll, pitch, yaw (rad); none: position only",
    )
    ik.add_argument("--method", default="dls", choices=("dls", "newton", "qp", "direct"))
    ik.add_argument("--frame", default=None, help="the frame to place (default the tip)")
    args = parser.parse_args(argv)
    robot = _robot(args.robot)
    if args.command == "ik":
        return _ik(robot, args)
    if args.command == "info":
        q = None if args.q is None else np.array(args.q)
        print(report(robot, q))
    elif args.mpc:
        return _mpc_demo(args.plot)
    elif args.scene == "obstacle":
        return _obstacle_demo(args.steps if args.steps != 1000 else 1200, args.plot)
    else:
        return _demo(robot, args.solver, args.steps, args.plot)
    return 0


def _demo(robot: qpik.Robot, solver: str, steps: int, plot: str) -> int:
    from qpik.demo import report as demo_report
    from qpik.demo import run_circle

    if steps < 1:
        raise SystemExit(f"qpik: --steps must be >= 1, got {steps}")
    try:
        run = run_circle(robot, solver=solver, steps=steps)
    except qpik.QpikError as exc:
        raise SystemExit(f"qpik: {exc}") from None
    print(demo_report(run))
    if plot:
        from qpik.plotting import plot_run

        _save_plot(lambda: plot_run(run, plot))
    return 0


def _obstacle_demo(steps: int, plot: str) -> int:
    from qpik.obstacle_demo import TARGETS, run_obstacle
    from qpik.obstacle_demo import report as obstacle_report

    if steps < len(TARGETS):
        raise SystemExit(f"qpik: --steps must be >= {len(TARGETS)} for the obstacle scene, got {steps}")
    run = run_obstacle(steps_per_target=steps // len(TARGETS))
    print(obstacle_report(run))
    if plot:
        from qpik.plotting import plot_obstacle_run

        _save_plot(lambda: plot_obstacle_run(run, plot))
    return 0


def _ik(robot: qpik.Robot, args: argparse.Namespace) -> int:
    from qpik import spatial

    rotation = np.eye(3) if args.rpy is None else spatial.rpy_to_matrix(np.array(args.rpy))
    target = spatial.transform(rotation, np.array(args.xyz))
    try:
        for _ in range(2):  # the first solve builds (or loads) the compiled iteration; time the second
            result = qpik.solve_ik(
                robot, target, frame=args.frame, method=args.method, position_only=args.rpy is None, seed=0
            )
    except qpik.QpikError as exc:
        raise SystemExit(f"qpik: {exc}") from None
    verdict = "solved" if result.success else "NOT solved (the best configuration found)"
    print(
        f"{robot.name}, {args.method}: {verdict} in {result.time * 1e3:.3f} ms, "
        f"{result.iterations} iterations, {result.restarts} restarts"
    )
    print("  q = [" + ", ".join(f"{x:.6f}" for x in result.q) + "]")
    orientation = "" if args.rpy is None else f", orientation error {result.orientation_error:.2e} rad"
    print(f"  position error {result.position_error:.2e} m{orientation}")
    return 0 if result.success else 1


def _mpc_demo(plot: str) -> int:
    from qpik.mpc_demo import report as mpc_report
    from qpik.mpc_demo import run_square

    runs = run_square(laps=1.0)
    print(mpc_report(runs))
    if plot:
        from qpik.plotting import plot_square_runs

        _save_plot(lambda: plot_square_runs(runs, plot))
    return 0


def _save_plot(draw: Callable[[], Path]) -> None:
    try:
        print(f"  plot saved to {draw()}")
    except ImportError:  # matplotlib is the optional 'plot' extra
        print("  (no plot: install the 'plot' extra for matplotlib)")


if __name__ == "__main__":
    sys.exit(main())
