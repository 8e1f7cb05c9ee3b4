"""How a URDF's mesh files are found (``package://`` the ROS and Pinocchio way, ``file://``,
relative paths), ``.xacro`` files, and what a robot keeps of the meshes it could not load."""

from __future__ import annotations

import pickle
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import qpik
from qpik.collision import Capsule, Mesh
from qpik.collision.urdf_geometry import resolve

ARM = """<robot name="two">
  <link name="base"/>
  <link name="upper"><collision><geometry><mesh filename="{mesh}"/></geometry></collision></link>
  <link name="fore"><collision><geometry><sphere radius="0.05"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="upper"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="2" effort="1"/></joint>
  <joint name="j2" type="revolute"><parent link="upper"/><child link="fore"/><origin xyz="0 0 0.4"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" velocity="2" effort="1"/></joint>
</robot>"""
MESH = "package://arm_description/meshes/upper.obj"


def _cube(path: Path, edge: float) -> Path:
    """An OBJ cube of ``edge`` (m), centred: which of several files was read shows in its size."""
    corners = [(x, y, z) for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]
    faces = [(1, 3, 4), (1, 4, 2), (5, 6, 8), (5, 8, 7), (1, 2, 6), (1, 6, 5)]
    faces += [(3, 7, 8), (3, 8, 4), (1, 5, 7), (1, 7, 3), (2, 4, 8), (2, 8, 6)]
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"v {x * edge} {y * edge} {z * edge}" for x, y, z in corners] + [
        f"f {a} {b} {c}" for a, b, c in faces
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


def _edge(robot: qpik.Robot) -> float:
    """The edge of the cube loaded on ``upper``."""
    (item,) = [g for g in robot.geometry if g.frame == "upper"]
    assert isinstance(item.shape, Mesh)
    return float(np.ptp(item.shape.vertices[:, 0]))


@pytest.fixture(autouse=True)
def _no_ros_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)


def _package(root: Path, edge: float, name: str = "arm_description") -> Path:
    """A description package ``name`` under ``root`` holding the cube mesh and the URDF."""
    _cube(root / name / "meshes" / "upper.obj", edge)
    urdf = root / name / "urdf" / "arm.urdf"
    urdf.parent.mkdir(parents=True, exist_ok=True)
    urdf.write_text(ARM.format(mesh=MESH))
    return urdf


def test_package_uris_resolve_in_ros_and_pinocchio_order(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """package_dirs, then ROS_PACKAGE_PATH, then AMENT_PREFIX_PATH, then the URDF's ancestors."""
    text = ARM.format(mesh=MESH)
    _package(tmp_path / "given", 0.1)
    _package(tmp_path / "ros", 0.2)
    _cube(tmp_path / "ament" / "share" / "arm_description" / "meshes" / "upper.obj", 0.3)
    own = _package(tmp_path / "own", 0.4)

    monkeypatch.setenv("ROS_PACKAGE_PATH", f"{tmp_path / 'nowhere'}{':'}{tmp_path / 'ros'}")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "ament"))
    assert _edge(qpik.Robot.from_urdf(own, package_dirs=[tmp_path / "given"])) == pytest.approx(0.1)
    assert _edge(qpik.Robot.from_urdf(own)) == pytest.approx(0.2)
    monkeypatch.delenv("ROS_PACKAGE_PATH")
    assert _edge(qpik.Robot.from_urdf(own)) == pytest.approx(0.3)
    monkeypatch.delenv("AMENT_PREFIX_PATH")
    assert _edge(qpik.Robot.from_urdf(own)) == pytest.approx(0.4)  # the URDF's own package
    with pytest.warns(UserWarning, match="upper.obj"):  # text has no folder: nothing to find
        assert qpik.Robot.from_urdf(text).missing_geometry == {"upper": (MESH,)}
    # one folder is enough, and a folder that is the package itself (under another name) works
    assert _edge(qpik.Robot.from_urdf(text, package_dirs=tmp_path / "given")) == pytest.approx(0.1)
    assert _edge(qpik.Robot.from_urdf(text, package_dirs=[tmp_path / "given" / "arm_description"])) == 0.1


