"""Where the UR5e's tool can go, and how well: a reachability map over a horizontal slice.

Every 4 cm square of a 1.6 m × 1.6 m slice at z = 0.3 m is a position target; the map
shows which the arm reaches (inverse kinematics on every one, in parallel over the
machine's cores) and the Yoshikawa manipulability at the solution found (the notes §4:
it falls to zero at the edge of the workspace and near the base's axis). Position-only
targets leave the wrist free, so which of the arm's configurations the solver lands in
varies from point to point, and so does the manipulability: the speckle on one side.

    python examples/reachability_map.py [--quick] [--plot FILE]
"""

import numpy as np

import qpik
from qpik.demos import gallery

args = gallery.arguments(__doc__, "reachability_map")
robot = qpik.robots.ur5e()
resolution = 0.16 if args.quick else 0.04
grid = qpik.reachability(
    robot, [(-0.8, 0.8), (-0.8, 0.8), (0.29, 0.31)], resolution=resolution, progress=False
)
fraction, measure = grid.fraction[:, :, 0], grid.manipulability[:, :, 0]
print(f"{robot.name}: {fraction.size} points at z = {grid.z[0]:.2f} m, {100 * fraction.mean():.1f} % reached")
print(f"  manipulability: max {np.nanmax(measure):.4f}, median {np.nanmedian(measure):.4f} where reached")

fig, axes = gallery.figure(1, 2, 11, 4.6)
left, right = axes[0]
extent = (grid.x[0], grid.x[-1], grid.y[0], grid.y[-1])
reached = left.imshow(fraction.T, origin="lower", extent=extent, cmap="Greens", vmin=0, vmax=1)
left.set_title("reached")
key = fig.colorbar(reached, ax=left, ticks=[0, 1])
key.ax.set_yticklabels(["not\nreached", "reached"])
shown = right.imshow(measure.T, origin="lower", extent=extent, cmap="viridis")
right.set_title("Yoshikawa manipulability")
fig.colorbar(shown, ax=right, label="w = √det(J Jᵀ), the 6×6 J")
for ax in (left, right):
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
gallery.save(fig, f"{robot.name} at z = {grid.z[0]:.2f} m", args.plot)
