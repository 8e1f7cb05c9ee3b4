r"""Reachability maps: which points of a box the arm reaches, and how well (the notes' §4).

Every voxel centre of ``bounds`` at ``resolution`` becomes one target per orientation
(or one position-only target without orientations), all solved by
:func:`qpik.solve_ik_batch` (so over any executor). A voxel's *reachable fraction* is
the share of its targets solved; its *manipulability* the mean Yoshikawa measure
:math:`\sqrt{\det JJ^T}` at the solutions found (NaN where none is).
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Any

import numpy as np

from qpik._checks import finite_array, positive
from qpik.exceptions import InvalidInputError
from qpik.ik.batch import solve_ik_batch
from qpik.manipulability import manipulability
from qpik.robot import Robot


@dataclass(frozen=True)
class ReachabilityMap:
    """A reachability map over a grid of voxels.

    Attributes:
        x (numpy.ndarray): the voxel centres along x, 1-D, m.
        y (numpy.ndarray): the voxel centres along y, 1-D, m.
        z (numpy.ndarray): the voxel centres along z, 1-D, m.
        fraction (numpy.ndarray): shape ``(len(x), len(y), len(z))``, the share of the
            targets reached in each voxel, in [0, 1].
        manipulability (numpy.ndarray): the same shape, the mean Yoshikawa index of the
            solutions there (NaN where none was reached).
    """

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    fraction: np.ndarray
    manipulability: np.ndarray


def reachability(
    robot: Robot,
    bounds: Any,
    resolution: float,
    orientations: Sequence[Any] | None = None,
    executor: Executor | None = None,
    frame: str | None = None,
    progress: bool = True,
) -> ReachabilityMap:
    """The reachability map of ``frame`` (default the tip) over ``bounds`` ((x_min, x_max),
    (y_min, y_max), (z_min, z_max)) in m, voxels of ``resolution`` m; ``orientations``:
    3×3 rotations to reach at every point (default none: positions only).

    Args:
        robot: the robot.
        bounds: ``((x_min, x_max), (y_min, y_max), (z_min, z_max))``, shape ``(3, 2)``, m.
        resolution: the voxels' edge, > 0, m.
        orientations: 3×3 rotations, or None for positions only.
        executor: as for :func:`qpik.solve_ik_batch`.
        frame: the frame to place (default the tip).
        progress: show a progress bar for large batches.

    Returns:
        ReachabilityMap: the map.

    Raises:
        InvalidInputError: bounds not of shape ``(3, 2)`` with min ≤ max, or a resolution
            that is not positive.
    """
    box = finite_array(bounds, "bounds")
    if box.shape != (3, 2) or np.any(box[:, 0] > box[:, 1]):
        raise InvalidInputError(
            f"bounds must be ((x_min, x_max), (y_min, y_max), (z_min, z_max)), got {bounds!r}"
        )
    step = positive(resolution, "resolution")
    axes = [
        np.arange(lo + step / 2, hi, step) if hi - lo >= step else np.array([(lo + hi) / 2]) for lo, hi in box
    ]
    centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    rotations = (
        [np.eye(3)] if orientations is None else [finite_array(R, "orientation") for R in orientations]
    )
    targets = np.zeros((len(centres) * len(rotations), 4, 4))
    targets[:, 3, 3] = 1.0
    for k, R in enumerate(rotations):
        targets[k :: len(rotations), :3, :3] = R
    targets[:, :3, 3] = np.repeat(centres, len(rotations), axis=0)
    batch = solve_ik_batch(
        robot, targets, frame=frame, position_only=orientations is None, executor=executor, progress=progress
    )
    measure = np.full(len(targets), np.nan)
    for i in np.flatnonzero(batch.success):
        measure[i] = manipulability(robot.jacobian(batch.q[i], frame), kind="yoshikawa")
    shape = tuple(len(a) for a in axes)
    solved = batch.success.reshape(len(centres), len(rotations))
    total = np.where(solved, measure.reshape(solved.shape), 0.0).sum(axis=1)
    count = solved.sum(axis=1)
    mean = np.divide(total, count, out=np.full(len(centres), np.nan), where=count > 0)
    return ReachabilityMap(axes[0], axes[1], axes[2], solved.mean(axis=1).reshape(shape), mean.reshape(shape))
