"""Real robot descriptions (the ``example-robot-data`` package) load as a user has them:
no package_dirs, kinematics equal to Pinocchio's, every ``<collision>`` of the chain's links
loaded where Pinocchio (assimp, coal) puts it; without their meshes, they still load, warn
once, and collision checking refuses them, naming the files."""

from __future__ import annotations

import importlib.metadata
import shutil
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import qpik
from qpik.collision import Capsule, Cylinder, Mesh
from qpik.constraints import CollisionAvoidance

pin = pytest.importorskip("pinocchio")


def _robots_folder() -> Path:
    try:
        data = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed (the dev extra)", allow_module_level=True)
    return Path(str(data.locate_file("cmeel.prefix/share/example-robot-data/robots")))


ROBOTS = _robots_folder()

# every serial arm of example-robot-data, to a named tip
ARMS = [
    ("ur_description/urdf/ur3_robot.urdf", "tool0"),
    ("ur_description/urdf/ur5_robot.urdf", "tool0"),
    ("ur_description/urdf/ur10_robot.urdf", "ee_link"),
    ("ur_description/urdf/ur5_joint_limited_robot.urdf", "tool0"),
    ("ur_description/urdf/ur5_gripper.urdf", "tool0"),
    ("panda_description/urdf/panda.urdf", "panda_link8"),
    ("panda_description/urdf/panda.urdf", "panda_hand"),
    ("panda_description/urdf/panda_collision.urdf", "panda_hand"),
    ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector"),  # COLLADA meshes
    ("xarm_description/urdf/xarm7.urdf", "link_eef"),
    ("z1_description/urdf/z1.urdf", "gripperStator"),
    ("so_arm_description/urdf/so100.urdf", "gripper"),
    ("so_arm_description/urdf/so101.urdf", "gripper_frame_link"),
    ("talos_data/robots/talos_left_arm.urdf", "gripper_left_base_link"),
    ("tiago_description/robots/tiago.urdf", "arm_tool_link"),  # a prismatic torso and 7 joints
]


def _pinocchio_q(model: object, robot: qpik.Robot, q: np.ndarray) -> np.ndarray:
    """Pinocchio's configuration for qpik's ``q`` (a continuous joint as cos, sin)."""
    out = pin.neutral(model)
    for name, value in zip(robot.joint_names, q, strict=True):
        joint = model.joints[model.getJointId(name)]
        out[joint.idx_q : joint.idx_q + joint.nq] = [np.cos(value), np.sin(value)] if joint.nq == 2 else value
    return out


def _collisions(path: Path, links: tuple[str, ...]) -> dict[str, list[str]]:
    """The shape tags of each chain link's ``<collision>`` elements, as the URDF writes them."""
    root = ET.parse(path).getroot()
    return {
        link.get("name", ""): [c.find("geometry")[0].tag for c in link.findall("collision")]  # type: ignore[index]
        for link in root.findall("link")
        if link.get("name") in links
    }


