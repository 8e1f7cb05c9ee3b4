"""Why qpik computes convex-mesh distances itself: accuracy and cost against python-fcl and coal.

    python benchmarks/convex_distance.py [--poses N]

Pairs of the UR10's convex collision meshes (example-robot-data), a mesh against a box,
a cylinder against a mesh and two boxes, at N random relative poses. For each library:
the median cost of one distance with witness points, and the largest error against coal
at a GJK tolerance of 1e-12 (the referee) over the separated poses and over the
overlapping ones (python-fcl's distance is unsigned: 0 in contact, so its overlap error
is the depth it cannot report).

qpik's figure is the compiled convex contact (``qpik.collision.convex``) called from a C
loop over all poses, as the collision loop calls it (no Python per pair); the
others are called from Python once per pose, which is how a per-pair numpy path meets
them, so their figures include that call.
"""

from __future__ import annotations

import argparse
import ctypes
import functools
import sys
import time
from collections.abc import Callable
from pathlib import Path

import coal
import fcl
import numpy as np

from qpik.collision import Box, Cylinder
from qpik.collision.convex import c_source, shape_data
from qpik.collision.mesh import Mesh, fcl_shape
from qpik.collision.shapes import Shape
from qpik.compiled import shared_library
from qpik.spatial import random_transform


def _meshes() -> Path:
    for entry in map(Path, sys.path):
        folder = entry / "cmeel.prefix/share/example-robot-data/robots/ur_description/meshes/ur10/collision"
        if folder.is_dir():
            return folder
    raise SystemExit("example-robot-data is not installed: pip install example-robot-data")


def _coal(shape: Shape) -> object:
    if isinstance(shape, Mesh):
        vertices, triangles = coal.StdVec_Vec3s(), coal.StdVec_Triangle()
        for v in shape.vertices:
            vertices.append(v)
        for f in shape.faces:
            triangles.append(coal.Triangle(*map(int, f)))
        return coal.Convex(vertices, triangles)
    if isinstance(shape, Cylinder):
        return coal.Cylinder(shape.radius, shape.length)
    assert isinstance(shape, Box)
    return coal.Box(*shape.size)


def _coal_distance(a: object, T_a: np.ndarray, b: object, T_b: np.ndarray, tolerance: float) -> float:
    request = coal.DistanceRequest()
    request.gjk_tolerance = tolerance
    request.enable_signed_distance = True
    result = coal.DistanceResult()
    pose_a, pose_b = coal.Transform3s(T_a[:3, :3], T_a[:3, 3]), coal.Transform3s(T_b[:3, :3], T_b[:3, 3])
    coal.distance(a, pose_a, b, pose_b, request, result)
    return float(result.min_distance)


def _fcl_distance(a: object, T_a: np.ndarray, b: object, T_b: np.ndarray) -> float:
    objects = [fcl.CollisionObject(g, fcl.Transform(T[:3, :3], T[:3, 3])) for g, T in ((a, T_a), (b, T_b))]
    result = fcl.DistanceResult()
    return float(fcl.distance(*objects, fcl.DistanceRequest(enable_nearest_points=True), result))


_LOOP = r"""
CASADI_SYMBOL_EXPORT void qpik_bench_loop(const double* data_a, const double* data_b,
                                          const double* poses, long count, double* out) {
  const double identity[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  double p_a[3], p_b[3], n[3];
  const casadi_real* arg[4];
  casadi_real* res[4];
  long k;
  arg[0] = data_a; arg[1] = identity; arg[2] = data_b;
  res[1] = p_a; res[2] = p_b; res[3] = n;
  for (k = 0; k < count; ++k) {
    arg[3] = poses + 16 * k; res[0] = out + k;
    @NAME@(arg, res, 0, 0, 0);
  }
}
"""


