r"""Compiled signed distances of convex shapes without a closed form here: convex meshes,
cylinders, two boxes, and each of them against the primitives.

The distance is computed in C (``native/convex.c``: GJK on the shapes' support
functions, EPA for the depth of an overlap, a hull's support by climbing its vertex
graph) and reaches CasADi as an external function of the same form as the closed-form
contacts of :mod:`qpik.collision.screening`: ``(size_a, T_a, size_b, T_b)`` → signed
distance, witness point on each shape and unit normal from a to b. The shapes'
dimensions are inputs (:func:`shape_data`), so one function serves every pair of the
same kinds and sizes. Generated code that calls such a function is compiled with its
C source (:func:`qpik.compiled.register_source`), so the collision loop calls GJK
directly; CasADi's virtual machine calls it through its own small library.

Without a C compiler nothing here exists (:func:`contact_function` returns None), and
the collision constraint measures these pairs with python-fcl instead.
"""

from __future__ import annotations

import functools
import weakref

import casadi as ca
import numpy as np

from qpik.collision.mesh import Mesh
from qpik.collision.shapes import Box, Capsule, Cylinder, HalfSpace, Shape, Sphere
from qpik.compiled import C_TYPES, c_interface, compiler, native_source, register_source, shared_library

KINDS: dict[type[Shape], int] = {Sphere: 0, Capsule: 1, Box: 2, Cylinder: 3, Mesh: 4, HalfSpace: 5}


def compiles(a: Shape, b: Shape) -> bool:
    """Whether the pair's distance can come from the compiled convex code: both convex (a
    mesh with ``convex=False`` is a python-fcl BVH), not two half-spaces, and a compiler."""
    if any(isinstance(s, Mesh) and not s.convex for s in (a, b)):
        return False
    if isinstance(a, HalfSpace) and isinstance(b, HalfSpace):
        return False
    return type(a) in KINDS and type(b) in KINDS and compiler() is not None


def shape_data(shape: Shape) -> np.ndarray:
    """The shape's data for ``convex.c`` (see its header): a sphere ``[r]``, a capsule or a
    cylinder ``[r, L]``, a box its edge lengths, a half-space nothing, a convex mesh its
    vertex count, the vertices extreme along ±x, ±y and ±z, its vertices, and the
    adjacency of its vertex graph (from the hull's triangles) as offsets and neighbour
    lists."""
    if isinstance(shape, Mesh):
        return _hull_data(shape)
    if isinstance(shape, Sphere):
        return np.array([shape.radius])
    if isinstance(shape, (Capsule, Cylinder)):
        return np.array([shape.radius, shape.length])
    if isinstance(shape, Box):
        return np.asarray(shape.size, dtype=float)
    if isinstance(shape, HalfSpace):
        return np.zeros(0)
    raise TypeError(f"no convex data for {shape!r}")


_HULLS: weakref.WeakKeyDictionary[Mesh, np.ndarray] = weakref.WeakKeyDictionary()


def _hull_data(mesh: Mesh) -> np.ndarray:
    if mesh in _HULLS:
        return _HULLS[mesh]
    vertices, faces = mesh.vertices, mesh.faces
    m = len(vertices)
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    edges = np.unique(np.sort(np.concatenate([edges, edges[:, ::-1]]), axis=1), axis=0)
    both = np.concatenate([edges, edges[:, ::-1]])
    both = both[np.lexsort((both[:, 1], both[:, 0]))]
    starts = np.searchsorted(both[:, 0], np.arange(m + 1))
    extremes = [np.argmax(sign * vertices[:, axis]) for axis in range(3) for sign in (1.0, -1.0)]
    data = np.concatenate(
        [[float(m)], np.asarray(extremes, float), vertices.ravel(), starts.astype(float), both[:, 1]]
    )
    data.setflags(write=False)
    _HULLS[mesh] = data
    return data


@functools.cache
def _library_source() -> str:
    return C_TYPES + native_source("qpik.collision", "convex.c")


def _wrapper(name: str, kind_a: int, size_a: int, kind_b: int, size_b: int) -> str:
    """C for the CasADi function ``name`` over ``qpik_convex_contact`` of two kinds
    (``QPIK_CONVEX_FUNCTION`` of ``convex.c``, and its interface)."""
    interface = c_interface(
        name,
        [("size_a", size_a, 1), ("T_a", 4, 4), ("size_b", size_b, 1), ("T_b", 4, 4)],
        [("distance", 1, 1), ("point_a", 3, 1), ("point_b", 3, 1), ("normal", 3, 1)],
    )
    return f"QPIK_CONVEX_FUNCTION({name}, {kind_a}, {kind_b})\n" + interface


def c_source(a: Shape, b: Shape) -> tuple[str, str]:
    """The name and the whole C source of the contact function of two shapes' kinds and
    data sizes (``convex.c`` and its CasADi wrapper), for C that calls it directly."""
    kind_a, size_a, kind_b, size_b = KINDS[type(a)], shape_data(a).size, KINDS[type(b)], shape_data(b).size
    name = _name(kind_a, size_a, kind_b, size_b)
    return name, _library_source() + _wrapper(name, kind_a, size_a, kind_b, size_b)


def _name(kind_a: int, size_a: int, kind_b: int, size_b: int) -> str:
    return f"qpik_convex_{kind_a}_{size_a}_{kind_b}_{size_b}"


@functools.cache
def _contact(kind_a: int, size_a: int, kind_b: int, size_b: int) -> ca.Function | None:
    name = _name(kind_a, size_a, kind_b, size_b)
    wrapper = _wrapper(name, kind_a, size_a, kind_b, size_b)
    register_source(name, _library_source(), wrapper)
    library = shared_library(name, _library_source() + wrapper)
    return None if library is None else ca.external(name, str(library))


def contact_of_kinds(a: type[Shape], size_a: int, b: type[Shape], size_b: int) -> ca.Function | None:
    """``(size_a, T_a, size_b, T_b)`` → (distance, point_a, point_b, normal) of two shapes of
    these types with ``size_a`` and ``size_b`` numbers of :func:`shape_data`, computed by
    ``convex.c``; None without a compiler."""
    if compiler() is None:
        return None
    return _contact(KINDS[a], size_a, KINDS[b], size_b)


def contact_function(a: Shape, b: Shape) -> ca.Function | None:
    """:func:`contact_of_kinds` for these two shapes; None where :func:`compiles` says no."""
    if not compiles(a, b):
        return None
    return contact_of_kinds(type(a), shape_data(a).size, type(b), shape_data(b).size)
