"""qpik.solve_ik_batch: the same answers as the solves one by one, locally and on Dask."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import qpik


def _targets(robot: qpik.Robot, count: int) -> np.ndarray:
    rng = np.random.default_rng(2)
    return np.array([robot.fk(rng.uniform(robot.q_min, robot.q_max)) for _ in range(count)])


def _serial(robot: qpik.Robot, targets: np.ndarray) -> np.ndarray:
    return np.array(
        [qpik.solve_ik(robot, T, seed=i, timeout=None, restarts=20).q for i, T in enumerate(targets)]
    )


def test_a_robot_travels_pickled() -> None:
    upper = qpik.robots.panda().q_max.copy()
    upper[0] = 2.0
    robot = qpik.robots.panda().with_limits(q_max=upper)
    copy = pickle.loads(pickle.dumps(robot))
    q = robot.q_neutral + 0.1
    np.testing.assert_array_equal(copy.fk(q), robot.fk(q))
    assert copy.q_max[0] == 2.0 and len(copy.geometry) == len(robot.geometry)


def test_batch_equals_the_serial_solves() -> None:
    robot = qpik.robots.ur5e()
    targets = _targets(robot, 1000)
    batch = qpik.solve_ik_batch(robot, targets, progress=False)
    np.testing.assert_array_equal(batch.q, _serial(robot, targets))
    assert batch.success.mean() > 0.99 and batch.q.shape == (1000, 6) and batch.iterations.min() >= 0


def test_batch_on_a_dask_cluster() -> None:
    distributed = pytest.importorskip("distributed")
    robot = qpik.robots.ur5e()
    targets = _targets(robot, 1000)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        batch = qpik.solve_ik_batch(robot, targets, executor=client.get_executor(), progress=False)
    np.testing.assert_array_equal(batch.q, _serial(robot, targets))


def test_bad_batches_are_named() -> None:
    robot = qpik.robots.ur5e()
    with pytest.raises(qpik.InvalidInputError, match="targets"):
        qpik.solve_ik_batch(robot, np.zeros((3, 3)))
    with pytest.raises(qpik.InvalidInputError, match="restarts"):
        qpik.solve_ik_batch(robot, _targets(robot, 2), restarts=-1)


def test_reachability_map() -> None:
    robot = qpik.robots.planar_2link()  # reaches the disc of radius 2 in its plane
    grid = qpik.reachability(robot, [(-2.4, 2.4), (-0.1, 0.1), (-0.01, 0.01)], resolution=0.4, progress=False)
    assert grid.fraction.shape == (len(grid.x), len(grid.y), len(grid.z)) == (12, 1, 1)
    inside = np.abs(grid.x) < 1.9
    assert np.all(grid.fraction[inside, 0, 0] == 1.0) and np.all(grid.fraction[~inside, 0, 0] == 0.0)
    reached = grid.manipulability[inside, 0, 0]
    assert np.all(np.isfinite(reached)) and np.all(np.isnan(grid.manipulability[~inside, 0, 0]))


def test_large_batches_show_progress(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> None:
    from qpik.ik import batch as module

    monkeypatch.setattr(module, "PROGRESS_FROM", 10)  # "large" for the test
    robot = qpik.robots.ur5e()
    result = qpik.solve_ik_batch(robot, _targets(robot, 40), chunk_size=10)
    assert "target" in capsys.readouterr().err and result.success.all()


def test_unpickled_arrays_take_the_fast_path() -> None:
    """A worker's targets arrive pickled, and an unpickled array's float64 dtype is equal to
    numpy's but not the same object: the identity test sent every target through the slow
    checks (5 µs → 17 µs a target, 73 % → 96 % batch efficiency once fixed)."""
    import pickle

    from qpik._checks import vector_fast

    pose = pickle.loads(pickle.dumps(np.eye(4)))
    assert vector_fast(pose, (4, 4), "target") is pose
