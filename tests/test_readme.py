"""The README's Python examples run as written, and do what their comments say."""

from __future__ import annotations

import re
from collections.abc import Callable
from math import cos, sin
from pathlib import Path

import numpy as np

import qpik
from qpik import spatial
from tests.conftest import a_figure

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

Namespace = dict[str, object]


def _ten_lines(ns: Namespace) -> None:
    """100 steps of 0.01 s bring the hand to the target 5 cm away."""
    robot, q, target = ns["robot"], ns["q"], ns["T_target"]
    assert isinstance(robot, qpik.Robot)
    error = spatial.pose_error(robot.fk(q), target)
    assert np.linalg.norm(error[:3]) < 1e-3 and np.linalg.norm(error[3:]) < 1e-3


def _one_rmrc_step(ns: Namespace) -> None:
    """A 6×n Jacobian, and the damped pseudo-inverse's rates move the hand at the twist asked."""
    robot, J, qd = ns["robot"], ns["J"], ns["qd"]
    assert isinstance(robot, qpik.Robot) and np.shape(J) == (6, robot.n)
    np.testing.assert_allclose(J @ qd, [0.05, 0, 0, 0, 0, 0], atol=1e-4)


def _dh_table(ns: Namespace) -> None:
    """The frames the comment names, and the tool where the standard DH product puts it."""
    arm, rows = ns["arm"], ns["rows"]
    assert isinstance(arm, qpik.Robot) and isinstance(rows, list)
    assert list(arm.frame_names) == ["base", "link1", "link2", "link3", "tool"]
    q = np.array([0.4, -0.9, 1.3])
    T = np.eye(4)
    for (a, alpha, d, theta), qi in zip(rows, q, strict=True):  # Rz(θ) Tz(d) Tx(a) Rx(α)
        t = theta + qi
        T = T @ np.array(
            [
                [cos(t), -sin(t) * cos(alpha), sin(t) * sin(alpha), a * cos(t)],
                [sin(t), cos(t) * cos(alpha), -cos(t) * sin(alpha), a * sin(t)],
                [0.0, sin(alpha), cos(alpha), d],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
    np.testing.assert_allclose(arm.fk(q), T, atol=1e-12)


def _ur10(ns: Namespace) -> None:
    """Seven convex collision meshes."""
    ur10 = ns["ur10"]
    assert isinstance(ur10, qpik.Robot)
    assert len(ur10.geometry) == 7 and all(g.shape.convex for g in ur10.geometry)  # type: ignore[attr-defined]


def _custom_tasks(ns: Namespace) -> None:
    """Tilted by 0.3 rad a joint the tool's z axis is well off vertical; 300 steps later it
    points down, at the height written live (0.6 m)."""
    robot, q, down = ns["robot"], ns["q"], ns["down"]
    assert isinstance(robot, qpik.Robot)
    tilted = np.clip(robot.q_neutral + 0.3, robot.q_min, robot.q_max)
    assert 0.1 < np.linalg.norm(np.array([0.0, 0.0, -1.0]) - robot.fk(tilted)[:3, 2]) < 0.6
    assert np.linalg.norm(down.evaluate(robot, q).error) < 1e-3  # type: ignore[attr-defined]
    assert abs(robot.fk(q)[2, 3] - 0.6) < 1e-3


def _collision(ns: Namespace) -> None:
    """The arm keeps the 1 cm the constraint asks from the box (the referee: coal)."""
    import coal

    robot, q, box = ns["robot"], ns["q"], ns["box"]
    assert isinstance(robot, qpik.Robot)
    T_box = spatial.translation([0.5, 0.0, 0.1])  # where the box was while the arm moved
    box_shape = coal.Box(0.12, 0.6, 0.2)
    closest = np.inf
    for piece in robot.geometry:
        capsule = piece.shape  # the Panda's collision model is capsules
        shape = coal.Capsule(capsule.radius, capsule.length)  # type: ignore[attr-defined]
        T = robot.fk(q, piece.frame) @ piece.offset
        request, result = coal.DistanceRequest(), coal.DistanceResult()
        pose = coal.Transform3s(T[:3, :3], T[:3, 3])
        other = coal.Transform3s(T_box[:3, :3], T_box[:3, 3])
        closest = min(closest, coal.distance(shape, pose, box_shape, other, request, result))
    assert len(robot.geometry) == 12 and box is not None  # Franka's capsules, all measured
    assert 0.01 - 1e-4 <= closest < 0.2, closest


def _mpc(ns: Namespace) -> None:
    mpc = ns["mpc"]
    last = mpc.last  # type: ignore[attr-defined]
    # optimal, or, on a machine too loaded for the default time budget, the per-step command
    # executed and said so (a clock's verdict, which a test must not depend on)
    assert mpc.plan.q.shape == (21, 6) and (last.status == "optimal" or last.fallback), last.status  # type: ignore[attr-defined]


def _ik(ns: Namespace) -> None:
    """The pose is solved from the neutral start in one attempt (without the block's 5 ms
    clock, so that a loaded machine cannot decide it), within the limits."""
    arm, goal = ns["arm"], ns["goal"]
    assert isinstance(arm, qpik.Robot)
    result = qpik.solve_ik(arm, goal, timeout=None, restarts=False)
    error = spatial.pose_error(arm.fk(result.q), goal)
    assert result.success and np.linalg.norm(error[:3]) <= 1e-5 and np.linalg.norm(error[3:]) <= 1e-5
    assert np.all(result.q >= arm.q_min) and np.all(result.q <= arm.q_max)


def _threads(ns: Namespace) -> None:
    arm6, poses = ns["arm6"], ns["poses"]
    assert isinstance(arm6, qpik.Robot) and isinstance(poses, dict)
    for k in range(4):
        np.testing.assert_array_equal(poses[k], arm6.fk(arm6.q_neutral + 0.1 * k))


# what each block's comments claim, found by a line the block holds
CLAIMS: dict[str, Callable[[Namespace], None]] = {
    "for _ in range(100):": _ten_lines,
    "# one RMRC step": _one_rmrc_step,
    "from_dh(rows, convention=": _dh_table,
    "ur10_robot.urdf": _ur10,
    "class PointDown": _custom_tasks,
    "CollisionAvoidance([box]": _collision,
    "qpik.MPC(": _mpc,
    "qpik.solve_ik(arm, goal)": _ik,
    "threading.Thread": _threads,
}


def test_readme_python_blocks_run_and_do_what_they_say() -> None:
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    namespace: Namespace = {}
    checked = []
    for block in blocks:  # later blocks use names the earlier ones define, as a reader would
        exec(compile(block, str(README), "exec"), namespace)
        for marker, check in CLAIMS.items():
            if marker in block:
                check(namespace)
                checked.append(marker)
    assert sorted(checked) == sorted(CLAIMS)  # every claim found its block, once


def test_every_figure_the_readme_shows_is_one_make_gallery_writes() -> None:
    """Each image is ``docs/gallery/NAME.png`` for a NAME the Makefile's gallery runs as
    ``examples/NAME.py``, or ``docs/viewer.png`` (``make view-check``); and it is a drawn image."""
    makefile = (ROOT / "Makefile").read_text()
    listed = re.search(r"^GALLERY := (.*?)\n\n", makefile, flags=re.S | re.M)
    assert listed is not None
    gallery = set(listed.group(1).replace("\\\n", " ").split())
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", README.read_text())
    assert images
    for image in images:
        path = Path(image)
        if image != "docs/viewer.png":
            assert path.parent == Path("docs/gallery") and path.stem in gallery, image
            assert (ROOT / "examples" / f"{path.stem}.py").is_file(), image
        assert a_figure(ROOT / image), image