def test_a_ros_package_path_entry_may_be_the_package_named_by_its_manifest(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    checkout = tmp_path / "src" / "arm-description-main"  # a clone under another name
    _cube(checkout / "meshes" / "upper.obj", 0.25)
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(checkout))
    with pytest.warns(UserWarning, match="arm_description"):
        qpik.Robot.from_urdf(ARM.format(mesh=MESH))  # a folder of another name, no manifest
    (checkout / "package.xml").write_text("<package><name> arm_description </name></package>")
    assert _edge(qpik.Robot.from_urdf(ARM.format(mesh=MESH))) == pytest.approx(0.25)


def test_the_urdf_s_ancestors_hold_its_packages(tmp_path: Path) -> None:
    """An installed share/ tree, a sibling package in a workspace, and a package clone of
    another name: each found from the URDF's own place, with no argument."""
    installed = tmp_path / "prefix" / "share" / "arm_description"  # share/<pkg> under an ancestor
    _cube(installed / "meshes" / "upper.obj", 0.11)
    (tmp_path / "prefix" / "robots").mkdir(parents=True)
    urdf = tmp_path / "prefix" / "robots" / "arm.urdf"
    urdf.write_text(ARM.format(mesh=MESH))
    assert _edge(qpik.Robot.from_urdf(urdf)) == pytest.approx(0.11)

    workspace = tmp_path / "ws" / "src"  # package://arm_description from the bringup package
    _cube(workspace / "arm_description" / "meshes" / "upper.obj", 0.12)
    bringup = workspace / "arm_bringup" / "urdf" / "arm.urdf"
    bringup.parent.mkdir(parents=True)
    bringup.write_text(ARM.format(mesh=MESH))
    assert _edge(qpik.Robot.from_urdf(bringup)) == pytest.approx(0.12)

    clone = _package(tmp_path / "clone", 0.13)  # .../arm_description/urdf/arm.urdf, renamed
    renamed = clone.parents[1].rename(tmp_path / "clone" / "arm_description-main")
    assert _edge(qpik.Robot.from_urdf(renamed / "urdf" / "arm.urdf")) == pytest.approx(0.13)