@pytest.mark.parametrize(("file", "tip"), ARMS, ids=[f"{Path(f).stem}-{t}" for f, t in ARMS])
def test_an_arm_loads_with_no_package_dirs_as_pinocchio_loads_it(file: str, tip: str) -> None:
    path = ROBOTS / file
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # every mesh found: not a word
        robot = qpik.Robot.from_urdf(path, tip=tip)
    assert robot.missing_geometry == {}
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    frame = model.getFrameId(tip, pin.BODY)
    rng = np.random.default_rng(0)
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    for q in rng.uniform(lo, hi, (5, robot.n)):
        pin.framesForwardKinematics(model, data, _pinocchio_q(model, robot, q))
        np.testing.assert_allclose(robot.fk(q), data.oMf[frame].homogeneous, rtol=0, atol=1e-12)

    # the shapes: one per <collision> of the chain's links, a cylinder and its two caps one capsule
    tags = _collisions(path, robot.frame_names)
    capsules = sum(isinstance(g.shape, Capsule) for g in robot.geometry)
    assert len(robot.geometry) == sum(map(len, tags.values())) - 2 * capsules
    assert sum(isinstance(g.shape, Mesh) for g in robot.geometry) == sum(
        t.count("mesh") for t in tags.values()
    )
    assert capsules <= sum(t.count("cylinder") for t in tags.values())

    # each mesh where Pinocchio puts it (assimp reads the file, coal holds the vertices)
    geometry = pin.buildGeomFromUrdf(
        model, str(path), pin.COLLISION, package_dirs=[str(ROBOTS.parent.parent)]
    )
    placements = geometry.createData()
    q = rng.uniform(lo, hi, robot.n)
    pin.framesForwardKinematics(model, data, _pinocchio_q(model, robot, q))
    pin.updateGeometryPlacements(model, data, geometry, placements)
    for link in tags:
        ours = [g for g in robot.geometry if g.frame == link and isinstance(g.shape, Mesh)]
        theirs = [
            k
            for k, o in enumerate(geometry.geometryObjects)
            if model.frames[o.parentFrame].name == link and hasattr(o.geometry, "num_vertices")
        ]
        assert len(ours) == len(theirs)
        for item, k in zip(ours, theirs, strict=True):
            T = robot.fk(q, link) @ item.offset
            world = item.shape.vertices @ T[:3, :3].T + T[:3, 3]
            M = placements.oMg[k].homogeneous
            reference = np.array(geometry.geometryObjects[k].geometry.vertices()) @ M[:3, :3].T + M[:3, 3]
            np.testing.assert_allclose(world.min(axis=0), reference.min(axis=0), atol=1e-9)
            np.testing.assert_allclose(world.max(axis=0), reference.max(axis=0), atol=1e-9)


def _segment_distance(points: np.ndarray, T: np.ndarray, length: float) -> np.ndarray:
    """Each point's distance from the segment z in [-length/2, length/2] of the frame T."""
    local = (points - T[:3, 3]) @ T[:3, :3]
    z = np.clip(local[:, 2], -0.5 * length, 0.5 * length)
    return np.linalg.norm(local - np.column_stack((np.zeros_like(z), np.zeros_like(z), z)), axis=1)


