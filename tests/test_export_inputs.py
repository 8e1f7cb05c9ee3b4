"""What an exported library (qpik.export) accepts: the values Python refuses where they are
written (a negative weight, gain or damping, a pose that is not rigid, NaN) are refused by
NAME_set_parameter and the typed setters, writing nothing; and NAME_step refuses to step
while a task that needs a target has none written through the library, as Controller.step
raises "has no target yet"."""

from __future__ import annotations

import copy
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import qpik
from qpik import constraints as qc
from qpik._checks import RIGID_TOL
from qpik.collision import Obstacle
from qpik.parameters import Parametrized
from qpik.standalone import build, owner_names
from qpik.tasks.pose_task import PoseTask
from tests.conftest import requires_compiler
from tests.exported import Exported

pytestmark = requires_compiler
DT = 0.01
ROBOT = qpik.robots.panda()
HAND = ROBOT.fk(ROBOT.q_neutral) @ qpik.spatial.translation([0.1, 0.0, -0.05])
ELBOW = ROBOT.fk(ROBOT.q_neutral, "link4")[:3, 3] + 0.02


def _scene(targets: bool) -> qpik.Controller:
    """Every kind of parameter: two pose tasks (targets), a posture, a drift correction (a
    reference), manipulability (a gain > 0), collision avoidance with a box (a pose)."""
    q = ROBOT.q_neutral
    hand = qpik.tasks.FrameTask(orientation_weight=0.5)
    elbow = qpik.tasks.PositionTask("link4", weight=0.1, priority=1)
    posture = qpik.tasks.PostureTask(q, weight=1e-2, priority=1)
    drift = qpik.tasks.DriftCorrectionTask(1e-4, priority=1)
    drift.set_reference(q)
    manipulability = qpik.tasks.ManipulabilityTask(weight=1e-3, priority=1)
    box = Obstacle(qpik.collision.Box([0.1, 0.1, 0.1]), pose=qpik.spatial.translation([0.5, 0.3, 0.3]))
    limits = [qc.JointPositionLimits(), qc.JointVelocityLimits(), qc.CollisionAvoidance([box], False)]
    if targets:
        hand.set_target(HAND)
        elbow.set_target(ELBOW)
    return qpik.Controller(
        robot=ROBOT, tasks=[hand, elbow, posture, drift, manipulability], constraints=limits
    )