def test_file_uris_and_relative_paths(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    mesh = _cube(tmp_path / "with space" / "upper.obj", 0.15)
    uri = "file://" + str(mesh).replace(" ", "%20")
    assert _edge(qpik.Robot.from_urdf(ARM.format(mesh=uri))) == pytest.approx(0.15)
    assert _edge(qpik.Robot.from_urdf(ARM.format(mesh=f"file://{mesh}"))) == pytest.approx(0.15)
    urdf = tmp_path / "with space" / "arm.urdf"
    urdf.write_text(ARM.format(mesh="upper.obj"))  # relative to the URDF's folder
    assert _edge(qpik.Robot.from_urdf(urdf)) == pytest.approx(0.15)
    monkeypatch.chdir(tmp_path / "with space")  # URDF text: relative to the working directory
    assert _edge(qpik.Robot.from_urdf(ARM.format(mesh="upper.obj"))) == pytest.approx(0.15)
    assert resolve("package://nothing/here.stl", urdf) is None
    assert resolve("http://example.invalid/upper.obj", urdf) is None


def test_a_xacro_file_expands_through_the_xacro_package(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("xacro")
    _cube(tmp_path / "meshes" / "upper.obj", 0.2)
    macro = ARM.format(mesh="../meshes/upper.obj").replace(
        '<robot name="two">', '<robot name="two" xmlns:xacro="http://www.ros.org/wiki/xacro">'
    )
    macro = macro.replace('xyz="0 0 0.4"', 'xyz="0 0 ${forearm}"').replace(
        '<link name="base"/>', '<xacro:property name="forearm" value="${0.2 * 2}"/><link name="base"/>'
    )
    source = tmp_path / "urdf" / "arm.urdf.xacro"
    source.parent.mkdir()
    source.write_text(macro)
    robot = qpik.Robot.from_urdf(source)
    plain = qpik.Robot.from_urdf(ARM.format(mesh=str(tmp_path / "meshes" / "upper.obj")))
    q = np.array([0.4, -0.9])
    np.testing.assert_allclose(robot.fk(q), plain.fk(q), atol=1e-15)
    assert _edge(robot) == pytest.approx(0.2)  # its relative mesh path from its own folder

    broken = tmp_path / "broken.xacro"
    broken.write_text('<robot xmlns:xacro="http://www.ros.org/wiki/xacro"><link name="${nothing}"/></robot>')
    with pytest.raises(
        qpik.InvalidInputError, match=r"xacro could not expand .*broken\.xacro: name 'nothing'"
    ):
        qpik.Robot.from_urdf(broken)
    monkeypatch.setitem(sys.modules, "xacro", None)  # as if not installed
    with pytest.raises(qpik.InvalidInputError, match=r"pip install 'qpik\[xacro\]'"):
        qpik.Robot.from_urdf(source)


def test_a_robot_keeps_the_record_of_its_missing_meshes(tmp_path: Path) -> None:
    """Through pickling, copies with other limits or capsules; only clear_geometry drops it.
    A mesh file that cannot be read is missing too, with its reason in the warning."""
    (tmp_path / "upper.obj").write_text("not a mesh\n")
    with pytest.warns(UserWarning, match=r"upper\.obj .*holds no usable mesh") as caught:
        robot = qpik.Robot.from_urdf(ARM.format(mesh=str(tmp_path / "upper.obj")))
    assert len(caught) == 1
    record = {"upper": (str(tmp_path / "upper.obj"),)}
    assert robot.missing_geometry == record and [g.frame for g in robot.geometry] == ["fore"]
    with pytest.raises(TypeError):
        robot.missing_geometry["fore"] = ()  # type: ignore[index]
    for copy in (pickle.loads(pickle.dumps(robot)), robot.with_limits(v_max=1.0), robot.with_capsules()):
        assert copy.missing_geometry == record
        with pytest.raises(qpik.InvalidInputError, match=r"upper.*upper\.obj"):
            qpik.collision.collision_pairs(copy)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert qpik.Robot.from_urdf(ARM.format(mesh="gone.obj"), geometry=False).missing_geometry == {}
    robot.clear_geometry()
    robot.attach("upper", Capsule(0.04, 0.3))
    assert (
        robot.missing_geometry == {} and len(qpik.collision.collision_pairs(robot, self_collision=False)) == 0
    )
    with pytest.raises(qpik.InvalidInputError, match="geometry must be True, False or 'capsules'"):
        qpik.Robot.from_urdf(ARM.format(mesh="gone.obj"), geometry="boxes")  # type: ignore[arg-type]


def test_the_viewer_refuses_a_collision_view_with_holes_and_draws_the_visuals_it_found(
    tmp_path: Path,
) -> None:
    pytest.importorskip("viser")
    from qpik.viewer import Viewer, visual_shapes

    _cube(tmp_path / "part.obj", 0.1)
    text = ARM.format(mesh="gone.obj").replace(
        '<link name="fore">',
        '<link name="fore"><visual><geometry><mesh filename="part.obj"/></geometry></visual>'
        '<visual><geometry><mesh filename="lost.dae"/></geometry></visual>',
    )
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(text)
    with pytest.warns(UserWarning, match="gone.obj"):
        robot = qpik.Robot.from_urdf(urdf)
    with pytest.raises(qpik.InvalidInputError, match=r"upper.*gone\.obj"):
        Viewer(robot, port=0)
    with pytest.warns(UserWarning, match=r"visual mesh.* of links fore .*drawn without them.*lost\.dae"):
        shapes = visual_shapes(urdf, robot)
    assert [(s.frame, len(s.shape.vertices)) for s in shapes] == [("fore", 8)]


def test_a_collada_file_without_pycollada_is_a_missing_mesh_with_the_reason() -> None:
    """Run where pycollada cannot be imported: the Kinova's .dae meshes are reported, the arm loads."""
    pytest.importorskip("trimesh")
    pytest.importorskip("collada")
    script = """
import sys, warnings
sys.modules["collada"] = None
import importlib.metadata, qpik
data = importlib.metadata.distribution("example-robot-data")
urdf = data.locate_file("cmeel.prefix/share/example-robot-data/robots/kinova_description/robots/kinova.urdf")
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    robot = qpik.Robot.from_urdf(str(urdf), tip="j2s6s200_end_effector")
print(robot.n, len(robot.missing_geometry), len(caught))
print(caught[0].message)
"""
    pytest.importorskip("pinocchio")  # example-robot-data comes with the same dev extra
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    counts, message = run.stdout.splitlines()[:2]
    assert counts == "6 7 1"
    assert "pycollada" in message and "pip install 'qpik[mesh]'" in message and "arm.dae" in message
