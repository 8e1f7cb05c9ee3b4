"""The ``qpik`` command: ``qpik robots`` lists the built-in arms, ``qpik info ROBOT``
reports on one (or on a URDF), ``qpik demo`` runs the demos, ``qpik ik`` solves IK,
``qpik view`` opens the live 3D viewer.

Wherever a URDF (or ``.xacro``) file is accepted, ``--tip LINK`` ends its chain and
``--package-dir DIR`` (repeatable) is where its ``package://`` meshes are looked for
first (then ``ROS_PACKAGE_PATH``, ``AMENT_PREFIX_PATH`` and the file's own folders, as
:meth:`qpik.Robot.from_urdf` does). ``info`` and ``view`` read the collision meshes,
``ik`` and ``demo`` need kinematics only. Every bad argument or error is one line on
stderr and exit status 2, never a traceback; a warning (a mesh that could not be
loaded) is one line on stderr too, and the command goes on."""

from __future__ import annotations

import argparse
import math
import os
import sys
import warnings
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

import qpik


class UsageError(Exception):
    """A bad argument: printed as one line, exit status 2."""


def _robot(
    name: str, tip: str | None = None, package_dirs: Sequence[str] | None = None, geometry: bool = True
) -> qpik.Robot:
    """A built-in robot (``planar_chain:N`` for N links) or a URDF file (``tip`` picks the
    chain's end where the tree branches; ``package_dirs`` are where its meshes are looked
    for first; ``geometry=False`` reads its kinematics only)."""
    if name.endswith((".urdf", ".xacro")) or Path(name).is_file():
        if not Path(name).is_file():
            raise UsageError(f"no URDF file {name!r}")
        for folder in package_dirs or ():
            if not Path(folder).is_dir():
                raise UsageError(f"--package-dir {folder!r} is not a folder")
        return qpik.Robot.from_urdf(name, tip=tip, geometry=geometry, package_dirs=package_dirs or ())
    if tip is not None:
        raise UsageError("--tip is for URDF files; a built-in robot has its own tip")
    if package_dirs:
        raise UsageError("--package-dir is for URDF files; a built-in robot has its own geometry")
    if name.startswith("planar_chain"):
        _, _, count = name.partition(":")
        if not (count or "5").isdigit() or int(count or 5) < 1:
            raise UsageError(f"planar_chain takes a number of links, e.g. planar_chain:4, got {name!r}")
        return qpik.robots.planar_chain(int(count or 5))
    if name not in qpik.robots.BUILTIN:
        raise UsageError(f"unknown robot {name!r}; built-in robots: {_ROBOTS}, or a URDF file path")
    return qpik.robots.BUILTIN[name]()


_ROBOTS = ", ".join([*qpik.robots.BUILTIN, "planar_chain:N"])


