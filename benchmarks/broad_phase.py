"""Why qpik screens collision pairs with a compiled brute force, not a broad-phase manager.

    python benchmarks/broad_phase.py [--steps N]

The Panda of ``benchmarks/collision.py`` (its capsules, the box, the pairs
``CollisionAvoidance`` watches), at random configurations. Rows, µs per configuration:

- python-fcl's ``DynamicAABBTreeCollisionManager``: placing every shape from the
  forward kinematics and ``update()``, then one distance query (it reports the closest
  pair only, no rows);
- python-fcl's distance for every watched pair (the witness points qpik's rows need);
- qpik's collision stage: the problem's compiled function (which computes the frame
  poses, joint axes and every pair's bound with the tasks' kinematics) and the C loop
  over the pairs (the narrow phase of the near ones and all their rows), as one step
  runs them.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import fcl
import numpy as np

import qpik
from qpik import constraints as qc
from qpik.collision import Box, Capsule, Obstacle, Sphere

BOX = (np.array([0.55, 0.0, 0.45]), np.array([0.1, 0.4, 0.1]))  # as in benchmarks/collision.py


def _median_us(run: Callable[[np.ndarray], object], configurations: np.ndarray) -> float:
    run(configurations[0])
    times = []
    for q in configurations:
        start = time.perf_counter()
        run(q)
        times.append(time.perf_counter() - start)
    return 1e6 * float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args()
    robot = qpik.robots.panda()
    centre, size = BOX
    box = Obstacle(Box(size), pose=qpik.spatial.translation(centre), name="box")
    avoid = qc.CollisionAvoidance([box], self_collision=True, min_distance=0.01, influence_distance=0.05)
    pairs = avoid.pairs(robot)
    rng = np.random.default_rng(0)
    configurations = rng.uniform(robot.q_min, robot.q_max, (args.steps, robot.n))

    objects = {}
    for item in robot.geometry:
        shape = item.shape
        if isinstance(shape, Capsule):
            geometry = fcl.Capsule(shape.radius, shape.length)
        elif isinstance(shape, Sphere):
            geometry = fcl.Sphere(shape.radius)
        else:
            raise TypeError(f"the Panda's model has capsules and spheres, not {shape!r}")
        objects[item.name] = (fcl.CollisionObject(geometry), item)
    box_object = fcl.CollisionObject(fcl.Box(*size), fcl.Transform(np.eye(3), centre))
    manager = fcl.DynamicAABBTreeCollisionManager()
    manager.registerObjects([o for o, _ in objects.values()] + [box_object])
    manager.setup()
    request = fcl.DistanceRequest()

    def place(q: np.ndarray) -> None:
        for obj, item in objects.values():
            T = robot.fk(q, item.frame) @ item.offset
            obj.setTransform(fcl.Transform(T[:3, :3], T[:3, 3]))
        manager.update()

    def broad_phase(q: np.ndarray) -> float:
        place(q)
        data = fcl.DistanceData(request=request)
        manager.distance(data, fcl.defaultDistanceCallback)
        return float(data.result.min_distance)

    def every_pair(q: np.ndarray) -> None:
        place(q)
        for pair in pairs:
            b = objects[pair.b.name][0] if pair.b.name in objects else box_object
            fcl.distance(objects[pair.a.name][0], b, request, fcl.DistanceResult())

    controller = qpik.Controller(robot, [qpik.tasks.FrameTask()], [avoid])
    controller.problem.dt[0] = 0.01
    problem, stage = controller.problem, controller.problem.stages[0]

    def qpik_stage(q: np.ndarray) -> None:
        problem.q[...] = q
        problem.function.trigger()
        stage.trigger()

    print(f"Panda, {len(objects)} capsules and a box, {len(pairs)} watched pairs, {args.steps} random q")
    print(f"| {'what':<52} | {'median µs':>9} |")
    print(f"|{'-' * 54}|{'-' * 11}|")
    rows = [
        ("python-fcl manager: place, update, closest pair", broad_phase),
        (f"python-fcl: place, the {len(pairs)} pairs' distances", every_pair),
        ("qpik: kinematics, bounds, narrow phase and rows", qpik_stage),
    ]
    for label, run in rows:
        print(f"| {label:<52} | {_median_us(run, configurations):>9.1f} |")


if __name__ == "__main__":
    main()
