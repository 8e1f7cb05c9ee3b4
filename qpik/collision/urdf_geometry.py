r"""A robot's collision geometry in URDF: ``<collision>`` elements read and written, and
the ``<disable_collisions>`` of an SRDF; ``<visual>`` elements read for the viewer.

Reading: ``<box size>``, ``<sphere radius>`` and ``<cylinder radius length>`` become
:class:`~qpik.collision.Box`, :class:`~qpik.collision.Sphere` and
:class:`~qpik.collision.Cylinder`, except that a cylinder with a sphere of its radius
centred on each end of its axis, on the same link (how URDF writes a capsule:
franka_description's ``panda_collision.urdf`` and many ``*_collision`` models), is
that one :class:`~qpik.collision.Capsule`, the two spheres consumed: the cylinder's
own when the spheres sit exactly on its ends, else (a file's rounded angles move the
ends, by up to 1 % of the radius here) the capsule between the spheres' centres grown
by that gap, which holds all three shapes. A ``<mesh filename
scale>`` becomes a :class:`~qpik.collision.Mesh` (its convex hull; trimesh reads the
file, pycollada a COLLADA one: the ``mesh`` extra).

Mesh files are found as ROS and Pinocchio find them (:func:`resolve`). A
``package://name/path`` URI is ``path`` under the first of these folders that holds
it:

1. each of ``package_dirs``: its subfolder ``name``, or the folder itself;
2. each folder of ``ROS_PACKAGE_PATH`` (``os.pathsep``-separated): its subfolder
   ``name``, or the folder itself when it is that package (named so, or its
   ``package.xml`` says so);
3. each prefix of ``AMENT_PREFIX_PATH``: ``<prefix>/share/name``;
4. each ancestor of the URDF's folder, nearest first: the ancestor itself when it is
   named ``name``, its subfolder ``name``, or its ``share/name`` (so the files of an
   installed description package, such as ``example-robot-data``'s, load with no
   argument);
5. the URDF's folder and the one above it, as the package under another name (a
   clone of ``arm_description`` called ``arm_description-main``).

A ``file://`` URI is a path (percent-decoded); a path that is not absolute is relative
to the URDF's folder (to the working directory for URDF text).

A mesh that cannot be found or read leaves its link without that shape: the reader
returns it as a :class:`MissingMesh` (file and reason) beside the shapes it read, and
:meth:`qpik.Robot.from_urdf` warns once and keeps the record (``missing_geometry``), so
that the kinematics always load and collision checking refuses an arm with holes in
its model. A malformed element (a ``<box>`` without its size, an unknown shape) is an
error in the file and raises :class:`~qpik.InvalidInputError`.

Writing: a capsule as a cylinder and two spheres, the other primitives as themselves.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from qpik import spatial
from qpik.collision.geometry import LinkGeometry, capsule_between
from qpik.collision.mesh import Mesh
from qpik.collision.shapes import Box, Capsule, Cylinder, Shape, Sphere
from qpik.exceptions import InvalidInputError
from qpik.urdf import UrdfDocument, document, floats, origin, read

PackageDirs = str | Path | Sequence[str | Path]
_CAP_GAP = 0.01  # of the radius: how far a cap's centre may be from its cylinder's end


@dataclass(frozen=True)
class MissingMesh:
    """A mesh of ``link`` that could not be loaded: the ``filename`` as the URDF writes it,
    and why (``problem``: "not found", or the reader's message)."""

    link: str
    filename: str
    problem: str

    @property
    def not_found(self) -> bool:
        """Whether no file was found (rather than found and unreadable)."""
        return self.problem == "not found"


@dataclass(frozen=True)
class UrdfGeometry:
    """What :func:`read_geometry` read: the ``shapes``, and the meshes it could not load."""

    shapes: tuple[LinkGeometry, ...]
    missing: tuple[MissingMesh, ...]


def read_geometry(
    source: str | Path | UrdfDocument,
    links: Iterable[str],
    package_dirs: PackageDirs = (),
    element: str = "collision",
) -> UrdfGeometry:
    """The collision shapes of the URDF's ``links`` (each attached to the frame of its link's
    name), named ``<collision name>`` or ``<link>_<k>``, and the meshes that could not be
    loaded. With ``element="visual"``, the ``<visual>`` shapes instead, for drawing: the
    same primitives (no capsules merged), and meshes as their triangles (not their hulls).
    ``package_dirs`` is one folder or several (see the module docstring)."""
    urdf = document(source)
    dirs = [Path(package_dirs)] if isinstance(package_dirs, str | Path) else [Path(d) for d in package_dirs]
    wanted = set(links)
    visual = element == "visual"
    shapes: list[LinkGeometry] = []
    missing: list[MissingMesh] = []
    for link in urdf.root.findall("link"):
        name = link.get("name") or ""
        if name not in wanted:
            continue
        found = []
        for k, node in enumerate(link.findall(element)):
            item = _shape(name, k, node, urdf.path, dirs, element, convex=not visual)
            if isinstance(item, MissingMesh):
                missing.append(item)
            else:
                found.append(item)
        shapes += found if visual else _capsules(name, found)
    return UrdfGeometry(tuple(shapes), tuple(missing))


def resolve(filename: str, urdf: Path | None = None, package_dirs: Sequence[Path] = ()) -> Path | None:
    """The file a URDF's mesh ``filename`` (a ``package://`` or ``file://`` URI, or a path)
    names, found as the module docstring says, or ``None``. ``urdf`` is the URDF file's
    path (``None`` for URDF text)."""
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://") :].partition("/")
        for root in _package_roots(package, urdf, package_dirs):
            if (root / rest).is_file():
                return root / rest
        return None
    path = Path(unquote(filename[len("file://") :]) if filename.startswith("file://") else filename)
    if not path.is_absolute() and urdf is not None:
        path = urdf.parent / path
    return path if path.is_file() else None


def _package_roots(package: str, urdf: Path | None, package_dirs: Sequence[Path]) -> Iterator[Path]:
    """The folders that may be ``package``'s root, in search order."""
    for folder in package_dirs:
        yield from (folder / package, folder)
    for entry in _environment_paths("ROS_PACKAGE_PATH"):
        yield entry / package
        if _is_package(entry, package):
            yield entry
    for prefix in _environment_paths("AMENT_PREFIX_PATH"):
        yield prefix / "share" / package
    if urdf is not None:
        folder = urdf.parent
        for ancestor in (folder, *folder.parents):
            if ancestor.name == package:
                yield ancestor
            yield from (ancestor / package, ancestor / "share" / package)
        yield from (folder, folder.parent)


def _environment_paths(variable: str) -> list[Path]:
    return [Path(entry) for entry in os.environ.get(variable, "").split(os.pathsep) if entry]


def _is_package(folder: Path, package: str) -> bool:
    """Whether ``folder`` is the ROS package ``package``: named so, or so says its manifest."""
    if folder.name == package:
        return True
    manifest = folder / "package.xml"
    if not manifest.is_file():
        return False
    try:
        name = ET.parse(manifest).getroot().findtext("name")
    except ET.ParseError:
        return False
    return name is not None and name.strip() == package


def _shape(
    link: str,
    k: int,
    element: ET.Element,
    urdf: Path | None,
    package_dirs: Sequence[Path],
    kind: str = "collision",
    convex: bool = True,
) -> LinkGeometry | MissingMesh:
    where = f"link {link!r} {kind} {k}"
    name = element.get("name") or f"{link}_{k}"
    geometry = element.find("geometry")
    shapes = [] if geometry is None else list(geometry)
    if len(shapes) != 1:
        raise InvalidInputError(f"URDF {where}: <geometry> needs exactly one shape")
    node = shapes[0]
    shape: Shape
    if node.tag == "box":
        shape = Box(floats(node.get("size"), 3, 0.0, f"{where} box size"))
    elif node.tag == "sphere":
        shape = Sphere(floats(node.get("radius"), 1, 0.0, f"{where} sphere radius")[0])
    elif node.tag == "cylinder":
        radius = floats(node.get("radius"), 1, 0.0, f"{where} cylinder radius")[0]
        shape = Cylinder(radius, floats(node.get("length"), 1, 0.0, f"{where} cylinder length")[0])
    elif node.tag == "mesh":
        filename = node.get("filename") or ""
        if not filename:
            raise InvalidInputError(f"URDF {where}: <mesh> needs a filename")
        scale = floats(node.get("scale"), 3, 1.0, f"{where} mesh scale")
        path = resolve(filename, urdf, package_dirs)
        if path is None:
            return MissingMesh(link, filename, "not found")
        try:
            shape = Mesh.load(path, scale=scale, convex=convex)
        except InvalidInputError as exc:
            return MissingMesh(link, filename, str(exc))
    else:
        raise InvalidInputError(f"URDF {where}: unknown shape <{node.tag}>")
    return LinkGeometry(name, link, shape, origin(element, where))


def _capsules(link: str, found: list[LinkGeometry]) -> list[LinkGeometry]:
    """Each cylinder with a sphere of its radius centred on each end of its axis (see
    :func:`_caps`), merged into that capsule in the cylinder's place, the spheres consumed;
    every other shape, and a cylinder without both caps, as it is."""
    used: set[int] = set()
    merged: dict[int, LinkGeometry] = {}
    for item in found:
        shape = item.shape
        if not isinstance(shape, Cylinder):
            continue
        caps = _caps(item, shape, [g for g in found if isinstance(g.shape, Sphere) and id(g) not in used])
        if caps is not None:
            used.update(id(g) for g in caps)
            merged[id(item)] = _capsule(link, item, shape, caps)
    return [merged.get(id(g), g) for g in found if id(g) not in used]


def _ends(cylinder: LinkGeometry, shape: Cylinder) -> tuple[np.ndarray, np.ndarray]:
    """The two ends of a cylinder's axis (``shape`` is ``cylinder``'s), in its link's frame."""
    centre, axis = cylinder.offset[:3, 3], cylinder.offset[:3, 2]
    return centre - 0.5 * shape.length * axis, centre + 0.5 * shape.length * axis


def _caps(
    cylinder: LinkGeometry, shape: Cylinder, spheres: list[LinkGeometry]
) -> tuple[LinkGeometry, LinkGeometry] | None:
    """The two ``spheres`` of the cylinder's radius whose centres are nearest each end of
    its axis, when both are within 1 % of the radius of it (files write the cylinder's
    angles rounded, ``rpy="1.57 0 0"``, which moves its ends by that much)."""
    chosen: list[LinkGeometry] = []
    for end in _ends(cylinder, shape):
        same = [
            g
            for g in spheres
            if isinstance(g.shape, Sphere) and g not in chosen and abs(g.shape.radius - shape.radius) <= 1e-9
        ]
        nearest = min(same, key=lambda g: float(np.linalg.norm(g.offset[:3, 3] - end)), default=None)
        if nearest is None or np.linalg.norm(nearest.offset[:3, 3] - end) > _CAP_GAP * shape.radius:
            return None
        chosen.append(nearest)
    return chosen[0], chosen[1]


def _capsule(
    link: str, cylinder: LinkGeometry, shape: Cylinder, caps: tuple[LinkGeometry, LinkGeometry]
) -> LinkGeometry:
    """The capsule of a cylinder and its caps: the cylinder's own when the caps sit exactly
    on its ends; otherwise the one between the caps' centres, its radius grown by their
    largest distance from the cylinder's ends, which holds all three shapes."""
    centres = [g.offset[:3, 3] for g in caps]
    gap = max(float(np.linalg.norm(a - b)) for a, b in zip(_ends(cylinder, shape), centres, strict=True))
    if gap <= 1e-9:
        return LinkGeometry(cylinder.name, link, Capsule(shape.radius, shape.length), cylinder.offset)
    return capsule_between(cylinder.name, link, shape.radius + gap, *centres)


def missing_message(missing: Sequence[MissingMesh], what: str, consequence: str) -> str:
    """One line on the ``what`` ("collision", "visual") meshes that could not be loaded: how
    many and on which links, the ``consequence``, the files not found (grouped by folder),
    the other files' reasons, and how to point qpik at the packages of ``package://``
    files."""
    links = ", ".join(dict.fromkeys(m.link for m in missing))
    gone = [m.filename for m in missing if m.not_found]
    reasons = [f"not found: {files_by_folder(gone)}"] if gone else []
    reasons += [m.problem for m in missing if not m.not_found]
    packages = sorted(
        {
            m.filename[len("package://") :].partition("/")[0]
            for m in missing
            if m.not_found and m.filename.startswith("package://")
        }
    )
    advice = (
        f"; pass package_dirs=[the folder that holds {' and '.join(map(repr, packages))}] "
        "(on the command line --package-dir DIR), or set ROS_PACKAGE_PATH"
        if packages
        else ""
    )
    return (
        f"{len(missing)} {what} mesh file(s) of links {links} could not be loaded ({consequence}): "
        f"{'; '.join(reasons)}{advice}"
    )


def files_by_folder(filenames: Iterable[str]) -> str:
    """File names listed folder by folder: ``a/b/ x.stl, y.stl; c/ z.dae``."""
    folders: dict[str, list[str]] = {}
    for filename in filenames:
        folder, _, leaf = filename.rpartition("/")
        folders.setdefault(folder, []).append(leaf)
    return "; ".join(
        f"{folder + '/ ' if folder else ''}{', '.join(leaves)}" for folder, leaves in folders.items()
    )


def collision_elements(geometry: Sequence[LinkGeometry]) -> dict[str, list[ET.Element]]:
    """``<collision>`` elements per frame (link) name; a capsule is a cylinder and two spheres."""
    elements: dict[str, list[ET.Element]] = {}
    for item in geometry:
        shape, T = item.shape, item.offset
        parts: list[tuple[str, dict[str, str], np.ndarray]] = []
        if isinstance(shape, Capsule):
            size = {"radius": repr(shape.radius), "length": repr(shape.length)}
            parts.append(("cylinder", size, T))
            for s in (-1.0, 1.0):
                end = T @ spatial.translation(np.array([0.0, 0.0, s * 0.5 * shape.length]))
                parts.append(("sphere", {"radius": repr(shape.radius)}, end))
        elif isinstance(shape, Cylinder):
            parts.append(("cylinder", {"radius": repr(shape.radius), "length": repr(shape.length)}, T))
        elif isinstance(shape, Sphere):
            parts.append(("sphere", {"radius": repr(shape.radius)}, T))
        elif isinstance(shape, Box):
            parts.append(("box", {"size": " ".join(repr(v) for v in shape.size)}, T))
        else:
            raise InvalidInputError(f"{item.name!r}: URDF has no {type(shape).__name__}")
        for k, (tag, attributes, pose) in enumerate(parts):
            element = ET.Element("collision", name=item.name if k == 0 else f"{item.name}_cap{k}")
            ET.SubElement(
                element,
                "origin",
                xyz=" ".join(repr(float(v)) for v in pose[:3, 3]),
                rpy=" ".join(repr(float(v)) for v in spatial.matrix_to_rpy(pose[:3, :3])),
            )
            ET.SubElement(ET.SubElement(element, "geometry"), tag, attributes)
            elements.setdefault(item.frame, []).append(element)
    return elements


def disabled_pairs(source: str | Path) -> list[tuple[str, str]]:
    """The ``<disable_collisions link1 link2>`` pairs of an SRDF file path or XML string."""
    root = read(source, "SRDF")
    pairs = []
    for element in root.iter("disable_collisions"):
        a, b = element.get("link1"), element.get("link2")
        if not a or not b:
            raise InvalidInputError("SRDF <disable_collisions> needs link1 and link2")
        pairs.append((a, b))
    return pairs
