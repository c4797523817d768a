"""Marta's joint names, groups, sensors and servo specifications.

This is the only module where joint, sensor and servo names are spelled.
Everything else imports them from here.

Sign conventions of the model (`models/marta/marta.xml`), with the robot facing +x, +y to its
left and +z up:

* leg and arm pitch joints (`*_hip_pitch`, `*_knee_pitch`, `*_ankle_pitch`, `*_toe_pitch`,
  `*_shoulder_pitch`, `*_elbow_pitch`) turn about -y: a positive angle swings the distal
  segment forward (hip flexion, knee hyper-extension, ankle dorsiflexion, arm forward). A
  bent knee is therefore negative, as in the thesis (Table 6 bounds O_knP to [-1, 0.026]).
* roll joints (`*_hip_roll`, `*_ankle_roll`, `*_shoulder_roll`, `waist_roll`) turn about +x.
* yaw joints (`*_hip_yaw`, `waist_yaw`, `neck_yaw`) turn about +z.
* `waist_pitch` turns about +y: a positive angle leans the trunk forward, the same sense as
  a positive IMU pitch. `head_pitch` likewise turns about +y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

WAIST_JOINTS: tuple[str, ...] = ("waist_yaw", "waist_roll", "waist_pitch")
_LEG = ("hip_yaw", "hip_roll", "hip_pitch", "knee_pitch", "ankle_pitch", "ankle_roll", "toe_pitch")
_ARM = ("shoulder_pitch", "shoulder_roll", "elbow_pitch")
SIDES: tuple[str, ...] = ("left", "right")

LEG_JOINTS: dict[str, tuple[str, ...]] = {s: tuple(f"{s}_{j}" for j in _LEG) for s in SIDES}
ARM_JOINTS: dict[str, tuple[str, ...]] = {s: tuple(f"{s}_{j}" for j in _ARM) for s in SIDES}
HEAD_JOINTS: tuple[str, ...] = ("neck_yaw", "head_pitch")

#: The 25 actuated joints in canonical order (actuator name = joint name).
JOINTS: tuple[str, ...] = (
    WAIST_JOINTS
    + LEG_JOINTS["left"]
    + LEG_JOINTS["right"]
    + ARM_JOINTS["left"]
    + ARM_JOINTS["right"]
    + HEAD_JOINTS
)
DOF: int = len(JOINTS)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINTS)}

#: IMU sites, in the order of `RobotState.imu_*` rows.
IMUS: tuple[str, ...] = ("chest", "pelvis", "left_foot", "right_foot")
IMU_INDEX: dict[str, int] = {name: i for i, name in enumerate(IMUS)}
#: The chest IMU angle (column of `RobotState.imu_rpy`: roll 0, pitch 1, yaw 2) and gyro axis
#: that each waist DOF turns: the waist PID measures the trunk about its own joint axis.
WAIST_IMU_AXIS: dict[str, int] = {"waist_roll": 0, "waist_pitch": 1, "waist_yaw": 2}
#: The FlexiForce pads under each sole, in `RobotState.foot_force` column order.
FOOT_PADS: tuple[str, ...] = (
    "heel_in",
    "heel_out",
    "mid_in",
    "mid_out",
    "ball_in",
    "ball_out",
    "toe",
)
FOOT_FORCE_SENSORS_PER_FOOT: int = len(FOOT_PADS)
FOOT_FORCE_RANGE_N: float = 445.0

#: Whole-robot facts (thesis Table 5).
MASS_KG: float = 8.0
HEIGHT_M: float = 0.956
FOOT_MAX_LENGTH_M: float = 0.16
FOOT_MAX_WIDTH_M: float = 0.09

#: Fall criteria: trunk tilt from vertical [deg], pelvis height as a fraction of standing.
FALL_TILT_DEG: float = 50.0
FALL_HEIGHT_FRACTION: float = 0.55

#: Timing defaults [s].
SIM_DT_S: float = 0.002
CTRL_DT_S: float = 0.01


def rpm_to_rad_s(rpm: float) -> float:
    """Convert revolutions per minute to [rad/s]."""
    return rpm * 2.0 * math.pi / 60.0


@dataclass(frozen=True)
class ServoSpec:
    """A position servo, modelled as a stiff P loop on a DC motor with a gearbox.

    The DC-motor torque–speed line tau <= stall * (1 - |omega| / no_load_speed) is realised in
    MuJoCo as a position actuator clipped at `stall_torque_nm` plus a passive joint damping of
    `stall_torque_nm / no_load_speed_rad_s` (back-EMF): at no-load speed the damping eats the
    whole stall torque. Both terms are integrated implicitly, so nothing is recomputed per step.

    Attributes:
        name: Servo model, e.g. ``"MX-64T"``.
        stall_torque_nm: Stall torque at the robot's battery voltage [N·m].
        no_load_speed_rad_s: No-load output speed [rad/s].
        gear_ratio: Gear reduction [-].
        mass_kg: Servo mass [kg].
        kp_nm_per_rad: Position-loop stiffness [N·m/rad].
        armature_kgm2: Reflected rotor inertia at the output [kg·m²].
        frictionloss_nm: Coulomb friction at the output [N·m].
    """

    name: str
    stall_torque_nm: float
    no_load_speed_rad_s: float
    gear_ratio: float
    mass_kg: float
    kp_nm_per_rad: float
    armature_kgm2: float
    frictionloss_nm: float

    @property
    def damping_nms_per_rad(self) -> float:
        """Back-EMF damping that makes torque vanish at no-load speed [N·m·s/rad]."""
        return self.stall_torque_nm / self.no_load_speed_rad_s

    def max_torque_at(self, speed_rad_s: float) -> float:
        """Largest output torque the servo can give at a joint speed [N·m]."""
        return max(0.0, self.stall_torque_nm * (1.0 - abs(speed_rad_s) / self.no_load_speed_rad_s))


#: Dynamixel MX-64T at 14.8 V (thesis §6.1.1): 7.3 N·m stall, 78 rpm, 200:1, 165 g.
MX64T = ServoSpec(
    name="MX-64T",
    stall_torque_nm=7.3,
    no_load_speed_rad_s=rpm_to_rad_s(78.0),
    gear_ratio=200.0,
    mass_kg=0.165,
    kp_nm_per_rad=60.0,
    armature_kgm2=0.012,
    frictionloss_nm=0.09,
)
#: Dynamixel AX-12 (thesis §6.1.1): 1.5 N·m stall, 59 rpm, 254:1, 54.6 g.
AX12 = ServoSpec(
    name="AX-12",
    stall_torque_nm=1.5,
    no_load_speed_rad_s=rpm_to_rad_s(59.0),
    gear_ratio=254.0,
    mass_kg=0.0546,
    kp_nm_per_rad=8.0,
    armature_kgm2=0.003,
    frictionloss_nm=0.02,
)

SERVO_OF: dict[str, ServoSpec] = {j: (AX12 if j in HEAD_JOINTS else MX64T) for j in JOINTS}


def joint_indices(names: tuple[str, ...] | list[str]) -> list[int]:
    """Indices of `names` in `JOINTS`.

    Raises:
        KeyError: naming the first unknown joint.
    """
    out = []
    for n in names:
        if n not in JOINT_INDEX:
            raise KeyError(f"unknown joint {n!r}; known: {', '.join(JOINTS)}")
        out.append(JOINT_INDEX[n])
    return out
