"""qpik.export writes a C library that steps as Controller.step does: built with the system
compiler, 10,000 steps of the circle and the obstacle demos from C (ctypes) give the same
command to 1e-12 and the same statuses on faults, a step allocates nothing, and two
workspaces of different robots stepped in turn give what each gives alone."""

from __future__ import annotations

import ctypes
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import qpik
from qpik import constraints as qc
from qpik import spatial
from qpik.demos.circle import circle
from qpik.demos.obstacle import TARGETS, obstacle_scene
from qpik.standalone import build, owner_names
from tests.conftest import requires_compiler
from tests.exported import Exported

pytestmark = requires_compiler
DT = 0.01
Scene = Callable[[], tuple[qpik.Controller, Callable[[int], list]]]  # controller, set step k's targets


def _circle(robot: qpik.Robot) -> Scene:
    center = robot.fk(robot.q_neutral)[:3, 3] - np.array([0.1, 0.0, 0.0])

    def build() -> tuple[qpik.Controller, Callable[[int], list]]:
        track = qpik.tasks.PositionTask(gain=20.0)
        posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1.0, gain=2.0, priority=1)
        limits = [qc.JointPositionLimits(), qc.JointVelocityLimits()]
        controller = qpik.Controller(robot, [track, posture], limits)

        def aim(k: int) -> list:
            track.set_target(*circle(center, 0.1, 4.0, k * DT))
            return [track]

        return controller, aim

    return build


