"""Microseconds per step of an exported controller (qpik.export), timed from C.

    python benchmarks/export.py [--steps N]

Each scene is exported, built with the system C compiler into a small C program
(``benchmarks/export_loop.c``, the library linked statically) that sets the target before
every step, times ``NAME_step`` alone with ``CLOCK_MONOTONIC`` and lets the arm follow
its commands (dt = 10 ms). Scenes: the UR5e and the Panda tracking a circle with a frame
task and a posture (step_time.py's set-up), weighted and with the posture at priority 1,
and the Panda of the obstacle demo (a frame task, the posture at priority 1, joint limits
and collision avoidance with a box and itself: 51 pairs). The table gives the median, p99
and worst step and worst / median; then the worst / median of a fixed chain of arithmetic
of about a step's length timed after every step by the same loop (what the machine adds
on its own: preemption by other processes, interrupts), and the same controller's
``Controller.step`` from Python (its one native call), median.
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

import qpik
from qpik import constraints as qc
from qpik.demos import obstacle as demo
from qpik.standalone import build, owner_names

DT = 0.01
LOOP = Path(__file__).with_name("export_loop.c")
Scene = tuple[qpik.Controller, qpik.tasks.FrameTask, np.ndarray]  # controller, its frame task, targets


def circle_scene(robot: qpik.Robot, hierarchy: bool) -> Scene:
    track = qpik.tasks.FrameTask(position_weight=1.0, orientation_weight=0.25, lm_damping=0.0)
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-6, priority=1 if hierarchy else 0)
    limits = [qc.JointPositionLimits(), qc.JointVelocityLimits()]
    controller = qpik.Controller(robot, [track, posture], limits)
    T0 = robot.fk(robot.q_neutral)
    targets = []
    for k in range(1000):  # 0.05 m circle, as step_time.py's
        T = T0.copy()
        T[:3, 3] += 0.05 * np.array([np.cos(0.01 * k) - 1.0, np.sin(0.01 * k), 0.0])
        targets.append(T.reshape(-1))
    return controller, track, np.array(targets)


def obstacle_scene() -> Scene:
    """The obstacle demo's controller (qpik.demos.obstacle) and its targets, 3 s at each."""
    scene = demo.obstacle_scene()
    poses = [scene.target(index).reshape(-1) for index in range(len(demo.TARGETS))]
    return scene.controller, scene.hand, np.repeat(np.array(poses), 300, axis=0)


def time_exported(scene: Scene, steps: int, folder: Path) -> tuple[float, float, float, float]:
    """Median, p99 and worst µs of the exported step, timed from C, and the worst / median
    of the arithmetic timed beside it."""
    controller, track, targets = scene
    qpik.export(controller, folder, name="bench")
    program = build.program(folder, "bench", LOOP, folder / "loop")
    values = folder / "targets.bin"
    values.write_bytes(np.ascontiguousarray(targets, dtype=np.float64).tobytes())
    q = controller.robot.q_neutral
    owner = owner_names(controller)[id(track)]
    arguments = [str(program), str(steps), owner, "target", "16", str(values), str(q.size), *map(repr, q)]
    out = subprocess.run(arguments, capture_output=True, text=True, check=True).stdout.split()
    if int(out[3]) != 0:
        raise RuntimeError(f"the exported step returned status {out[3]}")
    median, p99, worst = map(float, out[:3])
    arithmetic = float(out[6]) / float(out[4])
    return median, p99, worst, arithmetic


def time_python(scene: Scene, steps: int) -> float:
    """Median µs of ``Controller.step`` on the same run."""
    controller, track, targets = scene
    robot, q, times = controller.robot, controller.robot.q_neutral.copy(), []
    for k in range(steps):
        track.set_target(targets[k % len(targets)].reshape(4, 4))
        start = time.perf_counter()
        qd = controller.step(q, DT)
        times.append(time.perf_counter() - start)
        q = robot.integrate(q, qd, DT)
    return float(np.median(times)) * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100_000)
    args = parser.parse_args()
    scenes: list[tuple[str, Callable[[], Scene]]] = [
        ("ur5e, weighted", lambda: circle_scene(qpik.robots.ur5e(), False)),
        ("ur5e, 2 levels", lambda: circle_scene(qpik.robots.ur5e(), True)),
        ("panda, weighted", lambda: circle_scene(qpik.robots.panda(), False)),
        ("panda, 2 levels", lambda: circle_scene(qpik.robots.panda(), True)),
        ("panda, obstacle (51 pairs)", obstacle_scene),
    ]
    print(f"µs per step over {args.steps} steps, exported step timed from C; Python's Controller.step beside")
    print(
        f"| {'scene':<27} | {'median':>7} | {'p99':>7} | {'worst':>7} | worst/median "
        "| arithmetic's worst/median | Python median |"
    )
    print("|" + "|".join("-" * w for w in (29, 9, 9, 9, 14, 27, 15)) + "|")
    with tempfile.TemporaryDirectory(prefix="qpik-export-") as tmp:
        for k, (label, make) in enumerate(scenes):
            median, p99, worst, arithmetic = time_exported(make(), args.steps, Path(tmp, str(k)))
            python = time_python(make(), args.steps)
            print(
                f"| {label:<27} | {median:>7.2f} | {p99:>7.2f} | {worst:>7.1f} | {worst / median:>11.1f}× "
                f"| {arithmetic:>24.1f}× | {python:>13.2f} |"
            )


if __name__ == "__main__":
    main()
