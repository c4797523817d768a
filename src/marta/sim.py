"""Simulator: owns MjModel/MjData. ``reset(seed)`` / ``step(targets)`` -> `RobotState`.

The Simulator is the only place that touches `mujoco.MjData`. Controllers receive a
`RobotState` (read-only sensor arrays) and return the 25 joint targets. One `step` advances one
control period `ctrl_dt` with a single ``mj_step(..., nstep)`` call, so there is no per-physics-
step Python loop; the per-control-step Python work is a handful of in-place numpy calls.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from marta import robot
from marta.errors import MartaInputError

MODEL_DIR = Path(__file__).resolve().parent / "models" / "marta"
SCENE_XML = MODEL_DIR / "scene.xml"
ROBOT_XML = MODEL_DIR / "marta.xml"

#: Encoder resolution of the Dynamixel servos: 4096 steps per revolution [rad].
ENCODER_RESOLUTION_RAD = 2.0 * math.pi / 4096.0

# MuJoCo warnings that mean the physics can no longer be trusted.
_FATAL_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_CONTACTFULL,
    mujoco.mjtWarning.mjWARN_CNSTRFULL,
)


@dataclass(frozen=True, eq=False)
class RobotState:
    """What a controller may see of the robot, one control step at a time.

    Arrays are read-only views that the Simulator refreshes in place every step (no per-step
    allocation); copy them if you need to keep a value. Row order follows `marta.robot`.

    Attributes:
        t: Simulated time since reset [s], as a 0-d array.
        q: Joint encoder angles in `robot.JOINTS` order [rad], shape (25,), quantised to the
            servo's 4096 steps/rev unless disabled.
        qd: Joint velocities [rad/s], shape (25,).
        imu_rpy: Roll, pitch, yaw of each IMU in the world frame [rad] (with IMU noise),
            shape (4, 3), rows in `robot.IMUS` order (chest, pelvis, left_foot, right_foot).
            Pitch > 0 means the body's +x axis points below the horizon (leaning forward);
            roll > 0 means leaning to the robot's right (its +y axis rises).
        imu_quat: The true orientations as unit quaternions (w, x, y, z), shape (4, 4).
        imu_gyro: Angular velocity in each IMU's frame [rad/s], shape (4, 3).
        imu_acc: Linear acceleration in each IMU's frame [m/s²], shape (4, 3).
        foot_force: Normal force on each FlexiForce pad [N], saturating at 445 N, shape (2, 7),
            rows left, right; columns heel_in, heel_out, mid_in, mid_out, ball_in, ball_out, toe.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    imu_rpy: np.ndarray
    imu_quat: np.ndarray
    imu_gyro: np.ndarray
    imu_acc: np.ndarray
    foot_force: np.ndarray

    @property
    def time(self) -> float:
        """Simulated time since reset [s]."""
        return float(self.t)


def _check_range(name: str, value: float, lo: float, hi: float) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and lo <= value <= hi):
        raise MartaInputError(f"{name} = {value!r} is outside [{lo:g}, {hi:g}]")


