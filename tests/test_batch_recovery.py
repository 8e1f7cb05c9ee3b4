"""An IK batch survives a lost worker: a test hook kills the worker that takes a chosen chunk
(as a lost machine would), and the batch either answers as the serial solves do (the chunk
solved again on a fresh pool) or names exactly the targets left unsolved."""

from __future__ import annotations

import os
import signal
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import qpik
from qpik.ik import batch

CHUNK = 10
TARGETS = 60


def _targets(robot: qpik.Robot, count: int) -> np.ndarray:
    rng = np.random.default_rng(5)
    return np.array([robot.fk(rng.uniform(robot.q_min, robot.q_max)) for _ in range(count)])


def _serial(robot: qpik.Robot, targets: np.ndarray) -> np.ndarray:
    return np.array(
        [qpik.solve_ik(robot, T, seed=i, timeout=None, restarts=20).q for i, T in enumerate(targets)]
    )


class _KillWorker:
    """Kill the worker that takes the chunk starting at ``first`` (SIGKILL to itself): every
    time, or only while ``once`` does not exist yet (then it is made)."""

    def __init__(self, first: int, once: Path | None = None) -> None:
        self.first, self.once = first, once

    def __call__(self, first: int) -> None:
        if first != self.first:
            return
        if self.once is not None:
            if self.once.exists():
                return
            self.once.write_text("killed")
        os.kill(os.getpid(), signal.SIGKILL)


@pytest.fixture
def hook(monkeypatch: pytest.MonkeyPatch) -> Iterator[pytest.MonkeyPatch]:
    yield monkeypatch
    assert batch._SHARED == {}  # nothing of the batch is left behind in this process


@pytest.fixture(scope="module")
def robot() -> qpik.Robot:
    return qpik.robots.ur5e()


@pytest.fixture(scope="module")
def targets(robot: qpik.Robot) -> np.ndarray:
    return _targets(robot, TARGETS)


@pytest.fixture(scope="module")
def serial(robot: qpik.Robot, targets: np.ndarray) -> np.ndarray:
    return _serial(robot, targets)


def test_a_chunk_whose_worker_died_is_solved_again_on_a_fresh_pool(
    hook: pytest.MonkeyPatch, robot: qpik.Robot, targets: np.ndarray, serial: np.ndarray, tmp_path: Path
) -> None:
    marker = tmp_path / "killed-once"
    hook.setattr(batch, "_chunk_hook", _KillWorker(20, once=marker))
    result = qpik.solve_ik_batch(robot, targets, chunk_size=CHUNK, progress=False)
    assert marker.exists()  # a worker did die
    np.testing.assert_array_equal(result.q, serial)
    assert result.success.all()


def test_a_chunk_lost_twice_is_named_and_the_rest_kept(
    hook: pytest.MonkeyPatch, robot: qpik.Robot, targets: np.ndarray, serial: np.ndarray
) -> None:
    hook.setattr(batch, "_chunk_hook", _KillWorker(30))  # every worker that takes 30-39 dies
    with pytest.raises(qpik.BatchError) as caught:
        qpik.solve_ik_batch(robot, targets, chunk_size=CHUNK, progress=False)
    error = caught.value
    unsolved = set(error.unsolved.tolist())
    assert set(range(30, 40)) <= unsolved  # the chunk that kills its worker is never solved
    assert unsolved == set(np.flatnonzero(~error.results.success).tolist())
    assert all(first in unsolved for first in unsolved if first % CHUNK == 0)  # whole chunks
    solved = np.array(sorted(set(range(TARGETS)) - unsolved))
    assert solved.size > 0  # the chunks finished before the worker died were kept
    np.testing.assert_array_equal(error.results.q[solved], serial[solved])
    assert np.isnan(error.results.q[sorted(unsolved)]).all()
    assert f"({len(unsolved)} of {TARGETS}) are unsolved" in str(error)


def test_a_users_pool_that_breaks_is_replaced_for_the_retry(
    hook: pytest.MonkeyPatch, robot: qpik.Robot, targets: np.ndarray, serial: np.ndarray, tmp_path: Path
) -> None:
    from concurrent.futures import ProcessPoolExecutor

    hook.setattr(batch, "_chunk_hook", _KillWorker(0, once=tmp_path / "once"))
    with ProcessPoolExecutor(2) as pool:
        result = qpik.solve_ik_batch(robot, targets, executor=pool, chunk_size=CHUNK, progress=False)
    np.testing.assert_array_equal(result.q, serial)


def test_a_failure_inside_a_chunk_is_raised_as_it_is(hook: pytest.MonkeyPatch, robot: qpik.Robot) -> None:
    def fail(first: int) -> None:
        raise qpik.SolverError(f"chunk {first} cannot go on")

    hook.setattr(batch, "_chunk_hook", fail)
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(2) as pool, pytest.raises(qpik.SolverError, match="cannot go on"):
        qpik.solve_ik_batch(robot, _targets(robot, 4), executor=pool, chunk_size=2, progress=False)
