"""Notes §4.4.2: direct error correction, q̇ = J⁺(q)(ẋ + γ Δx), "where γ is a gain that
has to be selected for good performance".

    python examples/notes_4_4_2_error_correction.py [--quick] [--plot FILE]

The UR5e's tool follows the 10 cm circle of §4.4 at Δt = 10 ms for several gains. With
γ = 0 this is the drifting Euler law; any γ > 0 bounds the error, and a larger γ holds
it closer (the error left by one step is taken back within about 1/γ seconds), up to
γ = 1/Δt, which removes all of last step's error at once.
"""

import numpy as np

import qpik
from qpik.demos import gallery

args = gallery.arguments(__doc__, "notes_4_4_2_error_correction")
robot = qpik.robots.ur5e()
dt = 0.01
path = qpik.rmrc.circle(robot.fk(robot.q_neutral), radius=0.1, period=5.0)
count = 300 if args.quick else 1000
gains = (0.0, 1.0, 5.0, 20.0, 100.0)
runs = {gain: qpik.rmrc.follow(robot, path, dt, "error_correction", gain=gain, steps=count) for gain in gains}
print(f"UR5e, error correction around a 10 cm circle, Δt = {dt * 1e3:.0f} ms, {count * dt:g} s")
print("| γ (1/s) | largest error mm | error at the end mm |")
print("|---------|------------------|---------------------|")
for gain, run in runs.items():
    print(f"| {gain:>7g} | {run.position_error.max() * 1e3:>16.4f} | {run.position_error[-1] * 1e3:>19.4f} |")

fig, axes = gallery.figure(1, 1, 7.5, 4.2)
for gain, run in runs.items():
    label = "γ = 0 (Euler, §4.4)" if gain == 0 else f"γ = {gain:g} /s"
    axes[0, 0].semilogy(run.t[1:], np.maximum(run.position_error[1:], 1e-16) * 1e3, label=label)
axes[0, 0].set_xlabel("time (s)")
axes[0, 0].set_ylabel("tool position error (mm)")
axes[0, 0].set_ylim(top=30)
axes[0, 0].legend(fontsize=8, ncol=3, loc="upper center")
gallery.save(fig, "§4.4.2: direct error correction for several gains (UR5e)", args.plot)