@pytest.fixture(scope="module")
def libraries(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The scene, its targets set in Python, exported as it is ("default") and with
    keep_targets=True ("kept"), built with one DAQP object."""
    controller = _scene(targets=True)
    made: dict[str, Path] = {}
    daqp = None
    for name, keep in (("default", False), ("kept", True)):
        folder = tmp_path_factory.mktemp(name)
        qpik.export(controller, folder, name=name, keep_targets=keep)
        daqp = daqp or build.daqp_object(folder, folder / "daqp.o")
        made[name] = build.shared(folder, folder / "library.so", daqp)
    return made


# -- what Python refuses ------------------------------------------------------------------------


def _write_in_python(owner: Parametrized, name: str, flat: np.ndarray) -> None:
    """``flat`` written to ``owner``'s parameter ``name`` through its public setter (a gain
    of -1 is the library's encoding of None)."""
    if isinstance(owner, Obstacle):
        pose = flat.reshape(4, 4) if name == "pose" else owner.pose
        owner.set_pose(pose, flat if name == "twist" else owner.twist)
    elif isinstance(owner, PoseTask) and name in ("target", "twist"):
        target = flat.reshape(4, 4) if name == "target" else owner.target
        owner.set_target(target, flat if name == "twist" else owner.parameters["twist"])
    elif name == "target":
        owner.set_target(flat)  # type: ignore[attr-defined]
    elif name == "reference":
        owner.set_reference(flat)  # type: ignore[attr-defined]
    elif name == "weight":
        owner.weight = flat  # type: ignore[attr-defined]
    else:
        setattr(owner, name, None if name == "gain" and flat[0] == -1.0 else float(flat[0]))


def _python_accepts(owner: Parametrized, name: str, flat: np.ndarray) -> bool:
    """Whether Python lets ``flat`` be written (on a copy of ``owner``). A parameter it has
    no setter for (a drift correction's gain) keeps the value it has: a write of that
    value changes nothing."""
    probe = copy.deepcopy(owner)
    try:
        _write_in_python(probe, name, flat)
    except qpik.InvalidInputError:
        return False
    except AttributeError:  # no setter
        return bool(np.array_equal(flat, owner.parameters[name]))
    return True


def _poses(T: np.ndarray) -> list[np.ndarray]:
    """Transforms plainly not rigid (a scaled rotation, a bottom row of 0, a reflection)
    and a rotation or bottom row moved by 0.3 and 3 times Python's tolerance (their
    rigidity errors lie 3 to 10 times from its square on either side)."""
    scaled, bottom, mirrored = T.copy(), T.copy(), T.copy()
    scaled[:3, :3] *= 2.0
    bottom[3] = 0.0
    mirrored[:3, 0] *= -1.0
    out = [scaled, bottom, mirrored]
    for delta in (0.3 * RIGID_TOL, 3.0 * RIGID_TOL):
        skew, low = T.copy(), T.copy()
        skew[0, 1] += delta
        low[3, 0] += delta
        out += [skew, low]
    return [pose.reshape(-1) for pose in out]


def _candidates(current: np.ndarray) -> list[np.ndarray]:
    size = current.size
    levels = (-10.0, -5.0, -1.0, -1e-300, -0.0, 0.0, 1e-300, 0.5, 5.0, np.nan, np.inf, -np.inf)
    values = [np.full(size, level) for level in levels] + [current.copy()]
    if size > 1:
        for at, level in ((-1, -1.0), (0, np.nan)):
            one = current.copy()
            one[at] = level
            values.append(one)
    if size == 16:
        values += _poses(current.reshape(4, 4))
    return values


def _writes(controller: qpik.Controller) -> Iterator[tuple[str, str, np.ndarray, bool]]:
    """Every candidate value of every parameter: (owner as the library names it, parameter,
    value, whether Python accepts it)."""
    names = owner_names(controller)
    for owner in controller.problem.owners:
        for name, view in owner.parameters.items():
            for value in _candidates(view.copy()):
                yield names[id(owner)], name, value, _python_accepts(owner, name, value)


def test_the_setters_refuse_exactly_what_python_refuses(libraries: dict[str, Path]) -> None:
    """Each candidate value of each parameter: NAME_set_parameter and the typed setter
    return INVALID_INPUT where Python's setter raises, OK where it accepts; among them the
    red team's posture weight -1, frame weight -1, gain -5, lm_damping -10, scaled rotation
    and bottom row 0, all refused."""
    controller = _scene(targets=True)
    exported = Exported(libraries["default"], "default", controller)
    verdicts: dict[tuple[str, str], set[bool]] = {}
    for owner, name, value, accepts in _writes(controller):
        expected = 0 if accepts else 1
        assert exported.write(owner, name, value) == expected, (owner, name, value)
        assert exported.write_typed(owner, name, value) == expected, (owner, name, value)
        verdicts.setdefault((owner, name), set()).add(accepts)
        current = next(o for o in controller.problem.owners if exported.name_of(o) == owner).parameters[name]
        assert exported.write(owner, name, current) == 0  # back as it was
    refused = {key for key, seen in verdicts.items() if False in seen}
    assert {("frame_task_0", "weight"), ("posture_task_2", "weight"), ("frame_task_0", "gain")} <= refused
    assert {("frame_task_0", "lm_damping"), ("frame_task_0", "target")} <= refused
    assert all(True in seen for seen in verdicts.values())  # every parameter takes some value
    exported.release()


@pytest.mark.parametrize(
    ("owner", "name", "value"),
    [
        ("posture_task_2", "weight", -np.ones(7)),
        ("frame_task_0", "weight", -np.ones(6)),
        ("frame_task_0", "gain", [-5.0]),
        ("frame_task_0", "lm_damping", [-10.0]),
        ("frame_task_0", "target", np.diag([2.0, 2.0, 2.0, 1.0])),
        ("frame_task_0", "target", np.vstack([np.eye(4)[:3], np.zeros(4)])),
    ],
)
def test_the_red_team_values_are_refused(
    libraries: dict[str, Path], owner: str, name: str, value: Any
) -> None:
    exported = Exported(libraries["kept"], "kept", _scene(targets=True))
    assert exported.write(owner, name, value) == 1
    assert exported.write_typed(owner, name, value) == 1
    exported.release()


def test_a_refused_value_writes_nothing(libraries: dict[str, Path]) -> None:
    """200 steps, before each a value Python refuses written to the library (in turn through
    NAME_set_parameter and the typed setter, cycling through all of them): INVALID_INPUT,
    and the step equals Controller.step, which got nothing, to 1e-12."""
    reference = _scene(targets=True)
    exported = Exported(libraries["kept"], "kept", _scene(targets=True))
    refused = [(o, n, v) for o, n, v, accepts in _writes(reference) if not accepts]
    assert len(refused) > 100
    q = ROBOT.q_neutral.copy()
    for k in range(200):
        owner, name, value = refused[(k * 7) % len(refused)]
        write = exported.write if k % 2 else exported.write_typed
        assert write(owner, name, value) == 1, (owner, name, value)
        q = exported.step_alike(reference, q, DT, f"step {k}")
    exported.release()


# -- a step without a target ----------------------------------------------------------------------


def _refuses(exported: Exported, q: np.ndarray) -> bool:
    exported.qd[:] = np.nan
    return exported.step(q, DT) == 1 and bool(np.all(np.isnan(exported.qd)))


def test_a_step_waits_for_every_target_written_through_the_library(libraries: dict[str, Path]) -> None:
    """Exported with its targets set in Python, the library (without keep_targets) refuses to
    step, writing nothing, until the hand's and the elbow's targets and the drift
    correction's reference are written through it; a twist, or a target Python refuses,
    does not count. A new controller of the same parts raises "has no target yet" until
    its pose tasks have targets. Then both step alike."""
    reference = _scene(targets=False)
    hand, elbow, _, drift, _ = reference.tasks
    assert isinstance(hand, PoseTask) and isinstance(elbow, PoseTask)
    exported = Exported(libraries["default"], "default", reference)
    q = ROBOT.q_neutral.copy()
    with pytest.raises(qpik.InvalidInputError, match="has no target yet"):
        reference.step(q, DT)
    assert _refuses(exported, q)
    hand.set_target(HAND)
    assert exported.write_typed("frame_task_0", "target", HAND) == 0
    with pytest.raises(qpik.InvalidInputError, match="has no target yet"):
        reference.step(q, DT)
    assert _refuses(exported, q)
    assert exported.write("position_task_1", "twist", np.zeros(6)) == 0
    assert exported.write("position_task_1", "target", np.diag([2.0, 2.0, 2.0, 1.0])) == 1
    assert _refuses(exported, q)
    elbow.set_target(ELBOW)
    assert exported.write("position_task_1", "target", elbow.target) == 0
    assert _refuses(exported, q)  # Python's drift correction had its reference at the build
    assert exported.write("drift_correction_task_3", "reference", drift.parameters["reference"]) == 0
    for k in range(50):
        q = exported.step_alike(reference, q, DT, f"step {k}")
    exported.release()


def test_keep_targets_starts_with_the_targets_python_had(libraries: dict[str, Path]) -> None:
    """Exported with keep_targets=True from a controller whose targets were set, the library
    steps at once, as a new controller of the same tasks does, to 1e-12."""
    reference = _scene(targets=True)
    exported = Exported(libraries["kept"], "kept", reference)
    q = ROBOT.q_neutral.copy()
    for k in range(50):
        q = exported.step_alike(reference, q, DT, f"step {k}")
    exported.release()


def test_the_header_says_which_targets_a_step_needs(libraries: dict[str, Path], tmp_path: Path) -> None:
    """The header marks the targets a step waits for; keep_targets marks the ones Python had
    as given, and a task still without one in Python stays a target to write."""
    default = (libraries["default"].parent / "default.h").read_text()
    kept = (libraries["kept"].parent / "kept.h").read_text()
    waits = "a target: a step returns INVALID_INPUT until one is written"
    for owner, name in (("frame_task_0", "target"), ("position_task_1", "target")):
        assert waits in _comment(default, owner, name)
        assert "written at init" in _comment(kept, owner, name)
    assert waits in _comment(default, "drift_correction_task_3", "reference")
    assert "a rigid transform" in _comment(default, "collision_avoidance_2_box", "pose")
    track = qpik.tasks.PositionTask()  # no target in Python
    qpik.export(qpik.Controller(qpik.robots.ur5e(), [track]), tmp_path, name="unset", keep_targets=True)
    assert waits in _comment((tmp_path / "unset.h").read_text(), "position_task_0", "target")


def _comment(header: str, owner: str, name: str) -> str:
    """What the header says at ``owner``'s setter of ``name``."""
    at = header.index(f"{owner}.parameters[{name!r}]")
    return header[at : header.index("*/", at)]
