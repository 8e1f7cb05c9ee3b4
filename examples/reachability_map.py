"""Where the UR5e's tool can go, and how well: a reachability map over a horizontal slice.

Every 4 cm square of a 1.6 m × 1.6 m slice at z = 0.3 m is a position target; the map
shows which the arm reaches (inverse kinematics on every one, in parallel over the
machine's cores) and the Yoshikawa manipulability at the solution found (the notes §4:
it falls to zero at the edge of the workspace and near the base's axis). Position-only
targets leave the wrist free, so which of the arm's configurations the solver lands in
varies from point to point, and so does the manipulability: the speckle on one side.
"""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import qpik

robot = qpik.robots.ur5e()
grid = qpik.reachability(robot, [(-0.8, 0.8), (-0.8, 0.8), (0.29, 0.31)], resolution=0.04, progress=False)
fraction, measure = grid.fraction[:, :, 0], grid.manipulability[:, :, 0]
print(f"{robot.name}: {fraction.size} points at z = {grid.z[0]:.2f} m, {100 * fraction.mean():.1f} % reached")
print(f"  manipulability: max {np.nanmax(measure):.4f}, median {np.nanmedian(measure):.4f} where reached")

fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.6))
extent = (grid.x[0], grid.x[-1], grid.y[0], grid.y[-1])
left.imshow(fraction.T, origin="lower", extent=extent, cmap="Greens", vmin=0, vmax=1)
left.set_title("reached")
shown = right.imshow(measure.T, origin="lower", extent=extent, cmap="viridis")
right.set_title("Yoshikawa manipulability")
fig.colorbar(shown, ax=right)
for ax in (left, right):
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
fig.suptitle(f"{robot.name} at z = {grid.z[0]:.2f} m")
fig.tight_layout()
fig.savefig("reachability-map.png", dpi=110)
print("plot saved to reachability-map.png")
