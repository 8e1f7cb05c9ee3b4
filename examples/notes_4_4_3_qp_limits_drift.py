"""Notes §4.4.3: RMRC as a constrained quadratic program, min ‖ẋ − J q̇‖² subject to the
joint limits, and with the drift term γ‖q_d − (q + Δt q̇)‖² added.

    python examples/notes_4_4_3_qp_limits_drift.py [--quick] [--plot FILE]

The two-link arm (1 m and 0.8 m links) runs a 0.4 m circle about (1.0, 0.3) m, a lap
every 2.1 s, at Δt = 10 ms. Left: with the feed-forward ẋ alone the QP integrates like
Euler and drifts; the drift term, with q_d from ``solve_ik`` along the circle, holds the
tip on it. Right: the elbow is limited to θ2 ≤ 2 rad, less than part of the circle
needs. With error correction (γ = 20/s) but no constraint the elbow goes through the
limit; with the limit as a constraint of the QP it stops there and gives up that part
of the circle instead.
"""

import numpy as np

import qpik
from qpik import constraints as qc
from qpik import spatial, tasks
from qpik.demos import gallery

args = gallery.arguments(__doc__, "notes_4_4_3_qp_limits_drift")
arm = qpik.robots.planar_2link(1.0, 0.8)
dt, steps = 0.01, (200 if args.quick else 600)
centre, radius, rate = np.array([1.0, 0.3, 0.0]), 0.4, 3.0


def circle(t: float) -> tuple[np.ndarray, np.ndarray]:
    """Pose and twist of the circle at time t."""
    p = centre + radius * np.array([np.cos(rate * t), np.sin(rate * t), 0.0])
    v = radius * rate * np.array([-np.sin(rate * t), np.cos(rate * t), 0.0])
    return spatial.translation(p), np.r_[v, np.zeros(3)]


def reference(count: int) -> np.ndarray:
    """q_d along the circle by continuation: each IK solve starts from the last answer."""
    q, out = None, []
    for k in range(count + 1):
        q = qpik.solve_ik(arm, circle(k * dt)[0], q0=q, position_only=True, restarts=False, tol=1e-12).q
        out.append(q)
    return np.array(out)


def run_qp(
    robot: qpik.Robot,
    q_d: np.ndarray,
    drift_weight: float | None = None,
    gain: float = 0.0,
    limits: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Tip errors and joint values of the QP ‖ẋ + γΔx − J q̇‖² (γ = ``gain``; 0: the notes'
    feed-forward only), with the drift term if asked, under the joint limits or not."""
    track = tasks.PositionTask(gain=gain, lm_damping=0.0)
    drift = tasks.DriftCorrectionTask(weight=drift_weight or 1.0)
    drift.set_reference(q_d[1])
    chosen = [track] if drift_weight is None else [track, drift]
    constraints = [qc.JointPositionLimits(), qc.JointVelocityLimits()] if limits else []
    controller = qpik.Controller(robot, chosen, constraints)
    q, errors, joints = q_d[0].copy(), [], []
    for k in range(steps):
        track.set_target(*circle(k * dt))
        drift.set_reference(q_d[k + 1])
        q = robot.integrate(q, controller.step(q, dt), dt)
        errors.append(np.linalg.norm(robot.fk(q)[:3, 3] - circle((k + 1) * dt)[0][:3, 3]))
        joints.append(q)
    return np.array(errors), np.array(joints)


q_d = reference(steps)
t = dt * np.arange(1, steps + 1)
open_loop, _ = run_qp(arm, q_d)
held, _ = run_qp(arm, q_d, drift_weight=1.0 / dt**2)
print(f"two-link arm on a 0.4 m circle, Δt = {dt * 1e3:.0f} ms, {steps * dt:g} s")
print(f"  QP, feed-forward only:            largest tip error {open_loop.max() * 1e3:8.3f} mm (it drifts)")
print(f"  QP with the drift term γ = 1/Δt²: largest tip error {held.max() * 1e3:8.4f} mm")

LIMIT = 2.0
upper = arm.q_max.copy()
upper[1] = LIMIT
limited = arm.with_limits(q_max=upper)
_, free = run_qp(limited, q_d, gain=20.0, limits=False)
bounded_errors, bounded = run_qp(limited, q_d, gain=20.0)
print(
    f"  elbow limited to θ2 ≤ {LIMIT} rad (the circle needs {q_d[:, 1].max():.2f}): "
    "without the constraint the "
    f"elbow reaches {free[:, 1].max():.3f} rad; with it {bounded[:, 1].max():.6f} rad, "
    f"the tip then up to {bounded_errors.max() * 1e3:.0f} mm inside the circle"
)

fig, axes = gallery.figure(1, 2, 11, 4)
axes[0, 0].semilogy(t, open_loop * 1e3, label="QP, feed-forward only")
axes[0, 0].semilogy(t, np.maximum(held, 1e-13) * 1e3, label="QP + drift term (γ = 1/Δt²)")
axes[0, 0].set_xlabel("time (s)")
axes[0, 0].set_ylabel("tip error (mm)")
axes[0, 0].legend(fontsize=8)
axes[0, 1].plot(t, free[:, 1], label="QP without the limit")
axes[0, 1].plot(t, bounded[:, 1], label="QP with the limit")
axes[0, 1].axhline(LIMIT, color="r", lw=0.8, label="θ2 limit")
axes[0, 1].set_xlabel("time (s)")
axes[0, 1].set_ylabel("θ2 (rad)")
axes[0, 1].legend(fontsize=8, loc="upper left")
gallery.save(fig, "§4.4.3: the QP keeps the joint limits, and its drift term the path", args.plot)