def _surface(tag: str, element: ET.Element) -> np.ndarray:
    """Points on the surface of a URDF ``<sphere>`` or ``<cylinder>`` (its link's frame)."""
    node = element.find("origin")
    xyz = [float(v) for v in (node.get("xyz", "0 0 0") if node is not None else "0 0 0").split()]
    rpy = [float(v) for v in (node.get("rpy", "0 0 0") if node is not None else "0 0 0").split()]
    shape = element.find(f"geometry/{tag}")
    assert shape is not None
    r = float(shape.get("radius", 0))
    directions = np.random.default_rng(2).normal(size=(400, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    if tag == "sphere":
        local = r * directions
    else:  # the rims and the side of the cylinder
        half = 0.5 * float(shape.get("length", 0))
        around = np.linspace(0, 2 * np.pi, 200)
        local = np.vstack(
            [
                np.column_stack((r * np.cos(around), r * np.sin(around), np.full(200, z)))
                for z in (-half, half, 0.3 * half)
            ]
        )
    return local @ qpik.spatial.rpy_to_matrix(np.array(rpy)).T + np.array(xyz)


def test_the_panda_collision_model_is_capsules() -> None:
    """``panda_collision.urdf`` writes each link as cylinders with a sphere of their radius on
    each end: every such triple is one capsule, which holds all three shapes (the file's
    rounded angles, ``rpy="1.57 0 0"``, move a cylinder's ends off its spheres' centres by
    up to 60 µm: the capsule grows by that much), of the cylinder's size within 0.1 mm."""
    path = ROBOTS / "panda_description/urdf/panda_collision.urdf"
    robot = qpik.Robot.from_urdf(path, tip="panda_hand")
    tags = _collisions(path, robot.frame_names)
    cylinders = sum(t.count("cylinder") for t in tags.values())
    assert cylinders == 11 and sum(isinstance(g.shape, Capsule) for g in robot.geometry) == cylinders
    assert len(robot.geometry) == cylinders  # the 22 spheres were all caps
    root = ET.parse(path).getroot()
    for item in robot.geometry:
        assert isinstance(item.shape, Capsule)
        link = next(x for x in root.findall("link") if x.get("name") == item.frame)
        elements = link.findall("collision")
        index = int(item.name.rsplit("_", 1)[1])
        cylinder = elements[index].find("geometry/cylinder")
        assert cylinder is not None
        assert item.shape.radius == pytest.approx(float(cylinder.get("radius", 0)), abs=1e-4)
        assert item.shape.length == pytest.approx(float(cylinder.get("length", 0)), abs=1e-4)
        for element in elements[index : index + 3]:  # the cylinder and its two caps, in the file
            tag = element.find("geometry")[0].tag  # type: ignore[index]
            assert tag in ("cylinder", "sphere")
            points = _surface(tag, element)
            assert (
                np.max(_segment_distance(points, item.offset, item.shape.length)) <= item.shape.radius + 1e-12
            )

    # and a lone cylinder stays a cylinder: the Z1 writes its links so
    z1 = qpik.Robot.from_urdf(ROBOTS / "z1_description/urdf/z1.urdf", tip="gripperStator")
    assert any(isinstance(g.shape, Cylinder) for g in z1.geometry)
    assert not any(isinstance(g.shape, Capsule) for g in z1.geometry)


def test_without_its_meshes_an_arm_loads_warns_once_and_refuses_collision_checking(tmp_path: Path) -> None:
    """The UR10's description package copied without its mesh files."""
    copy = tmp_path / "share" / "example-robot-data" / "robots"
    shutil.copytree(
        ROBOTS / "ur_description", copy / "ur_description", ignore=shutil.ignore_patterns("*.stl", "*.dae")
    )
    path = copy / "ur_description/urdf/ur10_robot.urdf"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        robot = qpik.Robot.from_urdf(path, tip="tool0")
    assert len(caught) == 1 and caught[0].category is UserWarning
    message = str(caught[0].message)
    names = ("base", "shoulder", "upperarm", "forearm", "wrist1", "wrist2", "wrist3")
    assert all(f"{name}.stl" in message for name in names) and "package_dirs" in message
    assert "\n" not in message and caught[0].filename == __file__  # one line, at the caller

    assert robot.geometry == () and len(robot.missing_geometry) == 7
    assert robot.missing_geometry["forearm_link"] == (
        "package://example-robot-data/robots/ur_description/meshes/ur10/collision/forearm.stl",
    )
    full = qpik.Robot.from_urdf(ROBOTS / "ur_description/urdf/ur10_robot.urdf", tip="tool0")
    q = np.random.default_rng(1).uniform(-3, 3, 6)
    np.testing.assert_array_equal(robot.fk(q), full.fk(q))  # the kinematics are whole

    task = qpik.tasks.FrameTask("tool0")
    with pytest.raises(qpik.InvalidInputError, match=r"forearm_link.*forearm\.stl"):
        qpik.Controller(robot, [task], [CollisionAvoidance()])
    with pytest.raises(qpik.InvalidInputError, match=r"wrist3\.stl"):
        CollisionAvoidance().pairs(robot)
    with pytest.raises(qpik.InvalidInputError, match=r"base_link"):
        qpik.collision.distances(robot, q)
    qpik.Controller(robot, [task], [qpik.constraints.JointPositionLimits()])  # the rest works

    # the package given (or found on ROS_PACKAGE_PATH) fills the holes
    found = qpik.Robot.from_urdf(path, tip="tool0", package_dirs=ROBOTS.parent.parent)
    assert len(found.geometry) == 7 and found.missing_geometry == {}
