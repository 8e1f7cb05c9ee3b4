"""Notes §4 and §4.1: manipulability, how far J is from losing rank, for the two-link
planar arm, whose |J| = l1 l2 sin θ2 vanishes at θ2 = 0 and π.

    python examples/notes_4_manipulability.py [--quick] [--plot FILE]

Left: the arm in poses across its workspace, each with the ellipse its tip velocities
fill for unit joint rates (‖q̇‖ ≤ 1: the ellipse J Jᵀ), which flattens into a segment at
the stretched and folded poses. Right: Yoshikawa's measure sqrt(det(J Jᵀ)) of the
position rows, computed from qpik's Jacobian, against the notes' l1 l2 |sin θ2|.
"""

import numpy as np

import qpik
from qpik.demos import gallery

args = gallery.arguments(__doc__, "notes_4_manipulability")
arm = qpik.robots.planar_2link()  # l1 = l2 = 1 m
rows = list(arm.twist_rows(position_only=True))
fig, axes = gallery.figure(1, 2, 12, 5.2)
ax = axes[0, 0]
circle = np.linspace(0, 2 * np.pi, 60)
unit = np.vstack((np.cos(circle), np.sin(circle)))
for theta1, theta2 in [(1.9, 2.9), (1.45, 2.2), (1.05, 1.5), (0.75, 0.9), (0.45, 0.35), (0.18, 0.02)]:
    q = np.array([theta1, theta2])
    J = arm.jacobian(q)[rows]
    elbow, tip = arm.fk(q, "link1")[:2, 3], arm.fk(q)[:2, 3]
    ax.plot([0, elbow[0], tip[0]], [0, elbow[1], tip[1]], "o-", color="0.55", lw=2, ms=4)
    U, sigma, _ = np.linalg.svd(J)
    ellipse = tip[:, None] + 0.25 * U @ np.diag(sigma) @ unit  # tip velocities for ‖q̇‖ = 1, scaled 1/4
    w = qpik.manipulability(J)
    ax.plot(ellipse[0], ellipse[1], lw=1.5, label=f"θ2 = {theta2:.2f}: w = {w:.3f}")
ax.plot(0, 0, "ks")
ax.set_ylim(-0.3, 2.5)
ax.set_aspect("equal")
ax.set_xlabel("x (m)")
ax.set_ylabel("y (m)")
ax.legend(fontsize=7, loc="upper left")
ax.set_title("tip velocity ellipses for ‖q̇‖ = 1 (drawn at 1/4 scale)", fontsize=9)

theta2 = np.linspace(-np.pi, np.pi, 61 if args.quick else 361)
measured = np.array([qpik.manipulability(arm.jacobian(np.array([0.3, t]))[rows]) for t in theta2])
analytic = np.abs(np.sin(theta2))  # l1 l2 |sin θ2| with l1 = l2 = 1
print(
    f"two-link arm: Yoshikawa's w against l1 l2 |sin θ2| on {theta2.size} poses: "
    f"largest gap {np.abs(measured - analytic).max():.1e}"
)
for t in (0.0, np.pi / 2, np.pi):
    J = arm.jacobian(np.array([0.3, t]))[rows]
    print(
        f"  θ2 = {t:5.3f}: w = {qpik.manipulability(J):.3e}, "
        f"singular values {np.array2string(np.linalg.svd(J, compute_uv=False), precision=3)}"
    )
ax = axes[0, 1]
ax.plot(theta2, measured, lw=3, alpha=0.5, label="qpik.manipulability(J[x, y])")
ax.plot(theta2, analytic, "k--", lw=1, label="notes: l1 l2 |sin θ2|")
for singular in (-np.pi, 0.0, np.pi):
    ax.axvline(singular, color="r", lw=0.8)
ax.set_xlabel("θ2 (rad)")
ax.set_ylabel("manipulability")
ax.set_xticks([-np.pi, -np.pi / 2, 0, np.pi / 2, np.pi], ["−π", "−π/2", "0", "π/2", "π"])
ax.legend(fontsize=8)
ax.set_title("singular (red) at θ2 = 0 (stretched) and ±π (folded)", fontsize=9)
gallery.save(fig, "§4: manipulability of the two-link arm", args.plot)
