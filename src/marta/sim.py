"""Simulator: owns MjModel/MjData. ``reset(seed)`` / ``step(targets)`` -> `RobotState`.

The Simulator is the only place that touches `mujoco.MjData`. Controllers receive a
`RobotState` (read-only sensor arrays) and return the 25 joint targets. One `step` advances one
control period `ctrl_dt` with ``mj_step(..., nstep - 1)`` (sensors off: nobody reads them
there) plus one last ``mj_step`` that evaluates them, so there is no per-physics-step Python
loop; the per-control-step Python work is a handful of in-place numpy calls (see
benchmarks/profile_hot_path.py for where its ~10-20 µs go).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterator
from contextlib import contextmanager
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
# Folded once: the per-step quantisation multiplies by exactly this double, as it always did.
_ENCODER_STEPS_PER_RAD = 1.0 / ENCODER_RESOLUTION_RAD
_TARGET_SHAPE = (robot.DOF,)
_SENSOR_OFF = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
_AUTORESET_OFF = int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
#: Control steps of IMU noise drawn at once when the trial's generator is private (int seed).
_NOISE_BLOCK_STEPS = 64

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
        stratified: Spread a genome's trials over the friction and servo-gain ranges (a Latin
            hypercube: with n trials each range is cut into n equal strata, and every stratum
            of each gets exactly one trial) instead of drawing them independently, so that
            every genome meets the corners of the box. Needs the trial's place among its
            genome's trials (see `Stratum`); without it a trial is drawn independently.
    """

    joint_noise_rad: float = 0.0
    friction_range: tuple[float, float] = (1.0, 1.0)
    servo_gain_range: tuple[float, float] = (1.0, 1.0)
    imu_noise_deg: float = 0.0
    stratified: bool = False

    def __post_init__(self) -> None:
        _check_range("perturbation.joint_noise_rad", self.joint_noise_rad, 0.0, 0.5)
        _check_range("perturbation.imu_noise_deg", self.imu_noise_deg, 0.0, 20.0)
        if not isinstance(self.stratified, bool):
            raise MartaInputError(
                f"perturbation.stratified = {self.stratified!r} must be true or false"
            )
        for name, (lo, hi), (amin, amax) in (
            ("perturbation.friction_range", self.friction_range, (0.05, 5.0)),
            ("perturbation.servo_gain_range", self.servo_gain_range, (0.1, 5.0)),
        ):
            _check_range(name + "[0]", lo, amin, amax)
            _check_range(name + "[1]", hi, lo, amax)

    def to_dict(self) -> dict:
        """JSON-able form (tuples become lists).

        ``stratified`` appears only when on, so the configs (and config hashes) of runs made
        before it existed are unchanged.
        """
        d = {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}
        if not self.stratified:
            del d["stratified"]
        return d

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
class Stratum:
    """A trial's place among its genome's trials, for stratified perturbations.

    Attributes:
        index: The trial's index, 0 <= index < count.
        count: Number of trials of the genome.
        seed: Seed shared by all the genome's trials: it draws the permutation that pairs
            friction strata with servo-gain strata.
    """

    index: int
    count: int
    seed: int

    def __post_init__(self) -> None:
        if not (0 <= self.index < self.count):
            raise MartaInputError(f"stratum index {self.index} is outside [0, {self.count})")

    def strata(self) -> tuple[int, int]:
        """(friction stratum, servo-gain stratum) of this trial."""
        perm = np.random.default_rng(self.seed).permutation(self.count)
        return self.index, int(perm[self.index])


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


