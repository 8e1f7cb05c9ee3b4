"""Export the UR5e circle demo as a C library, build it with CMake and run a 1 kHz C++ loop.

    python examples/export_realtime/export_realtime.py [--cycles N] [--build DIR]

The controller is the circle demo's (``qpik.demos.circle``: a position task on the circle
with its velocity as feed-forward, the posture at priority 1, joint position and velocity
limits), exported with ``qpik.export`` into ``DIR/ur5e_circle``; CMake builds it with
``loop.cpp``, which steps it every millisecond (``clock_nanosleep`` to absolute times) for
a fixed number of cycles, setting the circle's target through the typed setters and
integrating the command as a simulated arm, and prints the median and worst step latency.
Needs CMake and a C/C++ compiler.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

import qpik
from qpik import constraints as qc

HERE = Path(__file__).resolve().parent


def circle_controller(robot: qpik.Robot) -> qpik.Controller:
    track = qpik.tasks.PositionTask(gain=20.0)
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1.0, gain=2.0, priority=1)
    return qpik.Controller(robot, [track, posture], [qc.JointPositionLimits(), qc.JointVelocityLimits()])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=5000, help="control cycles at 1 kHz (default 5000)")
    parser.add_argument("--build", type=Path, default=None, help="build folder (default: a temporary one)")
    args = parser.parse_args()
    if shutil.which("cmake") is None:
        raise SystemExit("this example needs CMake")
    robot = qpik.robots.ur5e()
    with tempfile.TemporaryDirectory(prefix="qpik-realtime-") as tmp:
        build = args.build or Path(tmp)
        library = qpik.export(circle_controller(robot), build / "ur5e_circle", name="ur5e_circle")
        print(f"exported to {library}")
        configure = ["cmake", "-S", str(HERE), "-B", str(build / "cmake"), f"-DQPIK_LIBRARY={library}"]
        subprocess.run(configure, check=True, stdout=subprocess.DEVNULL)
        subprocess.run(["cmake", "--build", str(build / "cmake")], check=True, stdout=subprocess.DEVNULL)
        centre = robot.fk(robot.q_neutral)[:3, 3] - np.array([0.1, 0.0, 0.0])
        loop = build / "cmake" / "realtime_loop"
        subprocess.run([str(loop), str(args.cycles), *map(repr, centre)], check=True)


if __name__ == "__main__":
    main()
