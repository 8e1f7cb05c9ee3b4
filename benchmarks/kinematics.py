"""Microseconds per fk + jacobian call, per built-in robot, for each way of evaluating.

    python benchmarks/kinematics.py [--calls N] [--repeats R]

Columns: qpik's public ``fk(q)`` then ``jacobian(q)`` (compiled, and CasADi's virtual
machine), qpik's one-call ``fk_jacobian(q)`` (compiled), a plain CasADi call with a
numpy argument for contrast, and, when Pinocchio is installed (``pip install
'qpik[bench]'``), Pinocchio on the same arm loaded from ``robot.to_urdf()``. Each cell
is the median over repeats, the repeats of all columns interleaved in one run.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import casadi as ca
import numpy as np

import qpik


def _pinocchio(robot: qpik.Robot) -> Callable[[np.ndarray], None] | None:
    try:
        import pinocchio as pin
    except ImportError:
        return None
    model = pin.buildModelFromXML(robot.to_urdf())
    data = model.createData()
    frame = model.getFrameId(robot.tip)
    world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def fk_jacobian(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pin.forwardKinematics(model, data, q)
        T = pin.updateFramePlacement(model, data, frame).homogeneous
        return T, pin.computeFrameJacobian(model, data, q, frame, world)

    q = robot.q_neutral
    T, J = fk_jacobian(q)
    assert np.allclose(T, robot.fk(q), atol=1e-9) and np.allclose(J, robot.jacobian(q), atol=1e-9), (
        "Pinocchio disagrees with qpik on the exported model"
    )
    return fk_jacobian


def _cases(robot: qpik.Robot) -> dict[str, Callable[[np.ndarray], object]]:
    vm = qpik.Robot(robot.joints, robot.steps, name=robot.name, jit=False)
    chain = robot.symbolic
    plain = ca.Function("plain", [chain.q], [chain.pose(robot.tip), chain.jacobian(robot.tip)])
    cases: dict[str, Callable[[np.ndarray], object]] = {
        "fk+jacobian": lambda q: (robot.fk(q), robot.jacobian(q)),
        "fk+jacobian (vm)": lambda q: (vm.fk(q), vm.jacobian(q)),
        "fk_jacobian": robot.fk_jacobian,
        "casadi call": plain,
    }
    pin_case = _pinocchio(robot)
    if pin_case is not None:
        cases["pinocchio"] = pin_case
    return cases


def measure(robot: qpik.Robot, calls: int, repeats: int) -> dict[str, float]:
    cases = _cases(robot)
    q = robot.q_neutral.copy()
    samples: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(repeats):
        for name, case in cases.items():
            n = calls // 10 if name == "casadi call" else calls
            start = time.perf_counter()
            for _ in range(n):
                case(q)
            samples[name].append((time.perf_counter() - start) / n * 1e6)
    return {name: statistics.median(values) for name, values in samples.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=20000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    robots = [factory() for factory in qpik.robots.BUILTIN.values()]
    robots.append(qpik.robots.planar_chain(20))
    rows = [(robot, measure(robot, args.calls, args.repeats)) for robot in robots]
    columns = list(rows[0][1])
    print("µs per call (median of repeats); fk+jacobian = two public calls")
    print(f"| {'robot':<16} | {'n':>2} | " + " | ".join(f"{c:>16}" for c in columns) + " |")
    print("|" + "-" * 18 + "|----|" + "|".join("-" * 18 for _ in columns) + "|")
    for robot, result in rows:
        cells = " | ".join(f"{result[c]:>16.2f}" for c in columns)
        print(f"| {robot.name:<16} | {robot.n:>2} | {cells} |")


if __name__ == "__main__":
    main()
