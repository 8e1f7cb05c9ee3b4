"""URDF import and export for serial chains.

Parsing uses the standard library's ``xml.etree.ElementTree``: qpik needs only
links, joints, origins, axes and limits, so a full URDF library (which would also
try to resolve and load meshes) adds dependencies without doing this job better.
Visual and collision geometry is not read here (:mod:`qpik.collision.urdf_geometry`
does that, and a mesh it cannot find never stops the kinematics). A ``.xacro`` file
(``arm.urdf.xacro``) is expanded first through the ``xacro`` package (the optional
``xacro`` extra) with its default arguments; without the package it is refused with a
message saying so.

Supported joint types: ``revolute``, ``continuous`` (a revolute joint without
position limits), ``prismatic`` and ``fixed``. ``floating`` and ``planar`` joints
are rejected with :class:`~qpik.InvalidInputError`, as are ``<mimic>`` joints on the
selected chain (coupled joints), and every malformed file:
a joint naming a missing link, a link with two parents, a cycle, or a tip that is
not on a chain from the base.

A missing ``velocity`` limit, or ``velocity="0"``, means "not given": that joint's
``v_max`` is ``inf`` (:class:`~qpik.constraints.JointVelocityLimits` then bounds it
only where given one, ``JointVelocityLimits(v_max=...)``). URDF makes the attribute
mandatory on revolute and prismatic joints, and files without a figure for it write 0
(example-robot-data's ``double_pendulum_continuous.urdf``); a limit of 0 would declare a
joint that may never move. (Pinocchio reads the same 0 as a limit of 0.)
"""

from __future__ import annotations

import math
import threading
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from qpik import spatial
from qpik.chain import Fixed, Frame, Joint, Move, Step
from qpik.exceptions import InvalidInputError

_MOVING = {"revolute", "continuous", "prismatic"}
_KNOWN = _MOVING | {"fixed", "floating", "planar"}


@dataclass(frozen=True)
class UrdfChain:
    """What :func:`parse_urdf` extracts: the chain from base to tip."""

    name: str
    joints: list[Joint]
    steps: list[Step]
    tip: str


@dataclass(frozen=True)
class _UrdfJoint:
    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray
    axis: tuple[float, float, float]
    limits: tuple[float, float, float]  # lower, upper, velocity


def floats(text: str | None, count: int, default: float, where: str) -> list[float]:
    """``count`` finite numbers from an attribute's text (``default`` each when absent)."""
    if text is None:
        return [default] * count
    try:
        values = [float(v) for v in text.split()]
    except ValueError as exc:
        raise InvalidInputError(f"URDF {where}: not numbers: {text!r}") from exc
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise InvalidInputError(f"URDF {where}: expected {count} finite numbers, got {text!r}")
    return values


@dataclass(frozen=True)
class UrdfDocument:
    """A URDF (or SRDF) read once: its ``<robot>`` element, and the file it came from
    (``None`` for XML text), against which its relative mesh paths resolve."""

    root: ET.Element
    path: Path | None


def document(source: str | Path | UrdfDocument, kind: str = "URDF") -> UrdfDocument:
    """The document of a file path (a ``.xacro`` one expanded, see the module docstring) or
    an XML string; a document is returned as it is."""
    if isinstance(source, UrdfDocument):
        return source
    text = str(source)
    if not isinstance(source, Path) and "<" in text:
        return UrdfDocument(_robot_element(text, kind), None)
    path = Path(text)
    if not path.is_file():
        raise InvalidInputError(f"{kind} file not found: {path}")
    xml = expand_xacro(path) if path.suffix == ".xacro" else path.read_text()
    return UrdfDocument(_robot_element(xml, kind), path.resolve())


def read(source: str | Path | UrdfDocument, kind: str = "URDF") -> ET.Element:
    """The ``<robot>`` element of a URDF (or, with ``kind="SRDF"``, an SRDF) file path or
    XML string."""
    return document(source, kind).root


def _robot_element(text: str, kind: str) -> ET.Element:
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise InvalidInputError(f"{kind} is not well-formed XML: {exc}") from exc
    if root.tag != "robot":
        raise InvalidInputError(f"{kind} root element must be <robot>, got <{root.tag}>")
    return root


