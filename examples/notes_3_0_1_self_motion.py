"""Notes §3.0.1: a 7-DOF arm has self-motion, joint rates in the nullspace of J that
"do not cause the end effector to move": "you can independently choose to rotate the
elbow without moving the end effector".

    python examples/notes_3_0_1_self_motion.py [--quick] [--plot FILE]

The Panda holds its hand where it is (a frame task at priority 0) while a posture task
at priority 1 swings its third joint back and forth; the strict priority keeps the
second task in what the first leaves free. The elbow (``link4``) sweeps an arc while the
hand stays within microns (what is left is the curvature of the nullspace between two
10 ms steps, which the frame task takes back at the next one).
"""

import numpy as np

import qpik
from qpik import constraints as qc
from qpik import spatial, tasks
from qpik.demos import gallery

args = gallery.arguments(__doc__, "notes_3_0_1_self_motion")
robot = qpik.robots.panda()
dt, duration = 0.01, (2.0 if args.quick else 6.0)
q = robot.q_neutral.copy()
hand = tasks.FrameTask(robot.tip)  # gain 1/dt: each step removes the last one's curvature drift
hand.set_target(robot.fk(q))
posture = tasks.PostureTask(q, weight=np.r_[0.01, 0.01, 1.0, 0.01, 0.01, 0.01, 0.01], gain=2.0, priority=1)
controller = qpik.Controller(robot, [hand, posture], [qc.JointPositionLimits(), qc.JointVelocityLimits()])
hold = robot.fk(q)
t, elbow, joint3, hand_error, in_nullspace, rates = [], [], [], [], [], []
for k in range(round(duration / dt)):
    goal = robot.q_neutral.copy()
    goal[2] += 0.6 * np.sin(2 * np.pi * k * dt / 6.0)  # swing joint 3, ±0.6 rad every 6 s
    posture.set_target(goal)
    qd = controller.step(q, dt)
    in_nullspace.append(np.linalg.norm(robot.jacobian(q) @ qd))  # the hand's twist
    q = robot.integrate(q, qd, dt)
    rates.append(np.linalg.norm(qd))
    t.append((k + 1) * dt)
    elbow.append(robot.fk(q, "link4")[:3, 3])
    joint3.append(q[2])
    error = spatial.pose_error(robot.fk(q), hold)
    hand_error.append((np.linalg.norm(error[:3]), np.linalg.norm(error[3:])))
t, elbow, hand_error = np.array(t), np.array(elbow), np.array(hand_error)
sweep = np.linalg.norm(elbow - elbow[0], axis=1).max()
print(
    f"Panda, {duration:g} s: joint 3 swung over {np.ptp(joint3):.2f} rad, "
    f"the elbow moved up to {sweep * 100:.1f} cm"
)
print(
    f"  the hand moved at most {hand_error[:, 0].max() * 1e6:.2f} µm "
    f"and turned {hand_error[:, 1].max() * 1e6:.2f} µrad; "
    f"joint rates up to {max(rates):.2f} rad/s, the hand's twist ‖J q̇‖ at most {max(in_nullspace):.1e}"
)

fig, axes = gallery.figure(1, 2, 11, 4)
axes[0, 0].plot(elbow[:, 0], elbow[:, 1], label="elbow (link4)")
tool = robot.fk(robot.q_neutral)[:3, 3]
axes[0, 0].plot(tool[0], tool[1], "r*", ms=12, label="hand (held)")
axes[0, 0].plot(0.0, 0.0, "ks", label="base")
axes[0, 0].set_xlabel("x (m)")
axes[0, 0].set_ylabel("y (m)")
axes[0, 0].set_aspect("equal")
axes[0, 0].legend(fontsize=8)
axes[0, 0].set_title("seen from above", fontsize=9)
axes[0, 1].semilogy(t, np.maximum(hand_error[:, 0], 1e-16), label="hand position error (m)")
axes[0, 1].semilogy(t, np.maximum(hand_error[:, 1], 1e-16), label="hand orientation error (rad)")
axes[0, 1].semilogy(t, np.linalg.norm(elbow - elbow[0], axis=1), label="elbow displacement (m)")
axes[0, 1].set_xlabel("time (s)")
axes[0, 1].set_ylabel("distance (m) or angle (rad)")
axes[0, 1].legend(fontsize=8)
gallery.save(fig, "§3.0.1: self-motion of a 7-DOF arm (the elbow swings, the hand stays)", args.plot)