@dataclass(frozen=True)
class StateReads:
    """Which derived parts of `RobotState` a controller reads.

    The raw sensor views (qd, imu_quat, imu_gyro, imu_acc) and t are always current; these
    are the parts that cost work per step. Inside `Simulator.reading_only` the others are left
    stale until it exits, so a training loop does not pay for what its controller ignores.

    Attributes:
        imu_rows: How many leading rows of imu_rpy (`robot.IMUS` order, chest first) are read.
        joints: Whether q (the quantised encoder angles) is read.
        foot_force: Whether foot_force is read.
    """

    imu_rows: int = len(robot.IMUS)
    joints: bool = True
    foot_force: bool = True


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
        self._ctrl = np.zeros(robot.DOF)
        self._euler = _ImuEuler(self._quat, self._rpy)
        # The per-step constants as arrays: a ufunc converts a Python float operand anew on
        # every call (~0.15 µs); the values, so the results, are the same doubles.
        self._enc_inv = np.full(robot.DOF, _ENCODER_STEPS_PER_RAD)
        self._enc_res = np.full(robot.DOF, ENCODER_RESOLUTION_RAD)
        self._fsr_max = np.full(self._force.shape, robot.FOOT_FORCE_RANGE_N)
        # IMU noise, pre-scaled, for the next few control steps (see `_draw_noise`).
        self._noise_block = np.zeros((_NOISE_BLOCK_STEPS, len(robot.IMUS), 3))
        self._noise_rows: list[np.ndarray] = list(self._noise_block)
        # What `_read_sensors` refreshes (see `reading_only`); everything by default.
        self._read_q = self._read_force = True
        self._euler_read = self._euler
        self._rpy_read = self._rpy
        self._noise_read = self._noise_rows
        self._noise_next = 0
        self._noise_avail = 0
        self._noise_steps = 1
        # Views into MjData looked up once: `d.xmat` etc. build a new array object per access.
        self._ctrl_in = self.data.ctrl
        self._opt = m.opt
        # Physics steps per period run without sensor evaluation (see `_physics`); not with
        # plugins, whose state could depend on being evaluated every step.
        self._quiet_substeps = self._substeps - 1 if m.nplugin == 0 else 0
        self._qacc = self.data.qacc
        self._zeros_nv = np.zeros(self.model.nv)
        self._xmat = self.data.xmat
        self._xpos = self.data.xpos
        # All warning counters as one array view; they only grow, so one list comparison per
        # step tells whether the (slower) per-warning check has anything to look at.
        self._warn_numbers = self.data.warning.number
        self._warn_all0: list[int] = self._warn_numbers.tolist()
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
    def reset(
        self, seed: int | np.random.Generator = 0, stratum: Stratum | None = None
    ) -> RobotState:
        """Put the robot at `home` and draw this trial's perturbations.

        Args:
            seed: Seed or generator for the perturbations and the IMU noise of this trial.
            stratum: The trial's place among its genome's trials; with
                ``perturbation.stratified`` its friction and servo gain are drawn inside
                its strata (the same number of draws from ``seed``, so the rest of the
                trial's randomness is unchanged).

        Returns:
            The state at t = 0.
        """
        m, d = self.model, self.data
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self._rng = rng
        # Our own generator may draw the noise of many steps at once (same numbers, same
        # order); a caller's generator must not be advanced beyond what the trial used.
        self._noise_steps = 1 if rng is seed else _NOISE_BLOCK_STEPS
        self._noise_next = self._noise_avail = 0
        pc = self.config.perturbation
        # Fixed draw order keeps trials reproducible whatever is zero.
        if pc.stratified and stratum is not None:
            # Two standard uniforms, as the independent draws below consume, placed inside
            # the trial's strata: (k + U) / n of each range.
            (lo_f, hi_f), (lo_g, hi_g) = pc.friction_range, pc.servo_gain_range
            kf, kg = stratum.strata()
            n = stratum.count
            friction = lo_f + (hi_f - lo_f) * (kf + float(rng.random())) / n
            gain = lo_g + (hi_g - lo_g) * (kg + float(rng.random())) / n
        else:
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
        self._warn_all0 = self._warn_numbers.tolist()
        self._fall_height = robot.FALL_HEIGHT_FRACTION * self.standing_pelvis_height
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
        if getattr(targets, "shape", None) != _TARGET_SHAPE:
            raise MartaInputError(
                f"targets must have shape ({robot.DOF},), got {np.shape(targets)}"
            )
        # np.add.reduce is what ndarray.sum runs, minus its Python-level wrapper (~1-2 µs
        # when the interpreter comes back cold from mj_step).
        if not math.isfinite(np.add.reduce(targets)):
            raise MartaInputError("targets contain NaN or Inf")
        d = self.data
        self._ctrl_in[:] = targets
        self._physics()
        if self._push_steps_left:
            self._push_steps_left -= 1
            if not self._push_steps_left:
                d.xfrc_applied[:] = 0.0
        if self._warn_numbers.tolist() != self._warn_all0:
            self._check_divergence()  # some counter moved: find out which, as before
        elif self._opt.disableflags & _AUTORESET_OFF and not math.isfinite(
            self._qacc.dot(self._zeros_nv)
        ):
            # Only reachable without MuJoCo's auto-reset: with it, a bad qacc raises the
            # BADQACC counter checked above and the data is reset, so qacc is finite here.
            # (x·0 is NaN exactly when some x is NaN or ±inf, and never overflows.)
            self.diverged = f"non-finite accelerations at t = {d.time:.3f} s"
        self._read_sensors()
        self.fallen = self.diverged is not None or (
            self._xmat[self._chest, 8] < self._cos_fall
            or self._xpos[self._pelvis, 2] < self._fall_height
        )
        return self.state

    def _physics(self) -> None:
        """Advance the physics by one control period (the targets are already in ctrl).

        Sensors are read only after the period's last physics step, so their evaluation (the
        accelerometers' extra RNE pass included) is switched off for the others: ~6 % of the
        physics. Sensor values never feed back into the dynamics, so qpos, qvel and the final
        sensordata are bit-identical to one ``mj_step(nstep=substeps)``.
        """
        m, d = self.model, self.data
        if self._quiet_substeps:
            opt = self._opt
            flags = opt.disableflags
            opt.disableflags = flags | _SENSOR_OFF
            try:
                mujoco.mj_step(m, d, self._quiet_substeps)
            finally:
                opt.disableflags = flags
        mujoco.mj_step(m, d)

    def _check_divergence(self) -> None:
        w = self.data.warning
        for k, code in enumerate(_FATAL_WARNINGS):
            if w[code].number != self._warn0[k]:
                self.diverged = f"MuJoCo warning {code.name} at t = {self.data.time:.3f} s"
                return
        if not math.isfinite(self.data.qacc.sum()):
            self.diverged = f"non-finite accelerations at t = {self.data.time:.3f} s"

    def _read_sensors(self) -> None:
        self._t[()] = self.data.time
        if self._read_q:
            self._read_joints()
        if self._read_force:
            np.minimum(self._fsr, self._fsr_max, out=self._force)
        self._euler_read()
        if self._imu_sigma > 0.0:
            # One noise row per control step whatever is read, so the stream stays the same.
            k = self._noise_next
            if k == self._noise_avail:
                self._draw_noise()
                k = 0
            np.add(self._rpy_read, self._noise_read[k], out=self._rpy_read)
            self._noise_next = k + 1

    def _read_joints(self) -> None:
        q = self._q
        if self.config.quantize_encoders:
            np.multiply(self._enc, self._enc_inv, out=q)
            np.rint(q, out=q)
            np.multiply(q, self._enc_res, out=q)
        else:
            q[:] = self._enc

    @contextmanager
    def reading_only(self, reads: StateReads) -> Iterator[Simulator]:
        """Refresh only what a controller reads while inside; everything again on exit.

        For a loop whose controller reads only part of the state (``reads``, e.g.
        `DecoupledController.reads`): the other derived parts (q, foot_force, the later
        imu_rpy rows) are not computed per step and hold stale values inside. On exit they
        are brought up to date, with the same values a full refresh would have given (the
        IMU noise of the last step included), so the state after the loop is complete.

        Not re-entrant: the exit of an inner block would switch full refreshes back on.

        Args:
            reads: What the controller reads.

        Yields:
            This simulator.
        """
        n = max(0, min(int(reads.imu_rows), len(robot.IMUS)))
        self._read_q = bool(reads.joints)
        self._read_force = bool(reads.foot_force)
        if n == len(robot.IMUS):
            self._euler_read = self._euler
        elif n == 0:
            self._euler_read = _nothing
        else:
            self._euler_read = _ImuEuler(self._quat[:n], self._rpy[:n])
        self._rpy_read = self._rpy[:n]
        self._noise_read = [row[:n] for row in self._noise_rows]
        try:
            yield self
        finally:
            lazy = (self._read_q, self._read_force, self._euler_read is self._euler)
            self._read_q = self._read_force = True
            self._euler_read = self._euler
            self._rpy_read = self._rpy
            self._noise_read = self._noise_rows
            if not lazy[0]:
                self._read_joints()
            if not lazy[1]:
                np.minimum(self._fsr, self._fsr_max, out=self._force)
            if not lazy[2]:
                self._euler()
                if self._imu_sigma > 0.0 and self._noise_next > 0:
                    np.add(self._rpy, self._noise_rows[self._noise_next - 1], out=self._rpy)

    def _draw_noise(self) -> None:
        """Draw the IMU angle noise of the next `_noise_steps` control steps.

        `Generator.standard_normal` fills an array element by element, so one draw of k·12
        values gives exactly the numbers of k draws of 12; ``*= sigma`` is elementwise too.
        """
        n = self._noise_steps
        block = self._noise_block[:n]
        self._rng.standard_normal(out=block)
        block *= self._imu_sigma
        self._noise_avail = n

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