@dataclass(frozen=True)
class PerturbationConfig:
    """Ranges of the seeded per-trial perturbations (each may be zero).

    Attributes:
        joint_noise_rad: Std. dev. of Gaussian noise added to every joint's initial angle [rad].
        friction_range: Uniform range of the scale applied to every geom's sliding friction.
        servo_gain_range: Uniform range of the scale applied to every servo's stiffness kp.
        imu_noise_deg: Std. dev. of white noise on each IMU angle reading [deg].
    """

    joint_noise_rad: float = 0.0
    friction_range: tuple[float, float] = (1.0, 1.0)
    servo_gain_range: tuple[float, float] = (1.0, 1.0)
    imu_noise_deg: float = 0.0

    def __post_init__(self) -> None:
        _check_range("perturbation.joint_noise_rad", self.joint_noise_rad, 0.0, 0.5)
        _check_range("perturbation.imu_noise_deg", self.imu_noise_deg, 0.0, 20.0)
        for name, (lo, hi), (amin, amax) in (
            ("perturbation.friction_range", self.friction_range, (0.05, 5.0)),
            ("perturbation.servo_gain_range", self.servo_gain_range, (0.1, 5.0)),
        ):
            _check_range(name + "[0]", lo, amin, amax)
            _check_range(name + "[1]", hi, lo, amax)

    def to_dict(self) -> dict:
        """JSON-able form (tuples become lists)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict) -> PerturbationConfig:
        """Inverse of `to_dict`; unknown keys are an error."""
        known = set(cls.__dataclass_fields__)
        bad = set(d) - known
        if bad:
            raise MartaInputError(
                f"perturbation: unknown key(s) {sorted(bad)}; allowed: {sorted(known)}"
            )
        kw = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
        return cls(**kw)


#: The training-time randomisation of the robust gait (issue "robust shipped gait").
ROBUST_PERTURBATION = PerturbationConfig(
    joint_noise_rad=0.02,
    friction_range=(0.7, 1.3),
    servo_gain_range=(0.85, 1.15),
    imu_noise_deg=0.5,
)


@dataclass(frozen=True)
class Perturbation:
    """The perturbation values drawn for one trial.

    Attributes:
        joint_noise_rad: Std. dev. of the initial joint noise used [rad].
        friction_scale: Friction scale drawn for this trial [-].
        servo_gain_scale: Servo stiffness scale drawn for this trial [-].
        imu_noise_deg: Std. dev. of the IMU angle noise used [deg].
    """

    joint_noise_rad: float = 0.0
    friction_scale: float = 1.0
    servo_gain_scale: float = 1.0
    imu_noise_deg: float = 0.0

    def to_dict(self) -> dict[str, float]:
        """JSON-able form (the `perturbation` object of `marta walk --json`)."""
        return asdict(self)


@dataclass(frozen=True)
class SimConfig:
    """Simulator settings.

    Attributes:
        sim_dt: Physics time step [s].
        ctrl_dt: Control period [s]; a whole multiple of `sim_dt`.
        perturbation: Ranges of the per-trial perturbations drawn at `reset`.
        quantize_encoders: Round joint angles to the servo's 4096 steps/rev.
    """

    sim_dt: float = robot.SIM_DT_S
    ctrl_dt: float = robot.CTRL_DT_S
    perturbation: PerturbationConfig = field(default_factory=PerturbationConfig)
    quantize_encoders: bool = True

    def __post_init__(self) -> None:
        _check_range("sim_dt", self.sim_dt, 1e-4, 0.01)
        _check_range("ctrl_dt", self.ctrl_dt, self.sim_dt, 0.1)
        ratio = self.ctrl_dt / self.sim_dt
        if abs(ratio - round(ratio)) > 1e-6:
            raise MartaInputError(
                f"ctrl_dt = {self.ctrl_dt} s must be a whole multiple of sim_dt = {self.sim_dt} s"
            )

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return round(self.ctrl_dt / self.sim_dt)


def load_model(path: Path | str = SCENE_XML, sim_dt: float = robot.SIM_DT_S) -> mujoco.MjModel:
    """Load the scene and set its physics step.

    Args:
        path: MJCF scene file.
        sim_dt: Physics time step [s].

    Returns:
        The compiled model.
    """
    model = mujoco.MjModel.from_xml_path(str(path))
    model.opt.timestep = sim_dt
    return model


class Simulator:
    """The simulated Marta: seeded resets, one control period per `step`, fall detection.

    Example:
        >>> sim = Simulator()
        >>> state = sim.reset(seed=3)
        >>> state = sim.step(sim.home_targets)
    """

    def __init__(self, config: SimConfig | None = None, model_path: Path | str = SCENE_XML):
        self.config = config or SimConfig()
        self.model = load_model(model_path, self.config.sim_dt)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._substeps = self.config.substeps

        actuators = [m.actuator(i).name for i in range(m.nu)]
        if tuple(actuators) != robot.JOINTS:
            raise RuntimeError(f"model actuators are not in canonical order: {actuators}")
        self._home_key = m.key("home").id
        self.home_targets = np.array(m.key_ctrl[self._home_key], dtype=np.float64)
        self.home_targets.flags.writeable = False
        self._joint_qadr = np.array(
            [m.jnt_qposadr[m.joint(j).id] for j in robot.JOINTS], dtype=np.intp
        )
        self.ctrl_low = m.actuator_ctrlrange[:, 0].copy()
        self.ctrl_high = m.actuator_ctrlrange[:, 1].copy()

        def sensor_block(names: list[str], width: int) -> np.ndarray:
            adr = [m.sensor_adr[m.sensor(n).id] for n in names]
            if adr != list(range(adr[0], adr[0] + width * len(names), width)):
                raise RuntimeError(f"sensors {names[0]}.. are not one contiguous block")
            block = self.data.sensordata[adr[0] : adr[0] + width * len(names)]
            return block.reshape(len(names), width) if width > 1 else block

        self._quat = sensor_block([f"{s}_quat" for s in robot.IMUS], 4)
        self._gyro = sensor_block([f"{s}_gyro" for s in robot.IMUS], 3)
        self._acc = sensor_block([f"{s}_acc" for s in robot.IMUS], 3)
        pads = ("heel_in", "heel_out", "mid_in", "mid_out", "ball_in", "ball_out", "toe")
        fsr = [f"{side}_fsr_{p}" for side in robot.SIDES for p in pads]
        self._fsr = sensor_block(fsr, 1).reshape(2, robot.FOOT_FORCE_SENSORS_PER_FOOT)
        self._enc = sensor_block([f"enc_{j}" for j in robot.JOINTS], 1)
        self._vel = sensor_block([f"vel_{j}" for j in robot.JOINTS], 1)

        self._chest = m.body("chest").id
        self._pelvis = m.body("pelvis").id
        self._ankles = (m.site("left_ankle").id, m.site("right_ankle").id)
        self._pads = np.array(
            [
                i
                for i in range(m.ngeom)
                if m.geom_type[i] == mujoco.mjtGeom.mjGEOM_SPHERE and "_pad_" in m.geom(i).name
            ],
            dtype=np.intp,
        )
        self._nominal_friction = m.geom_friction[:, 0].copy()
        self._nominal_kp = m.actuator_gainprm[:, 0].copy()

        # Buffers the RobotState views point at, refreshed in place.
        self._t = np.zeros(())
        self._q = np.zeros(robot.DOF)
        self._rpy = np.zeros((len(robot.IMUS), 3))
        self._force = np.zeros((2, robot.FOOT_FORCE_SENSORS_PER_FOOT))
        self._noise = np.zeros((len(robot.IMUS), 3))
        self._tmp = np.zeros((6, len(robot.IMUS)))
        self._ctrl = np.zeros(robot.DOF)
        self.state = RobotState(
            t=_ro(self._t),
            q=_ro(self._q),
            qd=_ro(self._vel),
            imu_rpy=_ro(self._rpy),
            imu_quat=_ro(self._quat),
            imu_gyro=_ro(self._gyro),
            imu_acc=_ro(self._acc),
            foot_force=_ro(self._force),
        )

        self.perturbation = Perturbation()
        self._rng = np.random.default_rng(0)
        self._imu_sigma = 0.0
        self._cos_fall = math.cos(math.radians(robot.FALL_TILT_DEG))
        self._push_steps_left = 0
        mujoco.mj_resetDataKeyframe(m, self.data, self._home_key)
        mujoco.mj_forward(m, self.data)
        self.standing_pelvis_height = float(self.data.xpos[self._pelvis, 2])
        self.diverged: str | None = None
        self.fallen = False

    # ------------------------------------------------------------------ reset
    def reset(self, seed: int | np.random.Generator = 0) -> RobotState:
        """Put the robot at `home` and draw this trial's perturbations.

        Args:
            seed: Seed or generator for the perturbations and the IMU noise of this trial.

        Returns:
            The state at t = 0.
        """
        m, d = self.model, self.data
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self._rng = rng
        pc = self.config.perturbation
        # Fixed draw order keeps trials reproducible whatever is zero.
        friction = float(rng.uniform(*pc.friction_range))
        gain = float(rng.uniform(*pc.servo_gain_range))
        noise = rng.normal(0.0, 1.0, robot.DOF) * pc.joint_noise_rad
        self.perturbation = Perturbation(pc.joint_noise_rad, friction, gain, pc.imu_noise_deg)
        self._imu_sigma = math.radians(pc.imu_noise_deg)

        m.geom_friction[:, 0] = self._nominal_friction * friction
        m.actuator_gainprm[:, 0] = self._nominal_kp * gain
        m.actuator_biasprm[:, 1] = -self._nominal_kp * gain

        mujoco.mj_resetDataKeyframe(m, d, self._home_key)
        if pc.joint_noise_rad > 0.0:
            q = d.qpos[self._joint_qadr] + noise
            d.qpos[self._joint_qadr] = np.clip(
                q, m.jnt_range[m.actuator_trnid[:, 0], 0], m.jnt_range[m.actuator_trnid[:, 0], 1]
            )
            # Re-seat the feet on the floor so the noise does not start the trial mid-air.
            mujoco.mj_kinematics(m, d)
            lowest = np.min(d.geom_xpos[self._pads, 2] - m.geom_size[self._pads, 0])
            d.qpos[2] -= lowest
        self.diverged = None
        self.fallen = False
        self._push_steps_left = 0
        d.xfrc_applied[:] = 0.0
        self._warn0 = [d.warning[w].number for w in _FATAL_WARNINGS]
        mujoco.mj_forward(m, d)
        self.ref_start = self.reference_xy()
        self._read_sensors()
        return self.state

    # ------------------------------------------------------------------- step
    def step(self, targets: np.ndarray) -> RobotState:
        """Send joint targets and advance one control period.

        Args:
            targets: 25 joint position targets in `robot.JOINTS` order [rad]; values beyond a
                joint's range are clipped to it, as the servo firmware does.

        Returns:
            The state after `ctrl_dt`. If the physics diverged, `diverged` holds the reason and
            the state is the last one MuJoCo produced (the run should stop).

        Raises:
            MartaInputError: for targets of the wrong shape or containing NaN/Inf.
        """
        if getattr(targets, "shape", None) != (robot.DOF,):
            raise MartaInputError(
                f"targets must have shape ({robot.DOF},), got {np.shape(targets)}"
            )
        if not math.isfinite(targets.sum()):
            raise MartaInputError("targets contain NaN or Inf")
        d = self.data
        d.ctrl[:] = targets
        mujoco.mj_step(self.model, d, nstep=self._substeps)
        if self._push_steps_left:
            self._push_steps_left -= 1
            if not self._push_steps_left:
                d.xfrc_applied[:] = 0.0
        self._check_divergence()
        self._read_sensors()
        xm = d.xmat[self._chest]
        self.fallen = self.diverged is not None or (
            xm[8] < self._cos_fall
            or d.xpos[self._pelvis, 2] < robot.FALL_HEIGHT_FRACTION * self.standing_pelvis_height
        )
        return self.state

    def _check_divergence(self) -> None:
        w = self.data.warning
        for k, code in enumerate(_FATAL_WARNINGS):
            if w[code].number != self._warn0[k]:
                self.diverged = f"MuJoCo warning {code.name} at t = {self.data.time:.3f} s"
                return
        if not math.isfinite(self.data.qacc.sum()):
            self.diverged = f"non-finite accelerations at t = {self.data.time:.3f} s"

    def _read_sensors(self) -> None:
        d = self.data
        self._t[...] = d.time
        if self.config.quantize_encoders:
            np.multiply(self._enc, 1.0 / ENCODER_RESOLUTION_RAD, out=self._q)
            np.rint(self._q, out=self._q)
            self._q *= ENCODER_RESOLUTION_RAD
        else:
            self._q[:] = self._enc
        np.minimum(self._fsr, robot.FOOT_FORCE_RANGE_N, out=self._force)
        _quat_to_rpy(self._quat, self._rpy, self._tmp)
        if self._imu_sigma > 0.0:
            self._rng.standard_normal(out=self._noise)
            self._noise *= self._imu_sigma
            self._rpy += self._noise

    # --------------------------------------------------------------- queries
    @property
    def time(self) -> float:
        """Simulated time since reset [s]."""
        return float(self.data.time)

    def reference_xy(self) -> np.ndarray:
        """Mid-ankle reference position in the ground plane (thesis §6.4.3) [m], shape (2,)."""
        a, b = self._ankles
        return 0.5 * (self.data.site_xpos[a, :2] + self.data.site_xpos[b, :2])

    def trunk_tilt_deg(self) -> float:
        """Angle between the chest's z axis and the vertical [deg]."""
        return math.degrees(math.acos(max(-1.0, min(1.0, float(self.data.xmat[self._chest][8])))))

    def pelvis_height(self) -> float:
        """Pelvis height above the floor [m]."""
        return float(self.data.xpos[self._pelvis, 2])

    def foot_positions(self) -> np.ndarray:
        """World positions of the left and right ankle sites [m], shape (2, 3) (a copy)."""
        return self.data.site_xpos[list(self._ankles)].copy()

    def push(
        self,
        force_n: np.ndarray | tuple[float, float, float],
        duration_s: float,
        body: str = "chest",
    ) -> None:
        """Apply a world-frame force at a body's centre of mass for a while.

        Args:
            force_n: Force vector [N].
            duration_s: Duration, rounded to whole control periods [s].
            body: Body to push.
        """
        bid = self.model.body(body).id
        self.data.xfrc_applied[:] = 0.0
        self.data.xfrc_applied[bid, :3] = force_n
        self._push_steps_left = max(1, round(duration_s / self.config.ctrl_dt))

    def qpos(self) -> np.ndarray:
        """A copy of the full MuJoCo qpos (for replay rendering)."""
        return self.data.qpos.copy()


