"""Notes §3: resolved-motion rate control, q̇ = J⁻¹(q) ẋ, "is a bad idea": J need not be
square, and a square J can be singular. The pseudo-inverse (damped, §4.3) is the fix.

    python examples/notes_3_rmrc_inverse.py [--quick] [--plot FILE]

The two-link arm (l1 = l2 = 1 m) is asked to move its tip along +x at 0.4 m/s, from
inside its workspace out past its edge (2 m from the base), by RMRC integrated with
Euler steps of 10 ms: with J⁻¹ the joint rates grow as 1/sin θ2 towards the stretched
pose and explode there; with the damped pseudo-inverse they stay bounded and the tip
stops at the edge. And the Panda's Jacobian is 6×7: it has no inverse, while J⁺ gives
the smallest of its infinitely many exact solutions.
"""

import numpy as np

import qpik
from qpik.demos import gallery

args = gallery.arguments(__doc__, "notes_3_rmrc_inverse")
arm = qpik.robots.planar_2link()
rows = list(arm.twist_rows(position_only=True))  # x, y
dt, speed = 0.01, np.array([0.4, 0.0])
steps = 300  # (fast: --quick runs the same)
start = np.array([-0.6, 2.0])


def rmrc(inverse: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times, joint-rate norms and tip positions of RMRC with ``inverse``."""
    q, t, rates, tips = start.copy(), [], [], []
    for k in range(steps):
        J = arm.jacobian(q)[rows]
        with np.errstate(all="ignore"):
            qd = (
                np.linalg.inv(J) @ speed
                if inverse == "inverse"
                else qpik.pinv(J, "damped", damping=1e-3) @ speed
            )
        if not np.all(np.isfinite(qd)) or np.linalg.norm(qd) > 1e6:
            break  # the inverse has blown up
        q = q + dt * qd
        t.append((k + 1) * dt)
        rates.append(np.linalg.norm(qd))
        tips.append(arm.fk(q)[:2, 3])
    return np.array(t), np.array(rates), np.array(tips)


runs = {"J⁻¹": rmrc("inverse"), "damped J⁺ (γ = 1e-3)": rmrc("damped")}
print("two-link arm, tip driven along +x at 0.4 m/s past the edge of its workspace")
for name, (t, rates, tips) in runs.items():
    print(
        f"  {name:<22} ran {t[-1]:.2f} s, largest joint rate {rates.max():10.3g} rad/s, "
        f"tip ends {np.linalg.norm(tips[-1]):.4f} m from the base"
    )

panda = qpik.robots.panda()
J = panda.jacobian(panda.q_neutral)
xd = np.array([0.1, 0.0, 0.05, 0.0, 0.0, 0.2])
try:
    np.linalg.inv(J)
except np.linalg.LinAlgError as exc:
    print(f"Panda: J is {J.shape[0]}×{J.shape[1]}; np.linalg.inv(J): LinAlgError: {exc}")
qd = qpik.pinv(J, "moore-penrose") @ xd
other = qd + 0.5 * qpik.nullspace(J)[:, 0]  # another exact solution: add self-motion
print(
    f"  J⁺ẋ: ‖Jq̇ − ẋ‖ = {np.linalg.norm(J @ qd - xd):.1e}, ‖q̇‖ = {np.linalg.norm(qd):.4f} rad/s; "
    f"with self-motion added: ‖Jq̇ − ẋ‖ = {np.linalg.norm(J @ other - xd):.1e}, "
    f"‖q̇‖ = {np.linalg.norm(other):.4f}"
)

fig, axes = gallery.figure(1, 2, 11, 4)
for name, (t, rates, tips) in runs.items():
    axes[0, 0].semilogy(t, rates, label=name)
    axes[0, 1].plot(tips[:, 0], tips[:, 1], label=name)
axes[0, 0].set_xlabel("time (s)")
axes[0, 0].set_ylabel("‖q̇‖ (rad/s)")
axes[0, 0].legend(fontsize=8)
edge = np.linspace(0.15, 0.25, 50)
axes[0, 1].plot(2 * np.cos(edge), 2 * np.sin(edge), "k--", lw=0.8, label="edge of the workspace")
axes[0, 1].set_xlabel("x (m)")
axes[0, 1].set_ylabel("y (m)")
axes[0, 1].set_title("tip path (the edge is 2 m from the base)", fontsize=9)
axes[0, 1].legend(fontsize=8)
gallery.save(
    fig, "§3: RMRC with J⁻¹ against a pseudo-inverse (two-link arm driven past its reach)", args.plot
)
