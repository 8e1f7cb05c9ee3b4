"""The thread model: kinematics from any number of threads, controllers one step at a time.

Runs that could crash the interpreter (a controller stepped by two threads) run in a
subprocess, so that a crash fails the test instead of the suite.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
import threading
from collections.abc import Callable, Iterator

import numpy as np
import pytest

import qpik
from tests.conftest import random_q

THREADS = 4
CALLS = 20_000


@pytest.fixture
def frequent_switches() -> Iterator[None]:
    """Threads switch every microsecond, so that calls interleave as much as they can."""
    previous = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    yield
    sys.setswitchinterval(previous)


def _in_threads(work: Callable[[int], None]) -> None:
    """Run ``work(k)`` for k in 0..THREADS-1, each in its own thread; re-raise the first failure."""
    failures: list[BaseException] = []

    def run(k: int) -> None:
        try:
            work(k)
        except BaseException as exc:  # reported in the main thread
            failures.append(exc)

    threads = [threading.Thread(target=run, args=(k,)) for k in range(THREADS)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    if failures:
        raise failures[0]


@pytest.mark.parametrize("method", ["fk", "jacobian", "fk_jacobian"])
def test_kinematics_from_four_threads_equal_the_single_thread_results(
    method: str, frequent_switches: None
) -> None:
    robot = qpik.robots.panda()
    rng = np.random.default_rng(7)
    distinct = 200  # each thread cycles through its own 200 configurations
    qs = [np.array([random_q(robot, rng) for _ in range(distinct)]) for _ in range(THREADS)]
    call = getattr(robot, method)
    expected = [[call(q) for q in block] for block in qs]
    wrong = [0] * THREADS

    def work(k: int) -> None:
        block, answers = qs[k], expected[k]
        for i in range(CALLS):
            got = call(block[i % distinct])
            want = answers[i % distinct]
            same = (
                all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))
                if method == "fk_jacobian"
                else np.array_equal(got, want)
            )
            wrong[k] += not same

    _in_threads(work)
    assert wrong == [0] * THREADS


def test_distances_from_four_threads_equal_the_single_thread_results(frequent_switches: None) -> None:
    from qpik.collision import Box, Obstacle, PairDistances, distances

    robot = qpik.robots.panda()
    box = Obstacle(Box([0.1, 0.3, 0.3]), pose=qpik.spatial.translation([0.5, 0.0, 0.3]))
    measure = PairDistances(robot, [box])
    rng = np.random.default_rng(8)
    qs = [np.array([random_q(robot, rng) for _ in range(150)]) for _ in range(THREADS)]
    expected = [[measure.values(q) for q in block] for block in qs]
    first = [distances(robot, q, [box])[0].distance for q in qs[0][:1]]
    wrong = [0] * THREADS

    def work(k: int) -> None:
        for q, values in zip(qs[k], expected[k], strict=True):
            wrong[k] += not np.array_equal(measure.values(q), values)
        for q, value in zip(qs[0][:1], first, strict=True):  # built anew in every thread at once
            wrong[k] += distances(robot, q, [box])[0].distance != value

    _in_threads(work)
    assert wrong == [0] * THREADS


def test_threads_that_ask_for_new_frames_at_once_share_one_compiled_function(
    frequent_switches: None,
) -> None:
    robot = qpik.robots.ur5e()
    q = robot.q_neutral + 0.2
    frames = robot.frame_names
    expected = {frame: qpik.robots.ur5e().fk(q, frame) for frame in frames}
    results: dict[tuple[int, str], np.ndarray] = {}

    def work(k: int) -> None:
        for frame in frames[k::2] + frames:
            results[(k, frame)] = robot.fk(q, frame)

    _in_threads(work)
    assert all(np.array_equal(T, expected[frame]) for (_, frame), T in results.items())
    # private on purpose: how many functions were compiled is what this test is about, and
    # no public attribute counts them
    assert set(robot._prototypes) == set(frames)  # one compiled evaluator per frame


def test_another_thread_gets_buffers_of_its_own_on_the_same_compiled_code() -> None:
    # private on purpose: which buffers and which compiled code each thread's evaluator
    # holds is the thread model's inside, which no public attribute shows
    robot = qpik.robots.planar_2link()
    owner_T = robot.fk([0.3, 0.4])
    seen = []

    def work() -> None:
        robot.fk([0.1, 0.2])
        seen.append(robot._thread_evaluators()[None])

    worker = threading.Thread(target=work)
    worker.start()
    worker.join()
    owner = robot._evaluators[None]
    assert seen[0] is not owner
    assert seen[0].run._runner is owner.run._runner  # nothing compiled or loaded again
    assert not np.shares_memory(seen[0].q, owner.q) and not np.shares_memory(seen[0].pose, owner.pose)
    assert np.array_equal(robot.fk([0.3, 0.4]), owner_T)


_TWO_THREADS_STEP_ONE_CONTROLLER = """
import sys, threading
import numpy as np
import qpik

