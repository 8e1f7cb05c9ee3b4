"""Notes §4.2: the PUMA's RRR wrist, |³J_rot| = −sin θ5, singular at θ5 = 0 where the
first and third wrist axes line up: an interior singularity, where degrees of freedom
that are normally independent become redundant.

    python examples/notes_4_2_puma_wrist.py [--quick] [--plot FILE]

First the notes' determinant is checked on random poses (the world-frame rotation rows
of the wrist joints differ from ³J_rot by a rotation, which keeps the determinant).
Then the tool is asked for the same twist (0.2 rad/s about each axis) at poses whose θ5
goes from 0.6 rad to 1e-4 rad: J⁻¹ asks joint rates that grow as 1/sin θ5; the damped
and the SVD pseudo-inverses of §4.3 keep them bounded and give up the lost direction.
"""

import numpy as np

import qpik
from qpik.demos import gallery

args = gallery.arguments(__doc__, "notes_4_2_puma_wrist")
puma = qpik.robots.puma560()
rng = np.random.default_rng(0)
gaps = []
for _ in range(50 if args.quick else 500):
    q = rng.uniform(puma.q_min, puma.q_max)
    gaps.append(abs(np.linalg.det(puma.jacobian(q)[3:, 3:6]) + np.sin(q[4])))
print(
    f"PUMA 560: det of the wrist's rotation rows against −sin θ5 on {len(gaps)} random poses: "
    f"largest gap {max(gaps):.1e}"
)

theta5 = np.logspace(np.log10(0.6), -4, 25 if args.quick else 120)
twist = np.array([0.0, 0.0, 0.0, 0.2, 0.2, 0.2])
methods = {
    "J⁻¹": lambda J: np.linalg.solve(J, twist),
    "damped J⁺ (λ = 1e-3)": lambda J: qpik.pinv(J, "damped", damping=1e-3) @ twist,
    "SVD J⁺ (σ < 1e-2 σ₁ dropped)": lambda J: qpik.pinv(J, "svd", rcond=1e-2) @ twist,
}
rates = {name: [] for name in methods}
misses = {name: [] for name in methods}
for t5 in theta5:
    q = puma.q_neutral.copy()
    q[4] = t5
    J = puma.jacobian(q)
    for name, solve in methods.items():
        qd = solve(J)
        rates[name].append(np.abs(qd).max())
        misses[name].append(np.linalg.norm(J @ qd - twist))
for name in methods:
    print(
        f"  {name:<30} at θ5 = 1e-4: largest joint rate {rates[name][-1]:9.3g} rad/s, "
        f"twist missed by {misses[name][-1]:.3f}"
    )

fig, axes = gallery.figure(1, 2, 11, 4)
axes[0, 0].loglog(theta5, 0.2 / np.sin(theta5), "k:", lw=0.8, label="0.2 / sin θ5")
gallery.towards_singularity(
    axes[0],
    theta5,
    rates,
    misses,
    "θ5 (rad)",
    "largest joint rate (rad/s)",
    "‖J q̇ − ẋ‖ (twist not delivered)",
)
gallery.save(fig, "§4.2: the PUMA wrist singularity at θ5 = 0", args.plot)
