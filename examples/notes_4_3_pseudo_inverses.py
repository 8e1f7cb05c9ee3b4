"""Notes §4.3: three pseudo-inverses near a singularity: Moore–Penrose J⁺ = Jᵀ(JJᵀ)⁻¹,
damped least squares Jᵀ(JJᵀ + λI)⁻¹, and the SVD one that drops small singular values.

    python examples/notes_4_3_pseudo_inverses.py [--quick] [--plot FILE]

The three-link planar arm (1 m links, a 2×3 position Jacobian: no inverse, but every
pseudo-inverse) folds towards the stretched pose, θ2 = θ3 → 0, while its tip is asked
for 0.1 m/s along the direction it loses there (along the arm). Moore–Penrose gives the
exact, smallest rates until the Gram matrix JJᵀ is singular (qpik then refuses, rather
than return infinities); its rates grow as 1/σ_min. The damped inverse's rates never
exceed ‖ẋ‖/(2√λ); the SVD one's drop to zero along the lost direction once σ_min falls
below the threshold. Both pay with the part of ẋ they do not deliver.
"""

import numpy as np

import qpik
from qpik.demos import gallery

args = gallery.arguments(__doc__, "notes_4_3_pseudo_inverses")
arm = qpik.robots.planar_chain(3)
rows = list(arm.twist_rows(position_only=True))
LAMBDA, RCOND, SPEED = 1e-3, 1e-2, 0.1
angles = np.r_[np.logspace(0, -7, 30 if args.quick else 150), 0.0]
rates = {"Moore–Penrose": [], f"damped (λ = {LAMBDA:g})": [], f"SVD (σ < {RCOND:g} σ₁ dropped)": []}
missed = {name: [] for name in rates}
sigma_min = []
for angle in angles:
    q = np.array([0.3, angle, angle])
    J = arm.jacobian(q)[rows]
    tip = arm.fk(q)[:2, 3]
    xd = SPEED * tip / np.linalg.norm(tip)  # along the arm: lost at the stretched pose
    sigma_min.append(np.linalg.svd(J, compute_uv=False)[-1])
    for (name, store), method, option in zip(
        rates.items(),
        ("moore-penrose", "damped", "svd"),
        ({}, {"damping": LAMBDA}, {"rcond": RCOND}),
        strict=True,
    ):
        try:
            qd = qpik.pinv(J, method, **option) @ xd
        except qpik.InvalidInputError:
            qd = np.full(3, np.nan)  # no Moore–Penrose inverse at (or at rounding from) the singularity
        store.append(np.linalg.norm(qd))
        missed[name].append(np.linalg.norm(J @ qd - xd))
print(f"three-link arm folding to the stretched pose, tip asked {SPEED} m/s along the arm")
print(f"| {'pseudo-inverse':<28} | ‖q̇‖ at θ = 1e-3 | ‖q̇‖ at θ = 0 | ẋ missed at θ = 0 |")
at = int(np.argmin(np.abs(angles - 1e-3)))
for name in rates:
    final, lost = (
        (f"{rates[name][-1]:.3g}", f"{missed[name][-1]:.3g}")
        if np.isfinite(rates[name][-1])
        else ("refused",) * 2
    )
    print(f"| {name:<28} | {rates[name][at]:>15.3g} | {final:>12} | {lost:>17} |")
print(f"the damped bound ‖ẋ‖/(2√λ) = {SPEED / (2 * np.sqrt(LAMBDA)):.3f} rad/s")

fig, axes = gallery.figure(1, 2, 11, 4)
shown = np.maximum(angles, 1e-8)  # θ = 0 drawn at the right edge of the (reversed) log axis
axes[0, 0].axhline(SPEED / (2 * np.sqrt(LAMBDA)), color="k", ls=":", lw=0.8, label="‖ẋ‖ / (2√λ)")
axis = "θ2 = θ3 (rad; θ = 0 at the right edge)"
gallery.towards_singularity(axes[0], shown, rates, missed, axis, "‖q̇‖ (rad/s)", "‖J q̇ − ẋ‖ (m/s)")
gallery.save(fig, "§4.3: three pseudo-inverses as the three-link arm stretches out", args.plot)