sys.setswitchinterval(1e-6)
robot = qpik.robots.panda()
track = qpik.tasks.FrameTask()
track.set_target(robot.fk(robot.q_neutral + 0.05))
posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-2, priority=1)
controller = qpik.Controller(robot, [track, posture], [qpik.constraints.JointPositionLimits(),
                                                      qpik.constraints.JointVelocityLimits()])
q = robot.q_neutral.copy()
reference = controller.step(q, 0.01)
outcomes = {"ok": 0, "busy": 0, "wrong": 0, "other": []}

def work():
    for _ in range(4000):
        try:
            qd = controller.step(q, 0.01)
        except qpik.ConcurrentUseError:
            outcomes["busy"] += 1
        except Exception as exc:
            outcomes["other"].append(repr(exc))
        else:
            outcomes["ok"] += 1
            outcomes["wrong"] += not np.allclose(qd, reference, rtol=0, atol=1e-9)

threads = [threading.Thread(target=work) for _ in range(2)]
for thread in threads:
    thread.start()
for thread in threads:
    thread.join()
print(outcomes["ok"], outcomes["busy"], outcomes["wrong"], outcomes["other"][:3])
"""


@pytest.mark.parametrize("kind", ["controller", "mpc"])
def test_a_second_thread_stepping_a_busy_controller_is_told_so(kind: str) -> None:
    script = _TWO_THREADS_STEP_ONE_CONTROLLER
    if kind == "mpc":
        script = script.replace(
            "controller = qpik.Controller(robot, [track, posture],",
            "controller = qpik.MPC(robot, [track, posture], horizon=5, dt=0.01, constraints=",
        ).replace("controller.step(q, 0.01)", "controller.step(q)")
        script = script.replace("range(4000)", "range(300)").replace(
            'outcomes["wrong"] += not np.allclose(qd, reference, rtol=0, atol=1e-9)', "pass"
        )  # an MPC's answer depends on its plan: the refused steps must leave its clock alone
        script += "assert abs(controller.time - 0.01 * (outcomes['ok'] + 1)) < 1e-9, controller.time\n"
    run = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(script)], capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 0, run.stderr[-2000:]
    ok, busy, wrong, *other = run.stdout.strip().split(maxsplit=3)
    assert other == ["[]"], run.stdout
    assert int(wrong) == 0
    assert int(ok) > 0 and int(ok) + int(busy) == (8000 if kind == "controller" else 600)


def test_a_step_handed_back_to_python_keeps_the_token_until_it_ends() -> None:
    """The interleaving a thread switch can make, made deterministic (it calls the private
    extension function and reads the token for that): when the one native call stops for
    the Python step to go on from (here at a NaN in q, which the Python step then names),
    the call has already taken the token, so another thread's step is refused and cannot
    write its q over the problem before the Python step reads it. (Before, the call left
    the token in place, and a second thread's step between the call and the token's take
    gave the first thread the second's answer, about once in 3,000 steps.)"""
    controller, twin = _panda(), _panda()
    q = controller.robot.q_neutral.copy()
    for _ in range(3):
        controller.step(q, 0.01)
        twin.step(q, 0.01)
    assert controller._fast_ready  # the extension call runs this controller's steps
    bad = q.copy()
    bad[2] = np.nan
    status = controller._fast(controller._fast_block, controller._idle, bad, 0.01)  # type: ignore[misc]
    assert status.__class__ is int and status and controller._idle == []  # stopped, token taken
    with pytest.raises(qpik.ConcurrentUseError):
        controller.step(q, 0.01)  # another thread's step, refused
    assert np.array_equal(controller.problem.q, bad, equal_nan=True)  # nothing written over it
    try:
        with pytest.raises(qpik.InvalidInputError, match="q"):
            controller._step(bad, 0.01, status)
    finally:
        controller._idle.append(True)
    np.testing.assert_allclose(controller.step(q, 0.01), twin.step(q, 0.01), rtol=0.0, atol=1e-12)


def _panda() -> qpik.Controller:
    """The Panda's hand reaching 5 cm off its neutral pose, the posture at priority 1."""
    robot = qpik.robots.panda()
    track = qpik.tasks.FrameTask()
    track.set_target(robot.fk(robot.q_neutral + 0.05))
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-2, priority=1)
    limits = [qpik.constraints.JointPositionLimits(), qpik.constraints.JointVelocityLimits()]
    return qpik.Controller(robot, [track, posture], limits)