def robots_table() -> str:
    """The built-in robots, one line each: joints, their kinds, the tip, the limits known."""
    lines = [f"  {'name':<16}{'joints':>6}  {'kinds':<9}{'tip':<7}{'v_max (rad/s)':<15}a_max"]
    arms = [*qpik.robots.BUILTIN.items(), ("planar_chain:N", lambda: qpik.robots.planar_chain(5))]
    for name, make in arms:
        robot = make()
        chain = name.endswith(":N")
        kinds = "R × N" if chain else "".join("R" if j.kind == "revolute" else "P" for j in robot.joints)
        speeds = f"{robot.v_max.min():.2f}–{robot.v_max.max():.2f}"
        accelerations = (
            "none (pass a_max)"
            if np.any(np.isinf(robot.a_max))
            else f"{robot.a_max.min():g}–{robot.a_max.max():g}"
        )
        lines.append(
            f"  {name:<16}{'N' if chain else robot.n:>6}  {kinds:<9}{robot.tip:<7}{speeds:<15}{accelerations}"
        )
    return "\n".join(lines)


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
    elif table:
        width = max(16, *(len(joint.name) + 1 for joint in robot.joints))
        lines.append("  joint limits (deg, deg/s; m, m/s for a prismatic joint):")
        lines.append(f"  {'joint':<{width}}{'q_min':>9}{'q_max':>9}{'v_max':>9}")
        for joint in robot.joints:
            scale = math.degrees(1.0) if joint.kind == "revolute" else 1.0
            low, high, speed = (scale * value for value in (joint.q_min, joint.q_max, joint.v_max))
            lines.append(f"  {joint.name:<{width}}{low:>9.1f}{high:>9.1f}{speed:>9.1f}")
    T, J = robot.fk_jacobian(q)
    rpy = np.degrees(qpik.spatial.matrix_to_rpy(T[:3, :3]))
    lines += [
        f"at q = {np.array2string(q, precision=3)} rad:",
        f"  {robot.tip} position {np.array2string(T[:3, 3], precision=4)} m, "
        f"rpy {np.array2string(rpy, precision=1)} deg",
    ]
    names = ("vx", "vy", "vz", "wx", "wy", "wz")
    moving = list(robot.twist_rows())
    if len(moving) < 6:
        lines.append(
            f"  the tip moves along {', '.join(names[i] for i in moving)} only; measures on those rows"
        )
    for rows, label in ((moving, "twist"), ([i for i in moving if i < 3], "position")):
        if len(rows) <= robot.n:  # more rows than joints: Yoshikawa's measure is 0 by definition
            lines.append(f"  manipulability (yoshikawa, {label}): {qpik.manipulability(J[rows]):.4g}")
    for kind in ("inverse_condition", "min_singular_value"):
        lines.append(f"  manipulability ({kind}): {qpik.manipulability(J[moving], kind):.4g}")
    directions = qpik.singular_directions(J[moving], tol=1e-6)
    if directions.shape[1] == 0:
        lines.append("  no singular direction: the tip can move along every one of those directions")
    for k in range(directions.shape[1]):
        axis = " ".join(f"{value:+.3f}{names[i]}" for value, i in zip(directions[:, k], moving, strict=True))
        lines.append(f"  cannot move along {axis}")
    return "\n".join(lines + _geometry_lines(robot))


def _geometry_lines(robot: qpik.Robot) -> list[str]:
    """The collision model in a line (shapes by kind), and the links left without theirs."""
    kinds = Counter(type(item.shape).__name__ for item in robot.geometry)
    summary = ", ".join(f"{kind} × {count}" for kind, count in kinds.items())
    lines = [f"collision model: {len(robot.geometry)} shapes ({summary or 'none'})"]
    if robot.missing_geometry:
        lines.append(f"  links without their meshes (not loaded): {', '.join(robot.missing_geometry)}")
    return lines


_EXAMPLES = """examples:
  qpik robots                                  the built-in arms
  qpik info panda --q 0 -0.8 0 -2.4 0 1.6 0.8  limits, pose, manipulability at q
  qpik info my_arm.urdf --tip tool0            the same for a URDF
  qpik info ur10.urdf --package-dir ~/ws/src   its package:// meshes looked for there first
  qpik demo --robot iiwa14 --solver osqp       the circle demo on another arm and backend
  qpik demo --scene obstacle                   the Panda reaching around a box
  qpik demo --mpc                              per-step controller against the MPC
  qpik ik ur5e --xyz 0.4 0.1 0.3 --rpy 3.14 0 0
  qpik view panda --obstacle                   open http://127.0.0.1:8080 and drag the target
"""