_XACRO = threading.Lock()  # xacro keeps the state of an expansion in module globals


def expand_xacro(path: Path) -> str:
    """The XML a ``.xacro`` file expands to (its arguments at their defaults), through the
    ``xacro`` package; :class:`~qpik.InvalidInputError` when the package is missing or the
    expansion fails (its message on one line)."""
    try:
        import xacro
    except ImportError:
        raise InvalidInputError(
            f"{path} is a xacro file; expanding it needs the xacro package: pip install 'qpik[xacro]' "
            "(or expand it with xacro yourself and load the URDF it writes)"
        ) from None
    with _XACRO:
        try:
            return str(xacro.process_file(str(path)).toxml())
        except Exception as exc:  # xacro's own errors, and the XML and Python errors it passes on
            message = " ".join(str(exc).split())
            raise InvalidInputError(
                f"xacro could not expand {path}: {message} (expand it with xacro where its "
                "arguments and packages are known, and load the URDF it writes)"
            ) from None


def origin(element: ET.Element, where: str) -> np.ndarray:
    """The 4×4 transform of an element's ``<origin xyz rpy>`` (identity when absent)."""
    node = element.find("origin")
    xyz = floats(None if node is None else node.get("xyz"), 3, 0.0, f"{where} origin xyz")
    rpy = floats(None if node is None else node.get("rpy"), 3, 0.0, f"{where} origin rpy")
    return spatial.transform(spatial.rpy_to_matrix(np.array(rpy)), xyz)


def _joint(element: ET.Element, links: set[str]) -> _UrdfJoint:
    name = element.get("name")
    kind = element.get("type")
    where = f"joint {name!r}"
    if not name:
        raise InvalidInputError("URDF joint without a name")
    if kind not in _KNOWN:
        raise InvalidInputError(f"URDF {where}: unknown joint type {kind!r}")
    if kind in ("floating", "planar"):
        raise InvalidInputError(f"URDF {where}: {kind} joints are not supported in a serial arm")
    ends = []
    for tag in ("parent", "child"):
        node = element.find(tag)
        link = None if node is None else node.get("link")
        if link is None:
            raise InvalidInputError(f"URDF {where}: missing <{tag} link=...>")
        if link not in links:
            raise InvalidInputError(f"URDF {where}: {tag} link {link!r} is not defined")
        ends.append(link)
    axis_node = element.find("axis")
    axis = np.array(
        floats(None if axis_node is None else axis_node.get("xyz"), 3, 0.0, f"{where} axis")
        if axis_node is not None
        else [1.0, 0.0, 0.0]
    )
    if kind in _MOVING:
        norm = float(np.linalg.norm(axis))
        if norm < 1e-12:
            raise InvalidInputError(f"URDF {where}: axis is zero")
        axis = axis / norm
    return _UrdfJoint(
        name,
        kind,
        ends[0],
        ends[1],
        origin(element, where),
        (float(axis[0]), float(axis[1]), float(axis[2])),
        _limits(element, kind, where),
    )


def _limits(element: ET.Element, kind: str, where: str) -> tuple[float, float, float]:
    """The joint's (lower, upper, velocity) limits; a velocity of 0 or none is ``inf``
    (not given: see the module docstring), a negative or NaN one an error."""
    node = element.find("limit")
    velocity = math.inf
    if node is not None and node.get("velocity") is not None:
        velocity = float(node.get("velocity", "inf"))
        if math.isnan(velocity) or velocity < 0:
            raise InvalidInputError(f"URDF {where}: velocity limit must be >= 0, got {velocity}")
        velocity = velocity or math.inf
    if kind in ("continuous", "fixed"):
        return -math.inf, math.inf, velocity
    if node is None:
        raise InvalidInputError(f"URDF {where}: a {kind} joint needs a <limit lower upper>")
    lower, upper = (floats(node.get(key), 1, 0.0, f"{where} limit {key}")[0] for key in ("lower", "upper"))
    if lower > upper:
        raise InvalidInputError(f"URDF {where}: limit lower {lower} > upper {upper}")
    return lower, upper, velocity