def _qpik(a: Shape, b: Shape, T_b: list[np.ndarray]) -> tuple[float, np.ndarray]:
    """µs per distance and the distances of the compiled contact, called from a C loop
    over the poses of b (a at the origin): how the collision loop calls it."""
    name, source = c_source(a, b)
    library = shared_library(f"{name}_bench", source + _LOOP.replace("@NAME@", name))
    assert library is not None, "qpik's convex distances need a C compiler"
    loop = ctypes.CDLL(str(library)).qpik_bench_loop
    double_p = ctypes.POINTER(ctypes.c_double)
    loop.argtypes = [double_p, double_p, double_p, ctypes.c_long, double_p]
    data_a, data_b = np.ascontiguousarray(shape_data(a)), np.ascontiguousarray(shape_data(b))
    poses = np.ascontiguousarray(np.stack([T.T for T in T_b]))  # column-major, as CasADi's
    out = np.zeros(len(T_b))
    args = [x.ctypes.data_as(double_p) for x in (data_a, data_b, poses)]
    loop(*args, len(T_b), out.ctypes.data_as(double_p))  # warm
    start = time.perf_counter()
    loop(*args, len(T_b), out.ctypes.data_as(double_p))
    return (time.perf_counter() - start) / len(T_b) * 1e6, out.copy()


def _per_call(distance: Callable[[np.ndarray], float], T_b: list[np.ndarray]) -> tuple[float, np.ndarray]:
    """µs per distance and the distances of a Python call per pose."""
    start = time.perf_counter()
    values = np.array([distance(T) for T in T_b])
    return (time.perf_counter() - start) / len(T_b) * 1e6, values


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=2000)
    args = parser.parse_args()
    folder = _meshes()
    forearm, wrist = Mesh.load(folder / "forearm.stl"), Mesh.load(folder / "wrist1.stl")
    box, rod = Box([0.1, 0.3, 0.2]), Cylinder(0.05, 0.3)
    cases = [("forearm – wrist_1 meshes", forearm, wrist), ("forearm mesh – box", forearm, box)]
    cases += [("cylinder – wrist_1 mesh", rod, wrist), ("box – box", box, Box([0.2, 0.1, 0.15]))]
    rng = np.random.default_rng(0)
    print(f"{args.poses} random relative poses per pair; errors against coal at GJK tolerance 1e-12\n")
    header = ["pair", "library", "µs apart", "worst error apart (m)"]
    header += ["µs overlapping", "worst error overlapping (m)"]
    print("| " + " | ".join(header) + " |")
    print("|---|---|---|---|---|---|")
    for label, a, b in cases:
        T_b = [random_transform(rng, 0.25) for _ in range(args.poses)]
        coal_a, coal_b = _coal(a), _coal(b)
        origin = np.eye(4)
        reference = np.array([_coal_distance(coal_a, origin, coal_b, T, 1e-12) for T in T_b])
        runs = {
            "qpik (compiled GJK/EPA)": functools.partial(_qpik, a, b),
            "python-fcl (unsigned)": functools.partial(_per_call, _fcl(a, b)),
            "coal (tolerance 1e-6)": functools.partial(_per_call, _coal_at(coal_a, coal_b, 1e-6)),
        }
        for name, run in runs.items():
            cells = []
            for which in (reference > 0, reference < 0):
                chosen = [T for T, keep in zip(T_b, which, strict=True) if keep]
                if not chosen:
                    cells += ["n/a", "n/a"]
                    continue
                us, values = run(chosen)
                cells += [f"{us:.2f}", f"{np.abs(values - reference[which]).max():.1e}"]
            print(f"| {label} | {name} | " + " | ".join(cells) + " |")


def _fcl(a: Shape, b: Shape) -> Callable[[np.ndarray], float]:
    """python-fcl's distance of b at a pose from a at the origin, 0 in contact."""
    geometry_a, geometry_b = fcl_shape(a), fcl_shape(b)
    return lambda T: max(_fcl_distance(geometry_a, np.eye(4), geometry_b, T), 0.0)


def _coal_at(a: object, b: object, tolerance: float) -> Callable[[np.ndarray], float]:
    """coal's signed distance of b at a pose from a at the origin."""
    return lambda T: _coal_distance(a, np.eye(4), b, T, tolerance)


if __name__ == "__main__":
    main()
