"""Batch IK throughput: ``qpik.solve_ik_batch`` over the machine's cores against the same
solves one by one on one core, in the same run.

    python benchmarks/ik_batch.py [--robot panda] [--targets 60000] [--serial 3000] [--dask]

Targets are the tip poses of random configurations within the limits. The serial rate
is measured on ``--serial`` targets spread over the batch (every k-th), with the
batch's own options (seed i, no time limit, at most 20 restarts), so both solve the
same problems; efficiency is the
batch's rate over (workers × the serial rate), start-up of the workers included.
``--dask`` adds a run on a ``distributed.LocalCluster`` with one single-threaded worker
per core.
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import Executor

import numpy as np

import qpik
from qpik.ik.batch import BATCH_RESTARTS


def _targets(robot: qpik.Robot, count: int) -> np.ndarray:
    rng = np.random.default_rng(0)
    return np.array([robot.fk(rng.uniform(robot.q_min, robot.q_max)) for _ in range(count)])


def _batch(robot: qpik.Robot, targets: np.ndarray, executor: Executor | None) -> tuple[float, float]:
    start = time.perf_counter()
    result = qpik.solve_ik_batch(robot, targets, executor=executor, progress=False)
    return time.perf_counter() - start, float(result.success.mean())


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--robot", default="panda", choices=sorted(qpik.robots.BUILTIN))
    parser.add_argument("--targets", type=int, default=60_000)
    parser.add_argument("--serial", type=int, default=3_000)
    parser.add_argument("--dask", action="store_true")
    args = parser.parse_args()
    robot = qpik.robots.BUILTIN[args.robot]()
    targets = _targets(robot, args.targets)
    workers = os.cpu_count() or 1

    qpik.solve_ik(robot, targets[0])  # compiled once, as a batch's first check does
    sample = range(0, len(targets), max(1, len(targets) // args.serial))  # spread over the batch
    start = time.perf_counter()
    solved = [
        qpik.solve_ik(robot, targets[i], seed=i, timeout=None, restarts=BATCH_RESTARTS).success
        for i in sample
    ]
    serial_rate = len(sample) / (time.perf_counter() - start)

    rows = [("solve_ik, one core", 1, len(sample), len(sample) / serial_rate, float(np.mean(solved)))]
    elapsed, success = _batch(robot, targets, None)
    rows.append(("solve_ik_batch, process pool", workers, len(targets), elapsed, success))
    if args.dask:
        from distributed import Client, LocalCluster

        with (
            LocalCluster(n_workers=workers, threads_per_worker=1, processes=True) as cluster,
            Client(cluster) as client,
        ):
            elapsed, success = _batch(robot, targets, client.get_executor())
            rows.append(("solve_ik_batch, Dask LocalCluster", workers, len(targets), elapsed, success))

    print(f"{robot.name}: batch IK, {len(targets)} targets, {workers} cores")
    print(
        "| run                               | workers | targets |   time s | targets/s "
        "| success % | efficiency |"
    )
    print(
        "|-----------------------------------|---------|---------|----------|-----------|-----------|------------|"
    )
    for name, count, size, seconds, rate_success in rows:
        rate = size / seconds
        efficiency = rate / (count * serial_rate)
        print(
            f"| {name:<33} | {count:>7} | {size:>7} | {seconds:>8.2f} | {rate:>9.0f} | "
            f"{100 * rate_success:>9.2f} | {100 * efficiency:>9.1f}% |"
        )


if __name__ == "__main__":
    main()