def parse_urdf(
    source: str | Path | UrdfDocument, base: str | None = None, tip: str | None = None
) -> UrdfChain:
    """The chain of a URDF (a file path, XML text or a :class:`UrdfDocument`) from ``base``
    (default: the root link) to ``tip``."""
    root = read(source)
    links, parent_of, children = _tree(root)
    base = _base_link(base, links, parent_of)
    path = _path(base, tip, set(links), parent_of, children)
    _reject_mimics(root, path)
    chain, moving = _steps(base, path)
    if not moving:
        raise InvalidInputError(
            f"the chain from {base!r} to {path[-1].child if path else base!r} has no moving joint"
        )
    return UrdfChain(root.get("name", "urdf_robot"), moving, chain, path[-1].child)


def _tree(root: ET.Element) -> tuple[list[str], dict[str, _UrdfJoint], dict[str, list[_UrdfJoint]]]:
    """The URDF's links in file order, each child link's joint from its parent and each
    link's joints to its children, checked to form a tree."""
    links = [link.get("name") or "" for link in root.findall("link")]
    if "" in links or not links:
        raise InvalidInputError("URDF needs <link name=...> elements, each with a name")
    names = set(links)
    joints = [_joint(element, names) for element in root.findall("joint")]
    parent_of: dict[str, _UrdfJoint] = {}
    children: dict[str, list[_UrdfJoint]] = {name: [] for name in names}
    for j in joints:
        if j.child in parent_of:
            raise InvalidInputError(
                f"URDF link {j.child!r} has two parents ({parent_of[j.child].name!r} and {j.name!r})"
            )
        parent_of[j.child] = j
        children[j.parent].append(j)
    _reject_cycles(parent_of)
    return links, parent_of, children


def _base_link(base: str | None, links: list[str], parent_of: dict[str, _UrdfJoint]) -> str:
    """``base``, checked to be a link, or the tree's one root link."""
    if base is None:
        roots = [name for name in links if name not in parent_of]
        if len(roots) != 1:
            raise InvalidInputError(f"URDF has {len(roots)} root links {roots}; pass base=")
        return roots[0]
    if base not in links:
        raise InvalidInputError(f"base link {base!r} is not in the URDF; links: {sorted(set(links))}")
    return base


def _reject_mimics(root: ET.Element, path: list[_UrdfJoint]) -> None:
    """Refuse a moving joint on the chain that mimics another (a serial chain has no coupling)."""
    mimics = {element.get("name") for element in root.findall("joint") if element.find("mimic") is not None}
    for j in path:
        if j.name in mimics and j.kind in _MOVING:
            raise InvalidInputError(
                f"URDF joint {j.name!r} on the chain mimics another joint; "
                "coupled joints are not supported in a serial chain"
            )


def _steps(base: str, path: list[_UrdfJoint]) -> tuple[list[Step], list[Joint]]:
    """The chain's steps along ``path`` (each joint's origin, its motion if it moves, its
    child's frame) and its moving joints."""
    chain: list[Step] = [Frame(base)]
    moving: list[Joint] = []
    for j in path:
        chain.append(Fixed(j.origin))
        if j.kind in _MOVING:
            lower, upper, velocity = j.limits
            chain.append(Move(len(moving)))
            kind: Literal["revolute", "prismatic"] = "prismatic" if j.kind == "prismatic" else "revolute"
            moving.append(Joint(j.name, kind, j.axis, 0.0, lower, upper, velocity))
        chain.append(Frame(j.child))
    return chain, moving


def _reject_cycles(parent_of: dict[str, _UrdfJoint]) -> None:
    for start in parent_of:
        seen = {start}
        link = start
        while link in parent_of:
            link = parent_of[link].parent
            if link in seen:
                raise InvalidInputError(f"URDF joints form a cycle through link {link!r}")
            seen.add(link)