def _obstacle() -> Scene:
    def build() -> tuple[qpik.Controller, Callable[[int], list]]:
        scene = obstacle_scene()

        def aim(k: int) -> list:
            scene.hand.set_target(scene.target(k // 500 % len(TARGETS)))
            return [scene.hand]

        return scene.controller, aim

    return build


def _faults() -> Scene:
    """An arm driven fast towards its limits that brakes at 1 rad/s² too late."""
    robot = qpik.robots.ur5e()

    def build() -> tuple[qpik.Controller, Callable[[int], list]]:
        posture = qpik.tasks.PostureTask(robot.q_max + 1.0, weight=1.0)
        limits = [qc.JointPositionLimits(), qc.JointAccelerationLimits(1.0, braking=False)]
        return qpik.Controller(robot, [posture], limits), lambda k: []

    return build


def _levels() -> Scene:
    """Three strict levels (a frame task, the posture, damping) under joint limits with
    braking at 5 rad/s², the target jumping every 100 steps, some out of reach (the frozen
    rows change rank there: the library's workspace for the new count of rows and
    Python's fresh one start alike)."""
    robot = qpik.robots.panda()
    rng = np.random.default_rng(5)
    start = robot.fk(robot.q_neutral)
    targets = [start @ spatial.translation(rng.normal(0.0, 0.15, 3)) for _ in range(30)]

    def build() -> tuple[qpik.Controller, Callable[[int], list]]:
        hand = qpik.tasks.FrameTask(orientation_weight=0.5)
        posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-2, priority=1)
        damping = qpik.tasks.DampingTask(weight=1e-3, priority=2)
        limits = [qc.JointPositionLimits(), qc.JointVelocityLimits(), qc.JointAccelerationLimits(5.0)]
        controller = qpik.Controller(robot, [hand, posture, damping], limits)

        def aim(k: int) -> list:
            hand.set_target(targets[k // 100 % len(targets)])
            return [hand]

        return controller, aim

    return build


@pytest.fixture(scope="module")
def daqp(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """An export's folder (the circle's) and DAQP's object, compiled once."""
    folder = tmp_path_factory.mktemp("circle")
    qpik.export(_circle(qpik.robots.ur5e())()[0], folder, name="circle")
    return folder, build.daqp_object(folder, tmp_path_factory.mktemp("daqp") / "daqp.o")


@pytest.fixture(scope="module")
def built(daqp: tuple[Path, Path], tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], Path]:
    """The library of a scene by name, exported and linked once."""
    scenes = {"obstacle": _obstacle(), "faults": _faults(), "levels": _levels()}
    made = {"circle": build.shared(daqp[0], daqp[0] / "library.so", daqp[1])}

    def library(name: str) -> Path:
        if name not in made:
            folder = tmp_path_factory.mktemp(name)
            qpik.export(scenes[name]()[0], folder, name=name)
            made[name] = build.shared(folder, folder / "library.so", daqp[1])
        return made[name]

    return library


def _lockstep(scene: Scene, library: Path, name: str, robot: qpik.Robot, steps: int) -> None:
    controller, aim = scene()
    reference, aim_reference = scene()
    exported = Exported(library, name, controller)
    q = robot.q_neutral.copy()
    for k in range(steps):
        for owner in aim(k):
            exported.copy_parameters(owner)
        aim_reference(k)
        q = exported.step_alike(reference, q, DT, f"step {k}")
    exported.release()


def test_the_circle_demo_steps_from_c_as_in_python(built: Callable[[str], Path]) -> None:
    _lockstep(_circle(qpik.robots.ur5e()), built("circle"), "circle", qpik.robots.ur5e(), 10_000)


def test_the_obstacle_demo_steps_from_c_as_in_python(built: Callable[[str], Path]) -> None:
    _lockstep(_obstacle(), built("obstacle"), "obstacle", qpik.robots.panda(), 10_000)


def test_three_levels_under_braking_limits_step_from_c_as_in_python(built: Callable[[str], Path]) -> None:
    _lockstep(_levels(), built("levels"), "levels", qpik.robots.panda(), 3000)


def test_a_library_exported_after_steps_starts_as_a_fresh_controller(
    daqp: tuple[Path, Path], tmp_path: Path
) -> None:
    """Exported from a controller that has stepped (its last command and its packer's grown
    capacity are its own state, not the parts'), the library starts as a new controller of
    the same parts does: the acceleration limits from rest."""
    robot = qpik.robots.panda()
    stepped, aim = _levels()()
    q = robot.q_neutral.copy()
    for k in range(150):
        aim(k)
        q = robot.integrate(q, stepped.step(q, DT), DT)
    assert np.any(stepped.problem.qd_prev != 0.0)
    qpik.export(stepped, tmp_path, name="stepped")
    library = build.shared(tmp_path, tmp_path / "library.so", daqp[1])
    _lockstep(_levels(), library, "stepped", robot, 300)


def test_faults_give_the_statuses_of_the_errors(built: Callable[[str], Path]) -> None:
    """Infeasible limits are INFEASIBLE (2) where Python raises InfeasibleError, a NaN q
    INVALID_INPUT (1) for InvalidInputError; both step on alike afterwards."""
    robot = qpik.robots.ur5e()
    controller, _ = _faults()()
    reference, _ = _faults()()
    exported = Exported(built("faults"), "faults", controller)
    q = robot.q_neutral.copy()

    def alike(steps: int) -> None:
        nonlocal q
        for _ in range(steps):
            q = exported.step_alike(reference, q, DT)

    alike(20)
    at_limit = robot.q_max - 1e-4
    with pytest.raises(qpik.InfeasibleError):
        reference.step(at_limit, DT)
    assert exported.step(at_limit, DT) == 2
    nan = q.copy()
    nan[1] = np.nan
    with pytest.raises(qpik.InvalidInputError):
        reference.step(nan, DT)
    assert exported.step(nan, DT) == 1
    assert exported.step(q, 0.0) == 1  # dt must be > 0, as Controller.step says
    alike(20)


def test_two_workspaces_of_different_robots_step_in_turn_as_alone(built: Callable[[str], Path]) -> None:
    ur5e, panda = qpik.robots.ur5e(), qpik.robots.panda()
    scenes = [
        (_circle(ur5e), built("circle"), "circle", ur5e),
        (_obstacle(), built("obstacle"), "obstacle", panda),
    ]
    alone: list[list[np.ndarray]] = []
    for scene, library, name, robot in scenes:  # each alone
        controller, aim = scene()
        exported = Exported(library, name, controller)
        q, run = robot.q_neutral.copy(), []
        for k in range(300):
            for owner in aim(k):
                exported.copy_parameters(owner)
            assert exported.step(q, DT) == 0
            run.append(exported.qd.copy())
            q = robot.integrate(q, exported.qd, DT)
        alone.append(run)
        exported.release()
    pairs = []
    for scene, library, name, robot in scenes:
        controller, aim = scene()
        pairs.append((Exported(library, name, controller), aim, robot, robot.q_neutral.copy()))
    for k in range(300):  # in turn
        for i, (exported, aim, robot, q) in enumerate(pairs):
            for owner in aim(k):
                exported.copy_parameters(owner)
            assert exported.step(q, DT) == 0
            np.testing.assert_array_equal(exported.qd, alone[i][k])
            q[...] = robot.integrate(q, exported.qd, DT)


def test_a_new_obstacle_pose_without_its_twist_is_refused(built: Callable[[str], Path]) -> None:
    """The library estimates no twist from poses (Controller.step does): a step after an
    obstacle's pose changed without a twist written after it is INVALID_INPUT and changes
    nothing; with the twist written (zeros for a jump), or the same pose written again, it
    steps."""
    controller, aim = _obstacle()()
    exported = Exported(built("obstacle"), "obstacle", controller)
    box = next(owner for owner in controller.problem.owners if isinstance(owner, qpik.collision.Obstacle))
    robot = controller.robot
    q = robot.q_neutral.copy()
    for owner in aim(0):
        exported.copy_parameters(owner)
    assert exported.step(q, DT) == 0
    first = exported.qd.copy()
    exported.copy_parameters(box)  # the same pose: no move
    assert exported.step(q, DT) == 0
    pose = box.pose
    pose[0, 3] += 0.05
    box.set_pose(pose)
    exported.copy_parameters(box)  # pose, then twist
    assert exported.step(q, DT) == 0
    pose[0, 3] += 0.05

    def write(parameter: str, value: np.ndarray) -> int:
        return exported.write("collision_avoidance_2_box", parameter, value)

    assert write("pose", pose) == 0
    exported.qd[:] = np.nan
    assert exported.step(q, DT) == 1 and np.all(np.isnan(exported.qd))
    assert write("twist", np.zeros(6)) == 0
    assert exported.step(q, DT) == 0 and np.all(np.isfinite(exported.qd)) and first.shape == exported.qd.shape


def test_init_checked_refuses_a_block_too_small(built: Callable[[str], Path]) -> None:
    """NAME_init_checked(ws, size) writes nothing into a block smaller than the workspace and
    says INVALID_INPUT; into one large enough it is NAME_init, within the workspace."""
    library = ctypes.CDLL(str(built("circle")))
    library.circle_workspace_size.restype = ctypes.c_size_t
    library.circle_init_checked.argtypes = [ctypes.c_void_p, ctypes.c_size_t]
    size = library.circle_workspace_size()
    block = ctypes.create_string_buffer(b"\xab" * (size + 64), size + 64)
    assert library.circle_init_checked(block, size - 1) == 1
    assert block.raw == b"\xab" * (size + 64)
    assert library.circle_init_checked(None, size) == 1
    assert library.circle_init_checked(block, size) == 0
    assert block.raw[size:] == b"\xab" * 64
    library.circle_release(block)


def test_the_header_says_what_the_library_does_not_do(built: Callable[[str], Path]) -> None:
    """An obstacle's pose setter says that the library estimates no twist; the step, that
    rows Python would soften are INFEASIBLE."""
    header = (built("obstacle").parent / "obstacle.h").read_text()
    pose = header.index("collision_avoidance_2_box.parameters['pose']")
    assert "does not estimate the obstacle's twist" in header[pose : header.index("*/", pose)]
    assert "softens or relaxes collision rows" in header


def test_a_step_allocates_nothing(daqp: tuple[Path, Path], tmp_path: Path) -> None:
    """malloc, calloc, realloc and free wrapped around 2000 steps of the circle's library
    (linked statically into a small C main, exported with its target kept, since the main
    writes none): not one call."""
    robot = qpik.robots.ur5e()
    controller, aim = _circle(robot)()
    aim(0)
    qpik.export(controller, tmp_path, name="circle", keep_targets=True)
    harness = Path(__file__).parent / "native" / "count_allocations.c"
    wrap = ["-Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc,--wrap=free"]
    counter = build.program(tmp_path, "circle", harness, tmp_path / "count", daqp[1], wrap)
    q = robot.q_neutral
    arguments = [str(counter), "2000", str(q.size), *map(repr, q)]
    allocations, status = map(
        int, subprocess.run(arguments, capture_output=True, text=True, check=True).stdout.split()
    )
    assert status == 0 and allocations == 0


def test_what_cannot_export_is_refused_by_name(tmp_path: Path) -> None:
    robot = qpik.robots.ur5e()
    posture = qpik.tasks.PostureTask(robot.q_neutral)
    for controller, words in (
        (qpik.Controller(robot, [posture], solver="osqp"), "DAQP"),
        (qpik.Controller(robot, [posture], on_infeasible="relax"), "relax"),
    ):
        with pytest.raises(qpik.ExportError, match=words):
            qpik.export(controller, tmp_path)
    with pytest.raises(qpik.ExportError, match="identifier"):
        qpik.export(qpik.Controller(robot, [posture]), tmp_path, name="not a name")


def test_owners_are_named_by_their_name_or_their_class_and_index(tmp_path: Path) -> None:
    robot = qpik.robots.ur5e()
    hand = qpik.tasks.FrameTask(name="hand")
    posture = qpik.tasks.PostureTask(robot.q_neutral, priority=1)
    limits = [qc.JointPositionLimits(), qc.JointVelocityLimits()]
    controller = qpik.Controller(robot, [hand, posture], limits)
    names = owner_names(controller)
    assert [names[id(x)] for x in (hand, posture, *limits)] == [
        "hand",
        "posture_task_1",
        "joint_position_limits_0",
        "joint_velocity_limits_1",
    ]
    qpik.export(controller, tmp_path, name="named")
    header = (tmp_path / "named.h").read_text()
    assert "named_set_hand_target(named_workspace *ws, const double *value)" in header
    assert "named_set_posture_task_1_weight" in header
    with pytest.raises(qpik.InvalidInputError, match="C identifier"):
        qpik.tasks.FrameTask(name="the hand")
