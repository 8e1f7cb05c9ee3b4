"""``qpik.solve_ik_batch``: many IK targets at once, over any ``concurrent.futures`` executor.

The targets are cut into chunks; each chunk is one task that solves its targets with
:func:`qpik.solve_ik` in a worker (the robot travels pickled as its model, and the
worker loads its compiled functions from the disk cache). Locally the default is a
process pool over the machine's cores; any ``concurrent.futures.Executor`` works the
same way, so the call runs on a Dask cluster::

    from distributed import Client
    with Client("scheduler:8786") as client:       # or Client(LocalCluster(...))
        batch = qpik.solve_ik_batch(robot, targets, executor=client.get_executor())

or on Ray (``ray.util.multiprocessing.Pool`` is not an Executor; wrap
``ray.remote`` tasks in one, or use Ray's ``concurrent.futures`` adapter). Target i is
solved with the seed ``seed + i`` and, by default, without a time limit and with at
most 20 restarts, so a batch gives the same answers as the same solves run one by one,
on any machine and any number of workers.
"""

from __future__ import annotations

import hashlib
import os
import pickle
from collections.abc import Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from qpik._checks import finite_array
from qpik.exceptions import InvalidInputError
from qpik.ik.solve import solve_ik
from qpik.robot import Robot

BATCH_RESTARTS = 20
PROGRESS_FROM = 2000  # targets from which a progress bar is shown


@dataclass(frozen=True)
class BatchResult:
    """One row per target: ``q`` (M, n), ``success``, ``position_error``,
    ``orientation_error``, ``iterations`` (M each)."""

    q: np.ndarray
    success: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray
    iterations: np.ndarray


_ROBOTS: dict[bytes, Robot] = {}  # in a worker: the robots unpickled so far, by their bytes' digest


def _chunk(
    model: bytes, targets: np.ndarray, first: int, seed: int | None, options: dict[str, Any]
) -> np.ndarray:
    """Rows [q..., success, position error, orientation error, iterations] for targets
    ``first``, ``first + 1``, … of the robot pickled as ``model`` (unpickled once per
    worker, so that its compiled functions are built once, not once per chunk)."""
    key = hashlib.sha256(model).digest()
    robot = _ROBOTS.get(key)
    if robot is None:
        robot = _ROBOTS[key] = pickle.loads(model)
    n = robot.n
    rows = np.empty((len(targets), n + 4))
    for i, T in enumerate(targets):
        r = solve_ik(robot, T, seed=None if seed is None else seed + first + i, **options)
        row = rows[i]
        row[:n] = r.q
        row[n], row[n + 1], row[n + 2], row[n + 3] = (
            r.success,
            r.position_error,
            r.orientation_error,
            r.iterations,
        )
    return rows


def solve_ik_batch(
    robot: Robot,
    targets: Any,
    frame: str | None = None,
    q0: Any = None,
    method: str = "dls",
    position_only: bool = False,
    tol: float = 1e-5,
    timeout: float | None = None,
    restarts: bool | int = BATCH_RESTARTS,
    seed: int | None = 0,
    executor: Executor | None = None,
    chunk_size: int | None = None,
    progress: bool = True,
    constraints: Sequence[Any] | None = None,
) -> BatchResult:
    """Solve IK for every pose of ``targets`` (M, 4, 4); see the module docstring. The
    options are :func:`qpik.solve_ik`'s. ``chunk_size`` defaults to M split in four
    chunks per worker (at most 500 targets each); a progress bar (tqdm) shows for large
    batches unless ``progress=False``."""
    poses = finite_array(targets, "targets")
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise InvalidInputError(f"targets must be M poses of 4×4, got shape {poses.shape}")
    M = len(poses)
    options = {
        "frame": frame,
        "q0": q0,
        "method": method,
        "position_only": position_only,
        "tol": tol,
        "timeout": timeout,
        "restarts": restarts,
        "constraints": constraints,
    }
    solve_ik(robot, poses[0], **options) if M else None  # bad options fail here, not in a worker
    own = executor is None
    workers = os.cpu_count() or 1
    size = chunk_size or max(1, min(500, -(-M // (4 * workers))))
    if not isinstance(size, int) or size < 1:
        raise InvalidInputError(f"chunk_size must be a positive integer, got {chunk_size!r}")
    model = pickle.dumps(robot)
    key = hashlib.sha256(model).digest()
    # the pool's workers fork from this process after this line, so they find this robot,
    # already compiled, instead of unpickling and loading it (~0.5 s a worker)
    _ROBOTS[key] = robot
    pool: Executor = ProcessPoolExecutor(workers) if own else executor  # type: ignore[assignment]
    try:
        starts = range(0, M, size)
        futures = [pool.submit(_chunk, model, poses[s : s + size], s, seed, options) for s in starts]
        chunks = _gather(futures, M, size, progress and M >= PROGRESS_FROM)
    finally:
        del _ROBOTS[key]
        if own:
            pool.shutdown()
    data = np.vstack(chunks) if chunks else np.zeros((0, robot.n + 4))
    n = robot.n
    return BatchResult(
        data[:, :n], data[:, n] > 0.5, data[:, n + 1], data[:, n + 2], data[:, n + 3].astype(int)
    )


def _gather(futures: list[Any], total: int, size: int, bar: bool) -> list[np.ndarray]:
    """The chunks' rows in order, with a progress bar when asked for."""
    if not bar:
        return [f.result() for f in futures]
    from tqdm import tqdm

    chunks = []
    with tqdm(total=total, unit="target") as meter:
        for f in futures:
            chunks.append(f.result())
            meter.update(len(chunks[-1]))
    return chunks