def _nothing() -> None:
    pass


def _ro(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.flags.writeable = False
    return v


class _ImuEuler:
    """ZYX Euler angles of the IMU quaternions, written in place into a fixed buffer.

    The products and sums are done on Python floats (``quat.tolist()`` once): a few hundred
    nanoseconds instead of ~20 numpy calls on 4-element arrays, each costing ~0.5 µs of
    dispatch. The transcendental functions stay numpy ufuncs, one call each for all IMUs:
    numpy's SIMD ``arctan2``/``arcsin`` do not round like libm's ``math.atan2``/``math.asin``
    in the last bit, and results must stay bit-identical to the vectorised original.
    Every product and sum is evaluated in the original order (IEEE arithmetic is exactly
    rounded, so the same operations give the same bits).

    ``arctan2`` writes the whole contiguous (n, 3) output (a strided output costs it twice as
    much): its pitch column gets atan2(0, 1) = 0, which ``arcsin`` then overwrites.

    Measured cost of keeping them (the closed loop timed alternately with each version, on
    this project's AVX-512 machine): ``math.atan2``/``math.asin`` ran 0-6 % faster in
    repeated runs, within the machine's noise, and change the last bit of ~10 % of the
    angles on AVX-512 CPUs (numpy's SVML kernels), i.e. the results; not worth it.

    Args:
        quat: Unit quaternions (w, x, y, z), shape (n, 4) (a view that is refreshed in place).
        out: Roll, pitch, yaw [rad], C-contiguous float64 of shape (n, 3), written by each call.
    """

    __slots__ = ("_quat", "_buf", "_num", "_den", "_sin", "_out", "_out_pitch", "_pack")

    def __init__(self, quat: np.ndarray, out: np.ndarray):
        n = quat.shape[0]
        if out.shape != (n, 3) or out.dtype != np.float64 or not out.flags.c_contiguous:
            raise ValueError("out must be a C-contiguous float64 array of shape (n, 3)")
        self._quat = quat
        # [atan2 numerators (n, 3) | denominators (n, 3) | asin arguments (n)], packed by one
        # struct call (cheaper than converting a Python list into the array).
        self._buf = np.zeros(7 * n)
        self._num = self._buf[: 3 * n].reshape(n, 3)
        self._den = self._buf[3 * n : 6 * n].reshape(n, 3)
        self._sin = self._buf[6 * n :]
        self._out = out
        self._out_pitch = out[:, 1]
        self._pack = struct.Struct(f"={7 * n}d").pack_into

    def __call__(self) -> None:
        """Recompute `out` from the current quaternions."""
        num: list[float] = []
        den: list[float] = []
        sin: list[float] = []
        for w, x, y, z in self._quat.tolist():
            # roll = atan2(2(wx + yz), 1 - 2(x² + y²)); yaw = atan2(2(wz + xy), 1 - 2(y² + z²))
            num += ((w * x + y * z) * 2.0, 0.0, (w * z + x * y) * 2.0)
            den += ((x * x + y * y) * -2.0 + 1.0, 1.0, (y * y + z * z) * -2.0 + 1.0)
            # pitch = asin(2(wy - zx)), clipped as np.clip does (NaN passes through)
            a = (w * y - z * x) * 2.0
            sin.append(-1.0 if a < -1.0 else (1.0 if a > 1.0 else a))
        self._pack(self._buf, 0, *num, *den, *sin)
        np.arctan2(self._num, self._den, out=self._out)
        np.arcsin(self._sin, out=self._out_pitch)


def _quat_to_rpy(quat: np.ndarray, out: np.ndarray, tmp: np.ndarray | None = None) -> None:
    """ZYX Euler angles of unit quaternions (w, x, y, z), written in place.

    Args:
        quat: Quaternions, shape (n, 4).
        out: Roll, pitch, yaw [rad], shape (n, 3).
        tmp: Unused (kept for callers of the former signature).
    """
    _ImuEuler(quat, out)()
