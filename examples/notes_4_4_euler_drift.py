"""Notes §4.4: integrating q̇ = J⁺ ẋ with Euler steps drifts off the path, "Numerical
integrators are susceptible to drift", and the drift grows with the step.

    python examples/notes_4_4_euler_drift.py [--quick] [--plot FILE]

The UR5e's tool is driven around a 10 cm horizontal circle (one lap every 5 s) by
open-loop RMRC, q_{i+1} = q_i + Δt J⁺(q_i) ẋ, for three laps at steps of 10, 20 and
50 ms. Nothing measures where the tool is, so the error of every step stays and adds
up: the drawn circle spirals off, the more the longer the step.
"""

import numpy as np

import qpik
from qpik.demos import gallery

args = gallery.arguments(__doc__, "notes_4_4_euler_drift")
robot = qpik.robots.ur5e()
start = robot.fk(robot.q_neutral)
path = qpik.rmrc.circle(start, radius=0.1, period=5.0)
laps = 1 if args.quick else 3
runs = {
    dt: qpik.rmrc.follow(robot, path, dt, "euler", steps=round(5.0 * laps / dt)) for dt in (0.01, 0.02, 0.05)
}
print(f"UR5e, open-loop RMRC (Euler) around a 10 cm circle, {laps} laps")
for dt, run in runs.items():
    lap = round(5.0 / dt)
    ends = ", ".join(f"{run.position_error[k * lap] * 1e3:.2f}" for k in range(1, laps + 1))
    print(f"  Δt = {dt * 1e3:3.0f} ms: position error after each lap {ends} mm")

fig, axes = gallery.figure(1, 2, 11, 4.4)
angle = np.linspace(0, 2 * np.pi, 200)
centre = start[:3, 3] - [0.1, 0.0, 0.0]
axes[0, 0].plot(
    centre[0] + 0.1 * np.cos(angle), centre[1] + 0.1 * np.sin(angle), "k--", lw=1, label="the circle"
)
for dt, run in runs.items():
    tips = np.array([robot.fk(q)[:3, 3] for q in run.q])
    axes[0, 0].plot(tips[:, 0], tips[:, 1], lw=1, label=f"Euler, Δt = {dt * 1e3:.0f} ms")
    axes[0, 1].semilogy(run.t[1:], run.position_error[1:] * 1e3, label=f"Δt = {dt * 1e3:.0f} ms")
axes[0, 0].set_aspect("equal")
axes[0, 0].set_xlabel("x (m)")
axes[0, 0].set_ylabel("y (m)")
axes[0, 0].legend(fontsize=8)
axes[0, 1].set_xlabel("time (s)")
axes[0, 1].set_ylabel("tool position error (mm)")
axes[0, 1].legend(fontsize=8)
gallery.save(fig, "§4.4: Euler-integrated RMRC drifts off a circle (UR5e)", args.plot)
