"""The commands of ``qpik`` (see :mod:`qpik.cli`): each takes the parsed arguments, checks
that every option given applies (and raises :class:`UsageError` in the command's words when
one does not), then runs and returns the exit status."""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

import qpik
from qpik import constraints as qc
from qpik import spatial, tasks
from qpik.cli.report import report, robots_table
from qpik.collision import Box, Obstacle
from qpik.collision.urdf_geometry import files_by_folder
from qpik.demos import circle, mpc, obstacle, plotting
from qpik.viewer import Viewer, visual_shapes


class UsageError(Exception):
    """A bad argument: printed as one line, exit status 2."""


ROBOTS = ", ".join([*qpik.robots.BUILTIN, "planar_chain:N"])
_PLOT_FORMATS = ("eps", "jpeg", "jpg", "pdf", "pgf", "png", "ps", "svg", "svgz", "tif", "tiff", "webp")


def load_robot(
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
        raise UsageError(f"unknown robot {name!r}; built-in robots: {ROBOTS}, or a URDF file path")
    return qpik.robots.BUILTIN[name]()


def robots(args: argparse.Namespace) -> int:
    print(robots_table())
    return 0


def info(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot, args.tip, args.package_dir, geometry=True)
    q = None
    if args.q is not None:
        if len(args.q) != robot.n:
            raise UsageError(f"--q needs {robot.n} values for {robot.name}, got {len(args.q)}")
        q = np.array(args.q)
    print(report(robot, q))
    return 0


def _no_meshes(args: argparse.Namespace) -> None:
    """Refuse ``--package-dir`` for a command that reads the kinematics only."""
    if args.package_dir:
        raise UsageError(
            f"--package-dir says where meshes are; qpik {args.command} reads the kinematics only, "
            "which need none (info and view read meshes)"
        )


def _check_plot(path: str) -> None:
    """Fail before a demo runs, not after, when its plot cannot be saved."""
    folder = Path(path).expanduser().resolve().parent
    if not folder.is_dir():
        raise UsageError(f"cannot save the plot to {path!r}: there is no folder {str(folder)!r}")
    if not os.access(folder, os.W_OK):
        raise UsageError(f"cannot save the plot to {path!r}: the folder {str(folder)!r} is not writable")
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix and suffix not in _PLOT_FORMATS:
        raise UsageError(f"cannot save the plot as {suffix!r}; --plot takes {', '.join(_PLOT_FORMATS)}")


_SCENE_ARMS = {"obstacle": "the Panda", "mpc": "the UR5e"}


def demo(args: argparse.Namespace) -> int:
    _no_meshes(args)
    if args.mpc and args.scene is not None:
        raise UsageError("--mpc runs a scene of its own (the UR5e on a square): leave --scene out")
    scene = "mpc" if args.mpc else args.scene or "circle"
    if scene != "circle":
        for option, value in (("--robot", args.robot), ("--tip", args.tip)):
            if value is not None:
                where = "--mpc" if scene == "mpc" else "the obstacle scene"
                raise UsageError(f"{option} is for the circle scene; {where} runs {_SCENE_ARMS[scene]}")
    if scene == "obstacle" and args.solver is not None:
        raise UsageError("--solver is for the circle scene and --mpc; the obstacle scene runs daqp")
    if args.plot:
        _check_plot(args.plot)
    return _DEMOS[scene](args)


def _circle_demo(args: argparse.Namespace) -> int:
    robot = load_robot("ur5e" if args.robot is None else args.robot, args.tip, geometry=False)
    solver = "daqp" if args.solver is None else args.solver
    qpik.solvers.make_solver(solver)  # an unknown backend is named before the run
    run = circle.run_circle(robot, solver=solver, steps=args.steps or 1000)
    print(circle.report(run))
    if args.plot:
        _save_plot(lambda: plotting.plot_run(run, args.plot))
    return 0


def _obstacle_demo(args: argparse.Namespace) -> int:
    steps, targets = args.steps or 1200, len(obstacle.TARGETS)
    if steps < targets:
        raise UsageError(f"--steps must be >= {targets} for the obstacle scene, got {steps}")
    run = obstacle.run_obstacle(steps_per_target=steps // targets)
    print(obstacle.report(run))
    if args.plot:
        _save_plot(lambda: plotting.plot_obstacle_run(run, args.plot))
    return 0


_MPC_SETTLED = 31  # steps: the MPC report compares the runs after their first 0.3 s


def _mpc_demo(args: argparse.Namespace) -> int:
    lap = round(4 * mpc.SIDE / mpc.SPEED / mpc.DT)  # steps
    steps = args.steps or lap
    if steps < _MPC_SETTLED:
        raise UsageError(
            f"--steps must be >= {_MPC_SETTLED} for --mpc (it compares after 0.3 s), got {steps}"
        )
    if args.solver is not None:
        qpik.solvers.make_solver(args.solver)
    runs = mpc.run_square(laps=steps / lap, solver=args.solver)
    print(mpc.report(runs))
    if args.plot:
        _save_plot(lambda: plotting.plot_square_runs(runs, args.plot))
    return 0


_DEMOS: dict[str, Callable[[argparse.Namespace], int]] = {
    "circle": _circle_demo,
    "obstacle": _obstacle_demo,
    "mpc": _mpc_demo,
}


def ik(args: argparse.Namespace) -> int:
    _no_meshes(args)
    robot = load_robot(args.robot, args.tip, geometry=False)
    rotation = np.eye(3) if args.rpy is None else spatial.rpy_to_matrix(np.array(args.rpy))
    target = spatial.transform(rotation, np.array(args.xyz))
    # (the time is the solve's alone: the compiled iteration is built before the clock starts)
    result = qpik.solve_ik(
        robot,
        target,
        frame=args.frame,
        method=args.method,
        position_only=args.rpy is None,
        timeout=args.timeout,
        restarts=True if args.restarts is None else args.restarts,
        seed=0,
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


def view(args: argparse.Namespace) -> int:
    """The viewer with a controller on its gizmo: frame task, posture in the null space,
    joint limits, and the box (and the arm itself) kept 1 cm away with ``--obstacle``. A
    URDF's ``<visual>`` shapes are drawn when it has some."""
    robot = load_robot(args.robot, args.tip, args.package_dir, geometry=True)
    source, package_dirs = args.robot, args.package_dir or ()
    if args.obstacle:
        _whole_collision_model(robot, source, "keep them from the box and from each other")
    shapes = visual_shapes(source, robot, package_dirs) if Path(source).is_file() else None
    if not shapes:
        _whole_collision_model(robot, source, "draw them")
    limits: list[qc.Constraint] = [qc.JointPositionLimits(), qc.JointVelocityLimits()]
    obstacles = []
    if args.obstacle:
        hand = robot.fk(robot.q_neutral)[:3, 3]
        box = Obstacle(
            Box([0.1, 0.3, 0.3]), pose=spatial.translation(hand + np.array([0.25, 0.0, 0.0])), name="box"
        )
        obstacles.append(box)
        limits.append(qc.CollisionAvoidance([box], min_distance=0.01))
    track = tasks.FrameTask(robot.tip, orientation_weight=0.3)
    posture = tasks.PostureTask(robot.q_neutral, gain=1.0, priority=1)
    controller = qpik.Controller(robot, [track, posture], limits)
    viewer = Viewer(robot, obstacles, port=args.port, shapes=shapes)

    def step(q: np.ndarray, target: np.ndarray, dt: float) -> np.ndarray:
        track.set_target(target)
        return controller.step(q, dt)

    moved = f" (port {args.port} is taken)" if args.port and viewer.port != args.port else ""
    try:
        print(f"qpik view: {robot.name} at {viewer.url}{moved} (drag the gizmo; Ctrl-C to stop)", flush=True)
        viewer.follow(step, duration=args.seconds)
    except KeyboardInterrupt:  # how a person stops it
        pass
    finally:
        viewer.close()
    return 0


def _whole_collision_model(robot: qpik.Robot, source: str, purpose: str) -> None:
    """Refuse, in the command's words, a robot whose collision meshes did not all load."""
    if robot.missing_geometry:
        links = ", ".join(robot.missing_geometry)
        files = files_by_folder(f for group in robot.missing_geometry.values() for f in group)
        raise UsageError(
            f"{Path(source).name}: the collision meshes of links {links} were not loaded ({files}), "
            f"so qpik view cannot {purpose}: pass --package-dir DIR (the folder that holds their packages)"
        )


def _save_plot(draw: Callable[[], Path]) -> None:
    try:
        print(f"  plot saved to {draw()}")
    except ImportError:  # matplotlib is the optional 'plot' extra
        print("  (no plot: install the 'plot' extra for matplotlib)")
