"""What a first call costs: each step of a new program, in a fresh process, with an empty
compile cache (cold) and then with the libraries the cold run left in it (warm).

    python benchmarks/first_call.py [--runs 2]

A step's wall time in the process (``import qpik``, building the UR5e, the first
``solve_ik`` and a ``Controller``, the first collision-constrained IK solve), and for the
solves their ``result.time`` (the solve alone: building is never on the IK clock).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

_PROBE = """
import json, time
clock = time.perf_counter
start = clock()
import qpik
seconds = {"import qpik": clock() - start}
start = clock()
robot = qpik.robots.ur5e()
seconds["qpik.robots.ur5e()"] = clock() - start
goal = robot.fk(robot.q_neutral + 0.3)
start = clock()
result = qpik.solve_ik(robot, goal)
seconds["first solve_ik"] = clock() - start
seconds["  its result.time"] = result.time
seconds["  the next one's result.time"] = qpik.solve_ik(robot, goal).time
start = clock()
qpik.Controller(robot, [qpik.tasks.FrameTask(), qpik.tasks.PostureTask(robot.q_neutral, priority=1)],
                [qpik.constraints.JointPositionLimits(), qpik.constraints.JointVelocityLimits()])
seconds["Controller (frame task, posture, joint limits)"] = clock() - start
box = qpik.collision.Obstacle(qpik.collision.Box([0.1, 0.1, 0.1]),
                              pose=qpik.spatial.translation([0.5, 0.0, 0.1]), name="box")
start = clock()
result = qpik.solve_ik(robot, goal, method="qp", constraints=[qpik.constraints.CollisionAvoidance([box])])
seconds["first solve_ik(method='qp', CollisionAvoidance([box]))"] = clock() - start
seconds["  its result.time"] = result.time
print(json.dumps(list(seconds.items())))
"""


def _probe(cache: str) -> list[tuple[str, float]]:
    run = subprocess.run(
        [sys.executable, "-c", _PROBE],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "QPIK_CACHE_DIR": cache},
    )
    return [(name, float(value)) for name, value in json.loads(run.stdout.strip().splitlines()[-1])]


def _shown(seconds: float) -> str:
    return f"{seconds:.2f} s" if seconds >= 0.1 else f"{seconds * 1e3:.2f} ms"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--runs", type=int, default=2, help="cold/warm pairs, each on a new cache folder")
    args = parser.parse_args()
    rows: dict[str, list[tuple[float, float]]] = {}
    for _ in range(args.runs):
        with tempfile.TemporaryDirectory() as cache:
            cold, warm = _probe(cache), _probe(cache)
        for (name, a), (_, b) in zip(cold, warm, strict=True):
            rows.setdefault(name, []).append((a, b))
    print(f"UR5e, a fresh process each time, {args.runs} runs (cold: an empty cache; warm: its libraries)")
    print(f"| {'step':<58} | {'cold':>20} | {'warm':>20} |")
    print(f"|{'-' * 60}|{'-' * 22}|{'-' * 22}|")
    for name, values in rows.items():
        cold, warm = (_span([v[i] for v in values]) for i in (0, 1))
        print(f"| {name:<58} | {cold:>20} | {warm:>20} |")


def _span(values: list[float]) -> str:
    """The least and the largest of the runs."""
    low, high = _shown(min(values)), _shown(max(values))
    return low if low == high else f"{low} – {high}"


if __name__ == "__main__":
    main()