def _package_dir_option(command: argparse.ArgumentParser) -> None:
    command.add_argument(
        "--package-dir",
        action="append",
        metavar="DIR",
        help="for a URDF: a folder holding (or being) the packages its package:// meshes name; "
        "repeatable, searched before ROS_PACKAGE_PATH, AMENT_PREFIX_PATH and the file's folders",
    )


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="qpik",
        description="qpik: constrained-QP motion control for robot arms",
        epilog=_EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    commands.add_parser("robots", help="list the built-in robots")
    robot_help = f"a built-in robot ({_ROBOTS}) or a URDF file"
    info = commands.add_parser("info", help="report on a robot: DH table, limits, pose, manipulability")
    info.add_argument("robot", nargs="?", default="ur5e", help=robot_help + " (default ur5e)")
    info.add_argument("--tip", help="for a URDF: the link that ends the chain")
    _package_dir_option(info)
    info.add_argument("--q", type=float, nargs="+", help="joint values (rad or m); default neutral")
    demo = commands.add_parser("demo", help="an arm tracks a circle under joint limits (or avoids a box)")
    demo.add_argument("--scene", choices=("circle", "obstacle"), default="circle")
    demo.add_argument(
        "--mpc", action="store_true", help="the UR5e on a square: per-step controller against the MPC"
    )
    demo.add_argument("--robot", default="ur5e", help=robot_help + "; the circle scene only (default ur5e)")
    demo.add_argument("--tip", help="for a URDF: the link that ends the chain")
    _package_dir_option(demo)
    demo.add_argument("--solver", default="daqp", help="daqp, proxsuite, osqp, qpoases or qpsolvers:<name>")
    demo.add_argument("--steps", type=int, default=1000)
    demo.add_argument("--plot", default="qpik-demo.png", help="where to save the plot ('' for none)")
    view = commands.add_parser("view", help="a live 3D view in the browser: drag the target, the arm follows")
    view.add_argument("robot", nargs="?", default="panda", help=robot_help + " (default panda)")
    view.add_argument("--tip", help="for a URDF: the link that ends the chain")
    _package_dir_option(view)
    view.add_argument(
        "--port", type=int, default=8080, help="the page is http://127.0.0.1:PORT (default 8080)"
    )
    view.add_argument("--obstacle", action="store_true", help="a box in front of the arm, kept 1 cm away")
    view.add_argument("--seconds", type=float, default=None, help="stop after this long (default: Ctrl-C)")
    ik = commands.add_parser("ik", help="joint values that put the tip at a position (and orientation)")
    ik.add_argument("robot", help=robot_help)
    ik.add_argument("--tip", help="for a URDF: the link that ends the chain")
    _package_dir_option(ik)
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
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; a bad argument or a qpik error is one line on stderr and exit status 2."""
    args = _parser().parse_args(argv)
    with warnings.catch_warnings():
        warnings.showwarning = _warning_line
        try:
            return _run(args)
        except (UsageError, qpik.QpikError) as exc:
            print(f"qpik: {_one_line(str(exc))}", file=sys.stderr)
            return 2


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _warning_line(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: Any = None,
    line: str | None = None,
) -> None:
    """A warning as one line on stderr (in place of Python's two, with a source line)."""
    print(f"qpik: warning: {_one_line(str(message))}", file=sys.stderr)


def _run(args: argparse.Namespace) -> int:
    if args.command == "robots":
        print(robots_table())
        return 0
    if args.command == "demo" and (args.mpc or args.scene == "obstacle") and args.robot != "ur5e":
        raise UsageError(
            "--robot is for the circle scene; the obstacle scene is the Panda's, the MPC's the UR5e's"
        )
    if getattr(args, "plot", ""):
        _check_writable(args.plot)
    robot = _robot(args.robot, args.tip, args.package_dir, geometry=args.command in ("info", "view"))
    if args.command == "ik":
        return _ik(robot, args)
    if args.command == "view":
        return _view(robot, args.port, args.obstacle, args.seconds, args.robot, args.package_dir or ())
    if args.command == "info":
        q = None
        if args.q is not None:
            if len(args.q) != robot.n:
                raise UsageError(f"--q needs {robot.n} values for {robot.name}, got {len(args.q)}")
            q = np.array(args.q)
        print(report(robot, q))
    elif args.mpc:
        return _mpc_demo(args.plot)
    elif args.scene == "obstacle":
        return _obstacle_demo(args.steps if args.steps != 1000 else 1200, args.plot)
    else:
        return _demo(robot, args.solver, args.steps, args.plot)
    return 0


def _check_writable(path: str) -> None:
    """Fail before a demo runs, not after, when its plot cannot be saved."""
    folder = Path(path).expanduser().resolve().parent
    if not folder.is_dir():
        raise UsageError(f"cannot save the plot to {path!r}: there is no folder {str(folder)!r}")
    if not os.access(folder, os.W_OK):
        raise UsageError(f"cannot save the plot to {path!r}: the folder {str(folder)!r} is not writable")


def _demo(robot: qpik.Robot, solver: str, steps: int, plot: str) -> int:
    from qpik.demo import report as demo_report
    from qpik.demo import run_circle

    if steps < 1:
        raise UsageError(f"--steps must be >= 1, got {steps}")
    run = run_circle(robot, solver=solver, steps=steps)
    print(demo_report(run))
    if plot:
        from qpik.plotting import plot_run

        _save_plot(lambda: plot_run(run, plot))
    return 0


def _obstacle_demo(steps: int, plot: str) -> int:
    from qpik.obstacle_demo import TARGETS, run_obstacle
    from qpik.obstacle_demo import report as obstacle_report

    if steps < len(TARGETS):
        raise UsageError(f"--steps must be >= {len(TARGETS)} for the obstacle scene, got {steps}")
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
    for _ in range(2):  # the first solve builds (or loads) the compiled iteration; time the second
        result = qpik.solve_ik(
            robot, target, frame=args.frame, method=args.method, position_only=args.rpy is None, seed=0
        )
    verdict = "solved" if result.success else "NOT solved (the best configuration found)"
    print(
        f"{robot.name}, {args.method}: {verdict} in {result.time * 1e3:.3f} ms, "
        f"{result.iterations} iterations, {result.restarts} restarts"
    )
    print("  q = [" + ", ".join(f"{x:.6f}" for x in result.q) + "]")
    orientation = "" if args.rpy is None else f", orientation error {result.orientation_error:.2e} rad"
    print(f"  position error {result.position_error:.2e} m{orientation}")
    return 0 if result.success else 1


def _view(
    robot: qpik.Robot,
    port: int,
    obstacle: bool,
    seconds: float | None,
    source: str,
    package_dirs: Sequence[str] = (),
) -> int:
    """The viewer with a controller on its gizmo: frame task, posture in the null space,
    joint limits, and the box (and the arm itself) kept 1 cm away with ``--obstacle``. A
    URDF's ``<visual>`` shapes are drawn when it has some."""
    from qpik import constraints as qc
    from qpik import tasks
    from qpik.collision import Box, Obstacle
    from qpik.viewer import Viewer, visual_shapes

    if seconds is not None and seconds <= 0:
        raise UsageError(f"--seconds must be > 0, got {seconds}")
    limits: list[qc.Constraint] = [qc.JointPositionLimits(), qc.JointVelocityLimits()]
    obstacles = []
    if obstacle:
        hand = robot.fk(robot.q_neutral)[:3, 3]
        box = Obstacle(
            Box([0.1, 0.3, 0.3]), pose=qpik.spatial.translation(hand + np.array([0.25, 0.0, 0.0])), name="box"
        )
        obstacles.append(box)
        limits.append(qc.CollisionAvoidance([box], min_distance=0.01))
    track = tasks.FrameTask(robot.tip, orientation_weight=0.3)
    posture = tasks.PostureTask(robot.q_neutral, gain=1.0, priority=1)
    controller = qpik.Controller(robot, [track, posture], limits)
    shapes = visual_shapes(source, robot, package_dirs) if Path(source).is_file() else None
    viewer = Viewer(robot, obstacles, port=port, shapes=shapes)

    def step(q: np.ndarray, target: np.ndarray, dt: float) -> np.ndarray:
        track.set_target(target)
        return controller.step(q, dt)

    print(f"qpik view: {robot.name} at {viewer.url} (drag the gizmo; Ctrl-C to stop)", flush=True)
    try:
        viewer.follow(step, duration=seconds)
    except KeyboardInterrupt:
        pass
    finally:
        viewer.close()
    return 0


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