def _path(
    base: str,
    tip: str | None,
    names: set[str],
    parent_of: dict[str, _UrdfJoint],
    children: dict[str, list[_UrdfJoint]],
) -> list[_UrdfJoint]:
    if tip is None:
        path, link = [], base
        while children[link]:
            if len(children[link]) > 1:
                options = [j.child for j in children[link]]
                raise InvalidInputError(f"URDF tree branches at link {link!r} into {options}; pass tip=")
            path.append(children[link][0])
            link = path[-1].child
        return path
    if tip not in names:
        raise InvalidInputError(f"tip link {tip!r} is not in the URDF; links: {sorted(names)}")
    path, link = [], tip
    while link != base:
        if link not in parent_of:
            raise InvalidInputError(f"tip link {tip!r} is not on a chain from base {base!r}")
        path.append(parent_of[link])
        link = parent_of[link].parent
    return path[::-1]


def write_urdf(
    name: str,
    joints: Sequence[Joint],
    chain: Sequence[Step],
    collisions: Mapping[str, list[ET.Element]] | None = None,
) -> str:
    """URDF text of a chain (its joints and steps, :mod:`qpik.chain`). DH offsets are folded
    into the joint origins, so joint values mean the same in both models; every link carries
    a small placeholder inertia so that physics-based tools (MuJoCo) accept the file, and
    the ``<collision>`` elements given for its name."""
    root = ET.Element("robot", name=name)
    steps = list(chain)
    current = steps[0].name if isinstance(steps[0], Frame) else "world"
    if not isinstance(steps[0], Frame):
        steps.insert(0, Frame("world"))
    _link(root, current, inertia=False)
    pending = np.eye(4)
    absorbed: set[int] = set()  # frames that became a moving joint's child link
    for index, step in enumerate(steps[1:], start=1):
        if index in absorbed:
            continue
        if isinstance(step, Fixed):
            pending = pending @ step.transform
        elif isinstance(step, Frame):
            _joint_element(root, f"{current}_to_{step.name}", "fixed", current, step.name, pending)
            current, pending = step.name, np.eye(4)
        else:
            joint = joints[step.joint]
            revolute = joint.kind == "revolute"
            offset = joint.offset_transform()
            follows = steps[index + 1] if index + 1 < len(steps) else None
            child = follows.name if isinstance(follows, Frame) else f"{joint.name}_output"
            kind = (
                "prismatic"
                if not revolute
                else ("continuous" if math.isinf(joint.q_min) and math.isinf(joint.q_max) else "revolute")
            )
            element = _joint_element(root, joint.name, kind, current, child, pending @ offset)
            ET.SubElement(element, "axis", xyz=_text(joint.axis))
            limit = {"effort": "0", "velocity": repr(joint.v_max)}
            if kind != "continuous":
                limit |= {"lower": repr(joint.q_min), "upper": repr(joint.q_max)}
            ET.SubElement(element, "limit", limit)
            _link(root, child)
            if isinstance(follows, Frame):
                absorbed.add(index + 1)
            current, pending = child, np.eye(4)
    for link in root.findall("link"):
        link.extend((collisions or {}).get(link.get("name") or "", []))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def _text(values: object) -> str:
    return " ".join(repr(float(v)) for v in np.asarray(values).ravel())


def _link(root: ET.Element, name: str, inertia: bool = True) -> None:
    link = ET.SubElement(root, "link", name=name)
    if inertia:
        inertial = ET.SubElement(link, "inertial")
        ET.SubElement(inertial, "mass", value="0.01")
        ET.SubElement(inertial, "inertia", ixx="1e-5", iyy="1e-5", izz="1e-5", ixy="0", ixz="0", iyz="0")


def _joint_element(
    root: ET.Element, name: str, kind: str, parent: str, child: str, origin: np.ndarray
) -> ET.Element:
    if kind == "fixed":
        _link(root, child)
    element = ET.SubElement(root, "joint", name=name, type=kind)
    ET.SubElement(
        element, "origin", xyz=_text(origin[:3, 3]), rpy=_text(spatial.matrix_to_rpy(origin[:3, :3]))
    )
    ET.SubElement(element, "parent", link=parent)
    ET.SubElement(element, "child", link=child)
    return element
