"""MuJoCo XML (MJCF) of a robot: one body per joint, a site per frame, geoms from its geometry."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence

import numpy as np

from qpik import spatial
from qpik.chain import Fixed, Frame, Joint, Step
from qpik.collision.geometry import LinkGeometry
from qpik.collision.mesh import Mesh
from qpik.collision.shapes import Box, Capsule, Cylinder, HalfSpace, Sphere


def write_mjcf(
    name: str, joints: Sequence[Joint], chain: Sequence[Step], geometry: Sequence[LinkGeometry]
) -> str:
    """MJCF text of a chain and its collision geometry. Each joint opens a body placed at
    the joint (DH offsets folded in, as :func:`qpik.urdf.write_urdf` does, so joint values
    mean the same); each named frame becomes a site of that name; each shape a geom of its
    name (capsule, sphere, box, cylinder, plane, or a mesh asset of its vertices and
    faces) in the body of its frame. Bodies carry a
    small placeholder inertia so that the model simulates."""
    root = ET.Element("mujoco", model=name)
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    world = ET.SubElement(root, "worldbody")
    body, pending = world, np.eye(4)
    placed: dict[str, tuple[ET.Element, np.ndarray]] = {}  # frame -> (body, pose in the body)
    for step in chain:
        if isinstance(step, Fixed):
            pending = pending @ step.transform
        elif isinstance(step, Frame):
            placed[step.name] = (body, pending.copy())
            ET.SubElement(body, "site", {"name": step.name, **_pose(pending), "size": "0.005"})
        else:
            joint = joints[step.joint]
            revolute = joint.kind == "revolute"
            offset = joint.offset_transform()
            body = ET.SubElement(body, "body", {"name": f"{joint.name}_body", **_pose(pending @ offset)})
            ET.SubElement(body, "inertial", pos="0 0 0", mass="0.01", diaginertia="1e-5 1e-5 1e-5")
            attributes = {
                "name": joint.name,
                "type": "hinge" if revolute else "slide",
                "axis": _text(joint.axis),
            }
            if not (math.isinf(joint.q_min) and math.isinf(joint.q_max)):
                attributes["range"] = _text([joint.q_min, joint.q_max])
            ET.SubElement(body, "joint", attributes)
            pending = np.eye(4)
    assets = None
    for item in geometry:
        owner, at = placed[item.frame]
        if isinstance(item.shape, Mesh):  # inline vertices and faces, as a mesh asset
            if assets is None:
                assets = ET.Element("asset")
                root.insert(list(root).index(world), assets)
            flat = {
                "vertex": _text(item.shape.vertices),
                "face": " ".join(str(int(i)) for i in item.shape.faces.ravel()),
            }
            ET.SubElement(assets, "mesh", {"name": f"{item.name}_mesh", **flat})
        ET.SubElement(owner, "geom", {"name": item.name, **_shape(item), **_pose(at @ item.offset)})
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def _shape(item: LinkGeometry) -> dict[str, str]:
    shape = item.shape
    if isinstance(shape, Sphere):
        return {"type": "sphere", "size": _text([shape.radius])}
    if isinstance(shape, Capsule):
        return {"type": "capsule", "size": _text([shape.radius, 0.5 * shape.length])}
    if isinstance(shape, Cylinder):
        return {"type": "cylinder", "size": _text([shape.radius, 0.5 * shape.length])}
    if isinstance(shape, Box):
        return {"type": "box", "size": _text(shape.half)}
    if isinstance(shape, HalfSpace):
        return {"type": "plane", "size": "0 0 1"}
    if isinstance(shape, Mesh):
        return {"type": "mesh", "mesh": f"{item.name}_mesh"}
    raise TypeError(f"no MJCF geom for {shape!r}")


def _pose(T: np.ndarray) -> dict[str, str]:
    return {"pos": _text(T[:3, 3]), "quat": _text(spatial.quat_from_matrix(T[:3, :3]))}


def _text(values: object) -> str:
    return " ".join(repr(float(v)) for v in np.asarray(values).ravel())
