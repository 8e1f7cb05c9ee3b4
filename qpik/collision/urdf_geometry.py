r"""A robot's collision geometry in URDF: ``<collision>`` elements read and written, and
the ``<disable_collisions>`` of an SRDF; ``<visual>`` elements read for the viewer.

Reading: ``<box size>``, ``<sphere radius>`` and ``<cylinder radius length>`` become
:class:`~qpik.collision.Box`, :class:`~qpik.collision.Sphere` and a capsule: a
cylinder with a sphere of its radius on each end (how URDF writes a capsule,
franka_description's self-collision model among others) is that exact capsule; a lone
cylinder becomes the capsule around it (its axis segment, its radius: the cylinder
plus two caps, which keeps the distances conservative; qpik has no closed-form
cylinder distances). A ``<mesh filename scale>`` becomes a
:class:`~qpik.collision.Mesh` (its convex hull; trimesh reads the file, the ``mesh``
extra): ``package://name/path`` is looked up as ``name/path`` and ``path`` under each of
``package_dirs``, then under the URDF's own folder and the one above it (as Pinocchio
does); a relative path is relative to the URDF's folder. A mesh that cannot be found
or read raises :class:`~qpik.InvalidInputError` naming the file.

Writing: a capsule as a cylinder and two spheres, the other primitives as themselves.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from qpik import spatial
from qpik.collision.geometry import LinkGeometry
from qpik.collision.mesh import Mesh
from qpik.collision.shapes import Box, Capsule, Cylinder, Shape, Sphere
from qpik.exceptions import InvalidInputError
from qpik.urdf import floats, origin, read


def read_geometry(
    source: str | Path,
    links: Iterable[str],
    package_dirs: Sequence[str | Path] = (),
    element: str = "collision",
) -> list[LinkGeometry]:
    """The collision shapes of the URDF's ``links`` (each attached to the frame of its link's
    name), named ``<collision name>`` or ``<link>_<k>``. With ``element="visual"``, the
    ``<visual>`` shapes instead, for drawing: the same primitives, and meshes as their
    triangles (not their hulls)."""
    root = read(source)
    folder = _folder(source)
    wanted = set(links)
    visual = element == "visual"
    model: list[LinkGeometry] = []
    for link in root.findall("link"):
        name = link.get("name") or ""
        if name in wanted:
            found = [
                _collision(name, k, node, folder, package_dirs, element, convex=not visual)
                for k, node in enumerate(link.findall(element))
            ]
            model += found if visual else _capsules(name, found)
    return model


def _folder(source: str | Path) -> Path | None:
    """The URDF's folder, when it was read from a file."""
    text = str(source)
    if isinstance(source, Path) or "<" not in text:
        return Path(text).resolve().parent
    return None


def _resolve(filename: str, folder: Path | None, package_dirs: Sequence[str | Path], where: str) -> Path:
    if filename.startswith("file://"):
        filename = filename[len("file://") :]
    candidates: list[Path] = []
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://") :].partition("/")
        roots = [Path(d) for d in package_dirs] + ([folder, folder.parent] if folder else [])
        for root in roots:
            candidates += [root / package / rest, root / rest]
    else:
        path = Path(filename)
        candidates.append(path if path.is_absolute() or folder is None else folder / path)
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    searched = ", ".join(str(c) for c in candidates) or "nowhere (no package_dirs, URDF given as text)"
    raise InvalidInputError(f"URDF {where}: mesh {filename!r} not found; looked in {searched}")


def _collision(
    link: str,
    k: int,
    element: ET.Element,
    folder: Path | None,
    package_dirs: Sequence[str | Path],
    kind: str = "collision",
    convex: bool = True,
) -> LinkGeometry:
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
        path = _resolve(node.get("filename") or "", folder, package_dirs, where)
        scale = floats(node.get("scale"), 3, 1.0, f"{where} mesh scale")
        shape = Mesh.load(path, scale=scale, convex=convex)
    else:
        raise InvalidInputError(f"URDF {where}: unknown shape <{node.tag}>")
    return LinkGeometry(name, link, shape, origin(element, where))


def _capsules(link: str, found: list[LinkGeometry]) -> list[LinkGeometry]:
    """Each cylinder with a sphere of its radius on each end, merged into that capsule (the
    spheres consumed); a lone cylinder, the capsule around it."""
    used: set[int] = set()
    model = []

    def cap(radius: float, end: np.ndarray) -> LinkGeometry | None:
        """An unused sphere of ``radius`` centred at ``end``."""
        for g in found:
            shape = g.shape
            same = isinstance(shape, Sphere) and abs(shape.radius - radius) < 1e-9
            if same and id(g) not in used and np.allclose(g.offset[:3, 3], end, atol=1e-9):
                return g
        return None

    for item in found:
        if not isinstance(item.shape, Cylinder):
            continue
        r, half = item.shape.radius, 0.5 * item.shape.length
        ends = [cap(r, item.offset[:3, 3] + s * half * item.offset[:3, 2]) for s in (-1.0, 1.0)]
        if ends[0] is not None and ends[1] is not None:
            used.update((id(ends[0]), id(ends[1])))
        model.append(LinkGeometry(item.name, link, Capsule(r, item.shape.length), item.offset))
    return model + [g for g in found if not isinstance(g.shape, Cylinder) and id(g) not in used]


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
