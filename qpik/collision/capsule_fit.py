r"""One capsule that holds a mesh: the fast, conservative stand-in for a link's mesh.

:func:`fit_capsule` finds a capsule (a segment from :math:`a` to :math:`b` and a radius
:math:`r`) that contains every given point, of small volume
:math:`V = \pi r^2 \lVert b - a\rVert + \tfrac43 \pi r^3`:

1. Only the vertices of the points' convex hull matter (a capsule is convex).
2. For an axis line through :math:`c` along the unit :math:`u`, each point :math:`p` has
   an axial coordinate :math:`t = (p - c)\cdot u` and a distance :math:`w` from the line.
   For a radius :math:`r \ge \max w`, the shortest segment :math:`[s_0, s_1]` on the line
   that keeps every point within :math:`r` is exact:
   :math:`s_1 = \max_p (t - h)`, :math:`s_0 = \min_p (t + h)` with
   :math:`h = \sqrt{r^2 - w^2}` (a point beyond an end must lie in that end's cap); when
   :math:`s_0 > s_1` a single point (a sphere) holds them all.
3. The radius that minimises :math:`V` for that line: the best of 24 radii from
   :math:`\max w` to that of a ball on the line holding every point (for the final line
   refined by Brent's method around it).
4. The line: of the three principal axes (PCA of the hull's vertices, through their
   centroid), the one of least volume, refined by Nelder–Mead over the axis direction
   and the line's offset (4 parameters), each candidate judged by steps 2–3.

The volume is at most that of the plain recipe on the hull's vertices (principal axis,
radius the largest distance from it, ends pulled in while every point stays inside),
which is step 2 at the radius :math:`\max w` on the principal axis. Containment holds
by construction; the radius is finally raised to the largest distance of any input point
from the segment as computed, so rounding cannot leave a point outside.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from qpik._checks import finite_array
from qpik.collision.geometry import LinkGeometry, capsule_between
from qpik.collision.mesh import Mesh
from qpik.exceptions import InvalidInputError

_RADII = 24  # radii tried per axis line (then refined by Brent's method for the result)


@dataclass(frozen=True)
class CapsuleFit:
    """A capsule holding the points: the segment from ``start`` to ``end`` (3 each, in the
    points' frame, m) and the ``radius`` (m); ``volume`` in m³."""

    start: np.ndarray
    end: np.ndarray
    radius: float

    @property
    def length(self) -> float:
        """The segment's length (m; 0 for a ball)."""
        return float(np.linalg.norm(self.end - self.start))

    @property
    def volume(self) -> float:
        """The capsule's volume (m³)."""
        return float(np.pi * self.radius**2 * self.length + 4.0 / 3.0 * np.pi * self.radius**3)


def fit_capsule(points: Any) -> CapsuleFit:
    """A capsule of small volume holding every one of ``points`` (m × 3, m ≥ 1; a single
    point gives radius 0). See the module docstring for the method."""
    from scipy.optimize import minimize  # scipy only when fitting: importing qpik stays light

    cloud = finite_array(points, "points")
    if cloud.ndim != 2 or cloud.shape[1] != 3 or len(cloud) == 0:
        raise InvalidInputError(f"points must be m × 3 with m >= 1, got shape {cloud.shape}")
    vertices = _hull_vertices(cloud)
    centre = vertices.mean(axis=0)
    spread = vertices - centre
    axes = np.linalg.eigh(spread.T @ spread)[1].T  # rows: the principal directions
    frames = [np.roll(axes, -(k + 1), axis=0) for k in range(3)]  # rows x, y, z; z: principal axis k
    size = float(np.max(np.linalg.norm(vertices - centre, axis=1))) or 1.0

    def line(x: np.ndarray, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        u = frame.T @ np.array([x[0], x[1], 1.0])
        return centre + size * (frame.T @ np.array([x[2], x[3], 0.0])), u / np.linalg.norm(u)

    def volume(x: np.ndarray, frame: np.ndarray) -> float:
        return _tightest(vertices, *line(x, frame), refine=False)[0]

    start = np.zeros(4)
    frame = min(frames, key=lambda f: volume(start, f))
    first = volume(start, frame)
    best = minimize(
        volume,
        start,
        args=(frame,),
        method="Nelder-Mead",
        options={
            "initial_simplex": np.vstack([start, 0.2 * np.eye(4)]),
            "xatol": 1e-3,
            "fatol": 1e-4 * first,
        },
    )
    x = best.x if best.fun < first else start
    _, s0, s1, radius = _tightest(vertices, *line(x, frame))
    c, u = line(x, frame)
    a, b = c + s0 * u, c + s1 * u
    return CapsuleFit(a, b, max(radius, float(np.max(_segment_distances(cloud, a, b)))))


def capsule_around(item: LinkGeometry) -> LinkGeometry:
    """``item`` with its mesh replaced by the :func:`fit_capsule` of the mesh's vertices (a
    :class:`~qpik.collision.Sphere` when the best capsule is a ball), on the same frame
    and under the same name; other shapes are returned as they are."""
    if not isinstance(item.shape, Mesh):
        return item
    fit = fit_capsule(item.shape.vertices)
    T = item.offset
    start, end = T[:3, :3] @ fit.start + T[:3, 3], T[:3, :3] @ fit.end + T[:3, 3]
    return capsule_between(item.name, item.frame, fit.radius, start, end)


def _hull_vertices(cloud: np.ndarray) -> np.ndarray:
    """The convex hull's vertices (all the points when they are too few or flat for one)."""
    from scipy.spatial import ConvexHull, QhullError

    if len(cloud) < 5:
        return cloud
    try:
        return cloud[ConvexHull(cloud).vertices]
    except QhullError:
        return cloud


def _tightest(
    points: np.ndarray, c: np.ndarray, u: np.ndarray, refine: bool = True
) -> tuple[float, float, float, float]:
    """(volume, s0, s1, radius) of the smallest capsule on the line ``c + s u`` that holds
    ``points``: the segment from ``s0`` to ``s1`` (s0 = s1 for a ball). The radius is the
    best of :data:`_RADII` between the line's largest distance and a ball's, refined by
    Brent's method around it unless ``refine`` is false."""
    from scipy.optimize import minimize_scalar

    d = points - c
    t = d @ u
    w2 = np.maximum(np.einsum("ij,ij->i", d, d) - t * t, 0.0)
    low = float(np.sqrt(w2.max()))
    middle = 0.5 * (t.max() + t.min())
    high = max(float(np.sqrt(np.max(w2 + (t - middle) ** 2))), low)  # a ball on the line holds all

    def volumes(radii: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        h = np.sqrt(np.maximum(radii[:, None] ** 2 - w2[None, :], 0.0))
        s1, s0 = np.max(t - h, axis=1), np.min(t + h, axis=1)
        return np.pi * radii**2 * np.maximum(s1 - s0, 0.0) + 4.0 / 3.0 * np.pi * radii**3, s0, s1

    radii = np.linspace(low, high, _RADII)
    k = int(np.argmin(volumes(radii)[0]))
    r = float(radii[k])
    if refine and high > low:
        bracket = (radii[max(k - 1, 0)], radii[min(k + 1, _RADII - 1)])
        refined = minimize_scalar(
            lambda x: float(volumes(np.array([x]))[0][0]), bounds=bracket, method="bounded"
        )
        if refined.fun < volumes(radii[k : k + 1])[0][0]:
            r = float(refined.x)
    v, s0, s1 = (float(value[0]) for value in volumes(np.array([r])))
    if s0 > s1:  # a ball: any point of [s1, s0] on the line is a centre
        s0 = s1 = 0.5 * (s0 + s1)
    return v, s0, s1, r


def _segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Each point's distance from the segment from ``a`` to ``b``."""
    axis = b - a
    squared = float(axis @ axis)
    s = np.zeros(len(points)) if squared == 0.0 else np.clip((points - a) @ axis / squared, 0.0, 1.0)
    return np.linalg.norm(points - (a + s[:, None] * axis), axis=1)
