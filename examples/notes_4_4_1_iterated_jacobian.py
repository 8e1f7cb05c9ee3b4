"""Notes §4.4.1: the iterated Jacobian method, Newton–Raphson on the pose: Δx from the
position difference and the quaternion difference Δq = q * q₀⁻¹, Δq_joint = J⁺ Δx,
until ‖Δq_joint‖ < ε (written for N = M: a 6-joint arm, whose answer is locally unique).

    python examples/notes_4_4_1_iterated_jacobian.py [--quick] [--plot FILE]

Left: the notes' six steps written out with qpik's public functions for one far target
of the UR5e (``spatial.pose_error(..., "quaternion")``, ``pinv``), against
``solve_ik(method="newton")``, which runs the same iteration compiled: ‖Δq‖ falls
quadratically once close. Right: along the 10 cm circle of §4.4, its Euler
steps drift, and the same steps followed by Newton iterations on the pose do not.
"""

import numpy as np

import qpik
from qpik import spatial
from qpik.demos import gallery

args = gallery.arguments(__doc__, "notes_4_4_1_iterated_jacobian")
ur5e = qpik.robots.ur5e()
target = ur5e.fk(ur5e.q_neutral + np.array([0.4, -0.3, 0.3, 0.4, -0.2, 0.3]))
q, steps = ur5e.q_neutral.copy(), []  # 1: q0 = q, x0 = f(q)
for _ in range(20):
    dx = spatial.pose_error(ur5e.fk(q), target, "quaternion")  # 2: Δx = x "−" x0
    J = ur5e.jacobian(q)  # 3
    dq = qpik.pinv(J, "moore-penrose") @ dx  # 4: Δq = J⁺ Δx
    q = q + dq  # 5
    steps.append(np.linalg.norm(dq))
    if steps[-1] < 1e-12:  # 6: ‖Δq‖ < ε ? stop
        break
solved = qpik.solve_ik(ur5e, target, q0=ur5e.q_neutral, method="newton", tol=1e-12, restarts=False)
print(f"UR5e, the notes' iteration written out: ‖Δq‖ = {', '.join(f'{s:.1e}' for s in steps)}")
print(
    f"  solve_ik(method='newton'): {solved.iterations} iterations, "
    f"position error {solved.position_error:.1e} m; "
    f"the two answers differ by {np.abs(solved.q - q).max():.1e} rad"
)

path = qpik.rmrc.circle(ur5e.fk(ur5e.q_neutral), radius=0.1, period=5.0)
count = 250 if args.quick else 1500
runs = {method: qpik.rmrc.follow(ur5e, path, 0.01, method, steps=count) for method in ("euler", "iterated")}
for method, run in runs.items():
    print(
        f"  UR5e on the circle, {method:>8}: largest position error {run.position_error.max() * 1e3:.3g} mm"
    )

fig, axes = gallery.figure(1, 2, 11, 4)
axes[0, 0].semilogy(np.arange(1, len(steps) + 1), steps, "o-")
axes[0, 0].set_xlabel("iteration")
axes[0, 0].set_ylabel("‖Δq‖ (rad)")
axes[0, 0].set_title("Newton–Raphson on the pose: quadratic once close", fontsize=9)
for method, run in runs.items():
    axes[0, 1].semilogy(run.t[1:], np.maximum(run.position_error[1:], 1e-16) * 1e3, label=method)
axes[0, 1].set_xlabel("time (s)")
axes[0, 1].set_ylabel("tool position error (mm)")
axes[0, 1].legend(fontsize=8)
axes[0, 1].set_title("UR5e on the circle of §4.4, Δt = 10 ms", fontsize=9)
gallery.save(fig, "§4.4.1: the iterated Jacobian method", args.plot)
