"""Plots of a demo run (needs the ``plot`` extra, matplotlib)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from qpik.demos.circle import CircleRun
from qpik.demos.mpc import TrackingRun
from qpik.demos.obstacle import ObstacleRun


def _figure(rows: int, height: float) -> tuple[Any, Any]:
    """A figure of ``rows`` panels sharing the time axis, drawn without a display."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(rows, 1, figsize=(8, height), sharex=True)


def _save(fig: Any, title: str, path: str | Path) -> Path:
    import matplotlib.pyplot as plt

    fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_run(run: CircleRun, path: str | Path) -> Path:
    """Save joint angles, tracking error and manipulability over time to ``path``."""
    fig, axes = _figure(3, 8)
    for j, name in enumerate(run.robot.joint_names):
        axes[0].plot(run.t, run.q[:, j], label=name)
    axes[0].set_ylabel("joint angle (rad)")
    axes[0].legend(ncol=4, fontsize="small")
    axes[1].semilogy(run.t, run.error * 1e3)
    axes[1].set_ylabel("tracking error (mm)")
    axes[2].plot(run.t, run.manipulability)
    axes[2].set_ylabel("manipulability")
    axes[2].set_xlabel("time (s)")
    return _save(fig, f"{run.robot.name}: circle tracking with '{run.solver}'", path)


def plot_obstacle_run(run: ObstacleRun, path: str | Path) -> Path:
    """Save the distance to the box (with the minimum distance), the closest
    self-distance and the hand's error over time to ``path``."""
    fig, axes = _figure(2, 6)
    axes[0].plot(run.t, run.to_box * 1e3, label="arm to box")
    axes[0].plot(run.t, run.to_self * 1e3, label="arm to itself", alpha=0.7)
    axes[0].axhline(run.min_distance * 1e3, color="k", linestyle="--", label="min_distance")
    axes[0].set_ylabel("distance (mm)")
    axes[0].set_ylim(0, max(100.0, 1.1e3 * run.min_distance))
    axes[0].legend(fontsize="small")
    axes[1].semilogy(run.t, np.maximum(run.error, 1e-6) * 1e3)
    axes[1].set_ylabel("hand error (mm)")
    axes[1].set_xlabel("time (s)")
    return _save(fig, f"{run.robot.name} reaching for targets behind a box", path)


def plot_square_runs(runs: tuple[TrackingRun, ...], path: str | Path) -> Path:
    """Save the tool's path against the square (the vertical plane of the path) and each
    run's tracking error over time to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (plane, errors) = plt.subplots(1, 2, figsize=(11, 4.8), gridspec_kw={"width_ratios": [1, 1.4]})
    target = runs[0].target
    plane.plot(target[:, 1] * 1e3, target[:, 2] * 1e3, "k--", lw=1, label="path")
    for run in runs:
        plane.plot(run.tool[:, 1] * 1e3, run.tool[:, 2] * 1e3, label=run.name)
        errors.plot(run.t, run.error * 1e3, label=f"{run.name} (max {run.error.max() * 1e3:.1f} mm)")
    plane.set_aspect("equal")
    plane.set_xlabel("y (mm)")
    plane.set_ylabel("z (mm)")
    plane.legend(fontsize="small")
    errors.set_xlabel("time (s)")
    errors.set_ylabel("tool position error (mm)")
    errors.legend(fontsize="small")
    return _save(fig, "A square with sharp corners under joint velocity and acceleration limits", path)