def _ro(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.flags.writeable = False
    return v


def _quat_to_rpy(quat: np.ndarray, out: np.ndarray, tmp: np.ndarray) -> None:
    """ZYX Euler angles of unit quaternions (w, x, y, z), written in place.

    Args:
        quat: Quaternions, shape (n, 4).
        out: Roll, pitch, yaw [rad], shape (n, 3).
        tmp: Scratch space, shape (6, n).
    """
    w, x, y, z = quat[:, 0], quat[:, 1], quat[:, 2], quat[:, 3]
    a, b = tmp[0], tmp[1]
    # roll = atan2(2(wx + yz), 1 - 2(x² + y²))
    np.multiply(w, x, out=a)
    a += y * z
    a *= 2.0
    np.multiply(x, x, out=b)
    b += y * y
    b *= -2.0
    b += 1.0
    np.arctan2(a, b, out=out[:, 0])
    # pitch = asin(2(wy - zx))
    np.multiply(w, y, out=a)
    a -= z * x
    a *= 2.0
    np.clip(a, -1.0, 1.0, out=a)
    np.arcsin(a, out=out[:, 1])
    # yaw = atan2(2(wz + xy), 1 - 2(y² + z²))
    np.multiply(w, z, out=a)
    a += x * y
    a *= 2.0
    np.multiply(y, y, out=b)
    b += z * z
    b *= -2.0
    b += 1.0
    np.arctan2(a, b, out=out[:, 2])
