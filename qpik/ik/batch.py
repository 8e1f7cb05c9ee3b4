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

A lost worker does not lose the batch: the chunks already solved are kept, and the
chunks whose worker died (a killed process, a machine gone: the executor says its pool
is broken, or Dask that the worker was killed) are solved again once, on a fresh
process pool (or the same executor, when it still takes work). If they fail again,
:class:`~qpik.BatchError` names the targets left unsolved and carries the rows solved.
The options travel pickled too (constraints included, e.g. a
:class:`~qpik.constraints.CollisionAvoidance`), unpickled once per worker.
"""

from __future__ import annotations

import hashlib
import os
import pickle
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import BrokenExecutor, CancelledError, Executor, Future, ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from qpik._checks import finite_array, integer
from qpik.exceptions import BatchError, InvalidInputError
from qpik.ik.solve import solve_ik
from qpik.robot import Robot

BATCH_RESTARTS = 20
PROGRESS_FROM = 2000  # targets from which a progress bar is shown
_KEPT = 8  # objects a worker keeps unpickled (robots, options), the latest ones


@dataclass(frozen=True)
class BatchResult:
    """One row per target of a batch of M.

    Attributes:
        q (numpy.ndarray): shape ``(M, n)``, rad or m.
        success (numpy.ndarray): shape ``(M,)``, bool.
        position_error (numpy.ndarray): shape ``(M,)``, m.
        orientation_error (numpy.ndarray): shape ``(M,)``, rad.
        iterations (numpy.ndarray): shape ``(M,)``.
    """

    q: np.ndarray
    success: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray
    iterations: np.ndarray


# in a worker: what was unpickled so far (or handed over at its start), by the digest of
# its bytes
_SHARED: dict[bytes, Any] = {}
# a test hook: called in the worker with the first target index of each chunk (a hook that
# kills its own worker stands for a lost machine)
_chunk_hook: Callable[[int], None] | None = None


def _shared(blob: bytes) -> Any:
    """The object pickled as ``blob``, unpickled once per worker (so that a robot's compiled
    functions, and the controllers built for constraints, are built once, not per chunk)."""
    key = hashlib.sha256(blob).digest()
    found = _SHARED.get(key)
    if found is None:
        found = _SHARED[key] = pickle.loads(blob)
        while len(_SHARED) > _KEPT:
            del _SHARED[next(iter(_SHARED))]
    return found


def _hand_over(ready: dict[bytes, Any]) -> None:
    """A worker's start in a pool of the batch's own: the robot and options by the digests
    of their bytes (forked, the batch's own objects, compiled already, not copies)."""
    _SHARED.update(ready)


class _Work:
    """What every chunk of one batch solves with: the robot and the options, pickled as
    they travel to a worker, and in the process that made them the objects themselves (a
    pool of threads solves with them, unpickling nothing)."""

    def __init__(self, robot: Robot, options: dict[str, Any]) -> None:
        self.blobs = (pickle.dumps(robot), pickle.dumps(options))
        self._objects: tuple[Robot, dict[str, Any]] | None = (robot, options)

    def ready(self) -> dict[bytes, Any]:
        """The objects by the digests of their bytes, for :func:`_hand_over`."""
        assert self._objects is not None
        return {hashlib.sha256(b).digest(): o for b, o in zip(self.blobs, self._objects, strict=True)}

    def __getstate__(self) -> dict[str, Any]:
        return {"blobs": self.blobs}  # a worker gets the bytes alone

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.blobs, self._objects = state["blobs"], None

    def __call__(
        self, targets: np.ndarray, first: int, seed: int | None, hook: Callable[[int], None] | None = None
    ) -> np.ndarray:
        """Rows [q..., success, position error, orientation error, iterations] for targets
        ``first``, ``first + 1``, …"""
        if hook is not None:
            hook(first)
        robot, options = self._objects or (_shared(self.blobs[0]), _shared(self.blobs[1]))
        return _solved_rows(robot, options, targets, first, seed)


def _solved_rows(
    robot: Robot, options: dict[str, Any], targets: np.ndarray, first: int, seed: int | None
) -> np.ndarray:
    """:meth:`_Work.__call__`'s rows, target ``first + i`` solved with the seed ``seed + first + i``."""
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
    options are :func:`qpik.solve_ik`'s (``constraints`` with every method that takes
    them). ``chunk_size`` defaults to M split in four chunks per worker (at most 500
    targets each); a progress bar (tqdm) shows for large batches unless
    ``progress=False``.

    Args:
        robot: the robot (pickled to the workers).
        targets: the target poses, shape ``(M, 4, 4)`` (m).
        frame, q0, method, position_only, tol, timeout, restarts, constraints: as for
            :func:`qpik.solve_ik` (``timeout`` in s, per target).
        seed: the seed of the random restarts (each target's solve is reproducible).
        executor: a :class:`concurrent.futures.Executor` (local processes, Dask, Ray), or
            None for a local process pool.
        chunk_size: targets per task sent to a worker.
        progress: show a progress bar for large batches.

    Returns:
        BatchResult: one row per target.

    Raises:
        InvalidInputError: targets not of shape ``(M, 4, 4)`` or not finite, or an option
            :func:`qpik.solve_ik` refuses.
        BatchError: workers were lost twice.
    """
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
    workers = os.cpu_count() or 1
    size = integer(chunk_size or max(1, min(500, -(-M // (4 * workers)))), "chunk_size", 1)
    starts = list(range(0, M, size))
    work = _Work(robot, options)
    solved = _solve_chunks(executor, starts, work, poses, size, seed, progress and M >= PROGRESS_FROM)
    return _collected(solved, starts, size, M, robot.n)


def _collected(solved: dict[int, np.ndarray], starts: list[int], size: int, M: int, n: int) -> BatchResult:
    """The rows of the chunks solved (by their first index) as one result, or a
    :class:`~qpik.BatchError` carrying it when chunks are missing."""
    data = np.full((M, n + 4), np.nan)
    data[:, n], data[:, n + 3] = 0.0, 0.0
    for first, rows in solved.items():
        data[first : first + len(rows)] = rows
    result = BatchResult(
        data[:, :n], data[:, n] > 0.5, data[:, n + 1], data[:, n + 2], data[:, n + 3].astype(int)
    )
    lost = [first for first in starts if first not in solved]
    if lost:
        unsolved = np.concatenate([np.arange(first, min(first + size, M)) for first in lost])
        raise BatchError(
            f"solve_ik_batch lost its workers twice: targets {_ranges(unsolved)} ({unsolved.size} of "
            f"{M}) are unsolved; the error's results hold the {M - unsolved.size} solved",
            unsolved,
            result,
        )
    return result


def _solve_chunks(
    executor: Executor | None,
    starts: list[int],
    work: _Work,
    poses: np.ndarray,
    size: int,
    seed: int | None,
    bar: bool,
) -> dict[int, np.ndarray]:
    """The rows of each chunk solved, by its first index: every chunk on ``executor`` (a
    process pool of our own when None, its workers handed the batch's robot and options as
    they start), then the chunks whose worker was lost once more, on a fresh pool (or the
    same executor while it takes work)."""
    solved: dict[int, np.ndarray] = {}
    meter = _meter(len(poses)) if bar else None
    pending = starts
    try:
        for again in (False, True):
            own = executor is None or (again and _broken(executor))
            pool: Executor = (
                ProcessPoolExecutor(os.cpu_count() or 1, initializer=_hand_over, initargs=(work.ready(),))
                if own
                else executor  # type: ignore[assignment]
            )
            chunks = {first: poses[first : first + size] for first in pending}
            try:
                pending = _round(pool, chunks, work, seed, solved, meter)
            finally:
                if own:
                    pool.shutdown(wait=True, cancel_futures=True)
            if not pending:
                break
    finally:
        if meter is not None:
            meter.close()
    return solved


def _round(
    pool: Executor,
    chunks: dict[int, np.ndarray],
    work: _Work,
    seed: int | None,
    solved: dict[int, np.ndarray],
    meter: Any,
) -> list[int]:
    """Submit every chunk to ``pool`` and write the rows of those solved into ``solved`` (in
    order, for the progress bar); the first indices of the chunks whose worker was lost."""
    futures = {first: _submit(pool, work, targets, first, seed) for first, targets in chunks.items()}
    lost = []
    for first, future in futures.items():
        rows = _result(future)
        if rows is None:
            lost.append(first)
            continue
        solved[first] = rows
        if meter is not None:
            meter.update(len(rows))
    return lost


def _submit(
    pool: Executor, work: _Work, targets: np.ndarray, first: int, seed: int | None
) -> Future[np.ndarray] | BaseException:
    """The chunk's future, or what the executor raised instead (a broken pool)."""
    try:
        return pool.submit(work, targets, first, seed, _chunk_hook)
    except (BrokenExecutor, RuntimeError) as exc:  # broken, or shut down
        return exc


def _result(future: Future[np.ndarray] | BaseException) -> np.ndarray | None:
    """The chunk's rows, or None when its worker was lost (any other failure is raised)."""
    if isinstance(future, BaseException):
        return None
    try:
        return future.result()
    except (BrokenExecutor, CancelledError):
        return None
    except Exception as exc:
        if type(exc).__name__ == "KilledWorker":  # Dask's word for a lost worker
            return None
        raise


def _broken(executor: Executor) -> bool:
    """Whether ``executor`` (a process pool, say) no longer takes work."""
    return bool(getattr(executor, "_broken", False) or getattr(executor, "_shutdown_thread", False))


def _meter(total: int) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, unit="target")


def _ranges(indices: Iterable[int]) -> str:
    """``0–9, 20–29``: runs of consecutive indices."""
    runs: list[list[int]] = []
    for i in indices:
        if runs and i == runs[-1][1] + 1:
            runs[-1][1] = i
        else:
            runs.append([i, i])
    return ", ".join(f"{a}–{b}" if a != b else f"{a}" for a, b in runs)
