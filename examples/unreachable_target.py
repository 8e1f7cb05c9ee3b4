"""A target out of reach: the arm stretches towards it and comes to rest, instead of
chattering at its velocity limits.

    python examples/unreachable_target.py [--robot panda] [--quick] [--plot FILE]

The Panda's hand is sent 3 m away, beyond its reach, under position and velocity
limits, for 6 s at 100 Hz, three ways: qpik as it comes (its pose tasks carry an
error-dependent damping, ``lm_damping=1``), the same QP without the damping
(``lm_damping=0``), and pink when it is installed (the ``bench`` extra), which solves
that undamped problem by default. The table gives, over the last second, the fastest
joint rate and the number of sign flips of the joint rates; the plot shows the rates
(without pink's panel, and saying so, when pink is not installed).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

import qpik
from qpik import constraints as qc
from qpik import spatial, tasks
from qpik.demos import gallery

DT, DURATION = 0.01, 6.0
FAR = np.array([3.0, 0.0, 1.5])  # m, added to the hand's neutral position

Run = tuple[np.ndarray, np.ndarray]  # joint rates (steps, n), distance to the target (steps)


def target(robot: qpik.Robot) -> np.ndarray:
    return spatial.translation(FAR) @ robot.fk(robot.q_neutral)


def run_qpik(robot: qpik.Robot, lm_damping: float | None = None, duration: float = DURATION) -> Run:
    """Joint rates and distances of qpik's controller (its default damping unless given)."""
    options = {} if lm_damping is None else {"lm_damping": lm_damping}
    track = tasks.FrameTask(robot.tip, **options)
    T = target(robot)
    track.set_target(T)
    controller = qpik.Controller(robot, [track], [qc.JointPositionLimits(), qc.JointVelocityLimits()])
    return _simulate(robot, lambda q: controller.step(q, DT), T, "qpik", duration)


def run_pink(robot: qpik.Robot, duration: float = DURATION) -> Run | None:
    """The same with pink's FrameTask and limits (its defaults), or None without pink."""
    try:
        import pink
        import pinocchio as pin
    except ImportError:
        return None
    model = pin.buildModelFromXML(robot.to_urdf())
    configuration = pink.Configuration(model, model.createData(), robot.q_neutral.copy())
    track = pink.tasks.FrameTask(robot.tip, position_cost=1.0, orientation_cost=1.0)
    T = target(robot)
    track.set_target(pin.SE3(T))
    limits = [pink.limits.ConfigurationLimit(model), pink.limits.VelocityLimit(model)]

    def step(q: np.ndarray) -> np.ndarray:
        configuration.update(q)
        return np.asarray(pink.solve_ik(configuration, [track], DT, solver="daqp", limits=limits))

    return _simulate(robot, step, T, "pink", duration, pink.exceptions.NoSolutionFound)


def _simulate(
    robot: qpik.Robot,
    step: Callable[[np.ndarray], np.ndarray],
    T: np.ndarray,
    name: str,
    duration: float,
    failure: type[Exception] = qpik.QpikError,
) -> Run:
    """The run; one that raises ``failure`` ends there (and says so)."""
    q = robot.q_neutral.copy()
    rates, distances = [], []
    for k in range(round(duration / DT)):
        try:
            qd = step(q)
        except failure as exc:
            print(f"{name} stopped at t = {k * DT:.2f} s: {type(exc).__name__}: {exc}")
            break
        q = robot.integrate(q, qd, DT)
        rates.append(qd)
        distances.append(float(np.linalg.norm(robot.fk(q)[:3, 3] - T[:3, 3])))
    return np.array(rates), np.array(distances)


def sign_flips(rates: np.ndarray, floor: float = 1e-6) -> int:
    """Sign changes between consecutive steps of each joint's rate, counting only rates
    above ``floor`` on both sides (rounding noise about zero is rest, not chatter)."""
    moving = np.abs(rates) > floor
    flips = (np.sign(rates[1:]) != np.sign(rates[:-1])) & moving[1:] & moving[:-1]
    return int(flips.sum())


def main() -> None:
    options = gallery.command_line(__doc__, "unreachable_target")
    options.add_argument("--robot", default="panda", choices=sorted(qpik.robots.BUILTIN))
    args = gallery.parse(options)
    robot = qpik.robots.BUILTIN[args.robot]()
    duration = 3.0 if args.quick else DURATION
    runs = {
        "qpik (default)": run_qpik(robot, duration=duration),
        "qpik, lm_damping=0": run_qpik(robot, 0.0, duration),
    }
    pink_run = run_pink(robot, duration)
    if pink_run is not None:
        runs["pink (defaults)"] = pink_run
    last = round(1.0 / DT)
    print(f"{robot.name}: hand sent {np.linalg.norm(FAR):.2f} m away, {duration:g} s at {1 / DT:g} Hz")
    print("| controller          | closest m | final m | last 1 s: max |q̇| rad/s | sign flips |")
    print("|---------------------|-----------|---------|--------------------------|------------|")
    for name, (rates, distances) in runs.items():
        tail = rates[-last:]
        print(
            f"| {name:<19} | {distances.min():>9.4f} | {distances[-1]:>7.4f} | "
            f"{np.abs(tail).max():>24.2e} | {sign_flips(tail):>10} |"
        )
    missing = "pink is not installed (the bench extra: pip install -e '.[bench]'): its panel is left out"
    if pink_run is None:
        print(f"({missing})")
    if args.plot:
        _plot(robot, runs, args.plot, None if pink_run is not None else missing)


def _plot(robot: qpik.Robot, runs: dict[str, Run], path: str, note: str | None) -> None:
    fig, axes = gallery.figure(len(runs), 1, 9, 2.4 * len(runs) + 0.5)
    end = DT * max(len(rates) for rates, _ in runs.values())
    for ax, (name, (rates, _)) in zip(axes[:, 0], runs.items(), strict=True):
        t = DT * np.arange(1, len(rates) + 1)
        for j, joint in enumerate(robot.joint_names):
            ax.plot(t, rates[:, j], lw=0.8, label=joint)
        span = min(1.0, len(rates) * DT)
        stopped = (
            f", stopped at {len(rates) * DT:g} s (no solution)" if len(rates) * DT < end - DT / 2 else ""
        )
        ax.set_title(
            f"{name}: joint rates, {sign_flips(rates[-100:])} sign flips in its last {span:g} s{stopped}",
            fontsize=9,
        )
        ax.set_ylabel("q̇ (rad/s)")
        ax.set_xlim(0.0, end)
    axes[-1, 0].set_xlabel("time (s)")
    axes[0, 0].legend(
        fontsize=7, title="joint", title_fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0)
    )
    title = f"A target {np.linalg.norm(FAR):.2f} m out of reach ({robot.name})"
    gallery.save(fig, title if note is None else f"{title}\n{note}", path)


if __name__ == "__main__":
    main()
