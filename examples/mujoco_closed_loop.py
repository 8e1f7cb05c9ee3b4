"""MuJoCo in the loop: qpik commands a simulated Panda at 500 Hz from the state MuJoCo
measures, and the simulated hand follows a circle.

    python examples/mujoco_closed_loop.py [--actuators velocity|position] [--quick] [--plot FILE]

The arm is ``robot.to_mjcf()`` (the same kinematics and collision capsules), given
masses from its capsules (MuJoCo's density of water, a few kg a link), gravity
compensation, joint damping and one servo per joint: ``velocity`` servos take qpik's
q̇ as their set-point; ``position`` servos take the integral of q̇. Every 2 ms qpik
reads q from the simulation, never from its own integration, so what the servos miss
comes back as error that the frame task corrects. Needs the ``sim`` extra (MuJoCo).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

import qpik
from qpik import constraints as qc
from qpik import tasks
from qpik.demos import gallery

DT, RADIUS, PERIOD = 0.002, 0.1, 4.0


def simulated_arm(robot: qpik.Robot, actuators: str) -> str:
    """``robot.to_mjcf()`` made to simulate: masses from the geoms, gravity compensated,
    damped joints, a servo per joint."""
    root = ET.fromstring(robot.to_mjcf())
    root.find("compiler").set("inertiafromgeom", "true")  # type: ignore[union-attr]
    root.insert(0, ET.Element("option", timestep=str(DT), integrator="implicitfast"))
    for body in root.iter("body"):
        body.set("gravcomp", "1")  # as a real arm's controller does
    for joint in root.iter("joint"):
        joint.set("damping", "2")
        joint.set("armature", "0.1")
    for geom in root.iter("geom"):
        geom.set("contype", "0")  # the arm's own capsules touch at the joints: no contacts
        geom.set("conaffinity", "0")
    servos = ET.SubElement(root, "actuator")
    for name in robot.joint_names:
        if actuators == "velocity":
            ET.SubElement(servos, "velocity", joint=name, kv="200")
        else:
            ET.SubElement(servos, "position", joint=name, kp="2000", kv="100")
    return ET.tostring(root, encoding="unicode")


def main() -> None:
    options = gallery.command_line(__doc__, "mujoco_closed_loop")  # --quick: one second, not 1.5 laps
    options.add_argument("--actuators", choices=("velocity", "position"), default="velocity")
    args = gallery.parse(options)
    try:
        import mujoco
    except ImportError:
        raise SystemExit("this example needs MuJoCo: pip install -e '.[sim]'") from None

    robot = qpik.robots.panda()
    model = mujoco.MjModel.from_xml_string(simulated_arm(robot, args.actuators))
    data = mujoco.MjData(model)
    data.qpos[:] = robot.q_neutral
    mujoco.mj_forward(model, data)
    tool = model.site(robot.tip).id

    track = tasks.FrameTask(robot.tip, position_weight=1.0, orientation_weight=0.3, gain=50.0)
    posture = tasks.PostureTask(robot.q_neutral, gain=1.0, priority=1)  # in what the hand leaves free
    controller = qpik.Controller(
        robot, [track, posture], [qc.JointPositionLimits(), qc.JointVelocityLimits()]
    )
    path = qpik.rmrc.circle(robot.fk(robot.q_neutral), RADIUS, PERIOD)
    command = robot.q_neutral.copy()  # the position servos' set-point: the integral of q̇
    steps = round((1.0 if args.quick else 1.5 * PERIOD) / DT)
    t, errors, lag, step_times = [], [], [], []
    for k in range(steps):
        pose, twist = path(k * DT)
        track.set_target(pose, twist)
        q = data.qpos.copy()  # measured
        qd = controller.step(q, DT)
        step_times.append(controller.last.solve_time)
        command = command + DT * qd if args.actuators == "position" else q + DT * qd
        data.ctrl[:] = command if args.actuators == "position" else qd
        mujoco.mj_step(model, data)
        mujoco.mj_kinematics(model, data)  # the sites at the new state (mj_step leaves them at the old)
        reached = path((k + 1) * DT)[0][:3, 3]
        t.append((k + 1) * DT)
        errors.append(np.linalg.norm(data.site_xpos[tool] - reached))
        lag.append(np.abs(data.qpos - command).max())
    t, errors, lag = np.array(t), np.array(errors), np.array(lag)
    settled = t > 0.5
    print(
        f"Panda in MuJoCo, {args.actuators} servos, qpik at {1 / DT:g} Hz on the measured state, {t[-1]:g} s"
    )
    print(
        f"  hand position error after the first 0.5 s: "
        f"RMS {np.sqrt(np.mean(errors[settled] ** 2)) * 1e3:.3f} mm, "
        f"max {errors[settled].max() * 1e3:.3f} mm"
    )
    print(f"  servo lag (|q_sim − q_commanded|, largest joint): median {np.median(lag) * 1e3:.3f} mrad")
    fk_gap = np.linalg.norm(robot.fk(data.qpos.copy())[:3, 3] - data.site_xpos[tool])
    print(f"  qpik's fk of the simulated q against MuJoCo's own site: {fk_gap:.1e} m")
    if args.plot:
        fig, axes = gallery.figure(1, 2, 11, 4)
        axes[0, 0].semilogy(t, errors * 1e3)
        axes[0, 0].set_xlabel("time (s)")
        axes[0, 0].set_ylabel("simulated hand position error (mm)")
        axes[0, 1].semilogy(t, np.maximum(lag, 1e-12) * 1e3)
        axes[0, 1].set_xlabel("time (s)")
        axes[0, 1].set_ylabel("servo lag, largest joint (mrad)")
        gallery.save(fig, f"MuJoCo in the loop: qpik at 500 Hz, {args.actuators} servos (Panda)", args.plot)


if __name__ == "__main__":
    main()
