"""A UR5e draws a horizontal circle while a priority-1 posture task shapes its elbow and wrist."""

import argparse

import numpy as np

import qpik

argparse.ArgumentParser(description=__doc__).parse_args()  # --help says what this does, and stops
robot = qpik.robots.ur5e()
dt, steps, radius, w = 0.01, 800, 0.1, 2 * np.pi / 4.0  # 10 ms steps, a lap every 4 s

track = qpik.tasks.PositionTask(gain=20.0)  # the tip follows the circle (priority 0)
posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1.0, gain=2.0, priority=1)
controller = qpik.Controller(
    robot,
    tasks=[track, posture],
    constraints=[qpik.constraints.JointPositionLimits(), qpik.constraints.JointVelocityLimits()],
)

q = robot.q_neutral.copy()
center = robot.fk(q)[:3, 3] - [radius, 0.0, 0.0]
errors, speeds, room = [], [], []
for k in range(steps):
    t = k * dt
    p = center + radius * np.array([np.cos(w * t), np.sin(w * t), 0.0])
    v = radius * w * np.array([-np.sin(w * t), np.cos(w * t), 0.0])  # feed-forward velocity
    track.set_target(p, v)
    qd = controller.step(q, dt)
    q = robot.integrate(q, qd, dt)
    goal = center + radius * np.array([np.cos(w * (t + dt)), np.sin(w * (t + dt)), 0.0])
    errors.append(np.linalg.norm(robot.fk(q)[:3, 3] - goal))
    speeds.append(np.max(np.abs(qd) / robot.v_max))
    room.append(np.min(np.minimum(q - robot.q_min, robot.q_max - q)))

print(
    f"tracking error: RMS {np.sqrt(np.mean(np.square(errors))) * 1e3:.3f} mm, "
    f"max {np.max(errors) * 1e3:.3f} mm"
)
print(f"peak joint speed: {np.max(speeds) * 100:.1f} % of its limit")
print(f"closest approach to a joint limit: {np.min(room):.3f} rad")
print(f"last step: {controller.last.status}, {controller.last.levels} priority levels")
