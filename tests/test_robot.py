import math

import mujoco
import numpy as np
import pytest

from marta import robot
from marta.sim import SCENE_XML, Simulator

DESIGN_ORDER = (
    ["waist_yaw", "waist_roll", "waist_pitch"]
    + [
        f"{s}_{j}"
        for s in ("left", "right")
        for j in (
            "hip_yaw",
            "hip_roll",
            "hip_pitch",
            "knee_pitch",
            "ankle_pitch",
            "ankle_roll",
            "toe_pitch",
        )
    ]
    + [
        f"{s}_{j}"
        for s in ("left", "right")
        for j in ("shoulder_pitch", "shoulder_roll", "elbow_pitch")
    ]
    + ["neck_yaw", "head_pitch"]
)


def test_joint_names_and_order_match_design():
    assert list(robot.JOINTS) == DESIGN_ORDER
    assert robot.DOF == 25


def test_model_facts_match_design(sim: Simulator):
    m = sim.model
    assert m.nu == 25
    assert [m.actuator(i).name for i in range(m.nu)] == DESIGN_ORDER
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE  # floating base first, not counted
    assert m.njnt == 26
    assert abs(m.body_mass.sum() - 8.0) < 0.01
    for i, j in enumerate(robot.JOINTS):
        spec = robot.SERVO_OF[j]
        assert m.actuator_forcerange[i, 1] == pytest.approx(spec.stall_torque_nm)
        dof = m.jnt_dofadr[m.actuator_trnid[i, 0]]
        # back-EMF damping makes the torque vanish at the no-load speed
        assert m.actuator_forcerange[i, 1] / m.dof_damping[dof] == pytest.approx(
            spec.no_load_speed_rad_s, rel=2e-3
        )
    assert robot.MX64T.stall_torque_nm == 7.3
    assert robot.MX64T.no_load_speed_rad_s == pytest.approx(8.168, abs=1e-3)
    assert robot.AX12.stall_torque_nm == 1.5
    assert robot.AX12.no_load_speed_rad_s == pytest.approx(6.178, abs=1e-3)
    assert sum(s.name == "MX-64T" for s in robot.SERVO_OF.values()) == 23


def test_sensors_present(sim: Simulator):
    m = sim.model
    names = {m.sensor(i).name for i in range(m.nsensor)}
    for imu in robot.IMUS:
        assert {f"{imu}_quat", f"{imu}_gyro", f"{imu}_acc"} <= names
    assert sum(n.startswith("left_fsr_") for n in names) == 7
    assert sum(n.startswith("right_fsr_") for n in names) == 7
    assert sum(n.startswith("enc_") for n in names) == 25


def test_waist_axes_intersect(sim: Simulator):
    m, d = sim.model, sim.data
    mujoco.mj_forward(m, d)
    anchors = [d.xanchor[m.joint(j).id] for j in robot.WAIST_JOINTS]
    assert np.allclose(anchors[0], anchors[1]) and np.allclose(anchors[1], anchors[2])


def test_home_height_and_feet():
    m = mujoco.MjModel.from_xml_path(str(SCENE_XML))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_forward(m, d)
    head = m.geom("head").id
    top = d.geom_xpos[head, 2] + m.geom_size[head, 2]
    assert top == pytest.approx(0.956, abs=0.01)
    for side in robot.SIDES:
        sole, toe = m.geom(f"{side}_sole").id, m.geom(f"{side}_toe").id
        x0 = d.geom_xpos[sole, 0] - m.geom_size[sole, 0]
        x1 = d.geom_xpos[toe, 0] + m.geom_size[toe, 0]
        assert x1 - x0 <= 0.16 + 1e-9
        assert 2 * m.geom_size[sole, 1] <= 0.09
    # knees slightly bent at home
    assert d.qpos[m.jnt_qposadr[m.joint("left_knee_pitch").id]] < -0.1


def test_servo_torque_falls_with_speed():
    s = robot.MX64T
    speeds = np.linspace(0, s.no_load_speed_rad_s, 20)
    torques = [s.max_torque_at(w) for w in speeds]
    assert torques[0] == s.stall_torque_nm
    assert all(a > b for a, b in zip(torques, torques[1:-1], strict=False))
    assert torques[-1] == pytest.approx(0.0, abs=1e-9)
    assert s.damping_nms_per_rad == pytest.approx(7.3 / (78 * 2 * math.pi / 60))


def test_simulated_servo_respects_torque_speed_line(sim: Simulator):
    """Drive the knee with a huge target step: net joint torque stays under the DC line."""
    m, d = sim.model, sim.data
    sim.reset(0)
    i = robot.JOINT_INDEX["left_knee_pitch"]
    dof = m.jnt_dofadr[m.actuator_trnid[i, 0]]
    targets = sim.home_targets.copy()
    targets[i] = -2.0
    spec = robot.SERVO_OF["left_knee_pitch"]
    for _ in range(40):
        sim.step(targets)
        mujoco.mj_forward(m, d)  # forces and velocity of the same instant
        act = d.actuator_force[i]
        assert abs(act) <= spec.stall_torque_nm + 1e-9
        net = act + d.qfrc_passive[dof]  # servo minus back-EMF damping (and friction)
        w = d.qvel[dof]
        assert abs(net) <= spec.max_torque_at(w) + 1e-6 or np.sign(net) != np.sign(w)
