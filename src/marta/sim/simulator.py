"""The Simulator: owns MjModel/MjData. ``reset(seed)`` / ``step(targets)`` -> `RobotState`.

The Simulator is the only place that touches `mujoco.MjData`. Controllers receive a
`RobotState` (read-only sensor arrays) and return the 25 joint targets. One `step` advances one
control period `ctrl_dt` with ``mj_step(..., nstep - 1)`` (sensors off: nobody reads them
there) plus one last ``mj_step`` that evaluates them, so there is no per-physics-step Python
loop. The perturbations it applies at `reset` come from `marta.sim.randomization`, the
sensor model from `marta.sim.sensors`.
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from marta import robot
from marta._mujoco import mujoco
from marta.errors import MartaInputError
from marta.sim import randomization
from marta.sim.randomization import Perturbation, PerturbationConfig, Stratum, check_range
from marta.sim.sensors import (
    ENCODER_RESOLUTION_RAD,
    ENCODER_STEPS_PER_RAD,
    ImuEuler,
    nothing,
    read_only,
)
from marta.sim.terrain import Terrain
from marta.sim.windows import TerrainWindows, move_state
from marta.types import RobotState, StateReads

MODEL_DIR = Path(__file__).resolve().parent.parent / "models" / "marta"
SCENE_XML = MODEL_DIR / "scene.xml"
ROBOT_XML = MODEL_DIR / "marta.xml"

_TARGET_SHAPE = (robot.DOF,)
_NO_TILE = (math.inf, -math.inf, math.inf, -math.inf)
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


#: Toe-joint modes (`SimConfig.toe`) -> scale of the toe servos' stiffness.
TOE_COMPLIANT_SCALE = 0.1
TOE_MODES: dict[str, float] = {"driven": 1.0, "compliant": TOE_COMPLIANT_SCALE, "free": 0.0}


@dataclass(frozen=True)
class SimConfig:
    """Simulator settings.

    Attributes:
        sim_dt: Physics time step [s].
        ctrl_dt: Control period [s]; a whole multiple of `sim_dt`.
        perturbation: Ranges of the per-trial perturbations drawn at `reset`.
        quantize_encoders: Round joint angles to the servo's 4096 steps/rev.
        latency_s: Actuator latency: commanded targets reach the servos this much later [s],
            a whole multiple of `sim_dt` (a servo bus's write, read and filtering).
        toe: The toe joints (thesis future work): "driven" (the servo holds its target,
            the default), "compliant" (servo stiffness x`TOE_COMPLIANT_SCALE`: a spring
            around the target) or "free" (stiffness 0: only the joint's own damping).
    """

    sim_dt: float = robot.SIM_DT_S
    ctrl_dt: float = robot.CTRL_DT_S
    perturbation: PerturbationConfig = field(default_factory=PerturbationConfig)
    quantize_encoders: bool = True
    latency_s: float = 0.0
    toe: str = "driven"

    def __post_init__(self) -> None:
        if self.toe not in TOE_MODES:
            raise MartaInputError(f"toe = {self.toe!r}; allowed: {', '.join(TOE_MODES)}")
        check_range("sim_dt", self.sim_dt, 1e-4, 0.01)
        check_range("ctrl_dt", self.ctrl_dt, self.sim_dt, 0.1)
        ratio = self.ctrl_dt / self.sim_dt
        if abs(ratio - round(ratio)) > 1e-6:
            raise MartaInputError(
                f"ctrl_dt = {self.ctrl_dt} s must be a whole multiple of sim_dt = {self.sim_dt} s"
            )
        check_range("latency_s", self.latency_s, 0.0, 0.5)
        steps = self.latency_s / self.sim_dt
        if abs(steps - round(steps)) > 1e-6:
            raise MartaInputError(
                f"latency = {self.latency_s * 1000:g} ms must be a whole multiple of the "
                f"{self.sim_dt * 1000:g} ms physics step"
            )

    @property
    def latency_substeps(self) -> int:
        """Actuator latency in physics steps."""
        return round(self.latency_s / self.sim_dt)

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return round(self.ctrl_dt / self.sim_dt)


def load_model(
    path: str | os.PathLike[str] = SCENE_XML, sim_dt: float = robot.SIM_DT_S
) -> mujoco.MjModel:
    """Load the scene and set its physics step.

    Args:
        path: MJCF scene file.
        sim_dt: Physics time step [s].

    Returns:
        The compiled model.
    """
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as e:  # MuJoCo's parse and compile errors
        msg = " ".join(str(e).split())
        raise MartaInputError(f"scene {path}: {msg[:300]}") from None
    model.opt.timestep = sim_dt
    return model


class Simulator:
    """The simulated Marta: seeded resets, one control period per `step`, fall detection.

    Example:
        >>> sim = Simulator()
        >>> state = sim.reset(seed=3)
        >>> state = sim.step(sim.home_targets)
    """

    def __init__(
        self,
        config: SimConfig | None = None,
        model_path: str | os.PathLike[str] = SCENE_XML,
        windows: bool = True,
    ):
        """Load the scene and put the robot at `home`.

        Args:
            config: Simulator settings (default `SimConfig()`).
            model_path: MJCF scene file (default the shipped flat floor).
            windows: Step a scene of many static geoms (a bump layout) in terrain windows
                (`marta.sim.windows`): the same results, bit for bit, at less cost per
                step. False steps the whole scene (to compare, or to time it).
        """
        self.config = config or SimConfig()
        self.model = load_model(model_path, self.config.sim_dt)
        #: Whether this is the shipped flat floor, not a scene of its own (`fitness.ff8`).
        self.flat_floor = Path(model_path).resolve() == Path(SCENE_XML).resolve()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._substeps = self.config.substeps
        # A bump layout is stepped in windows holding only the bumps within the robot's
        # reach (`marta.sim.windows`): the same trial, bit for bit, at less cost per step.
        self._windows = None if self.flat_floor or not windows else TerrainWindows.of(
            model_path, m, functools.partial(load_model, sim_dt=self.config.sim_dt)
        )  # fmt: skip
        self._whole = (m, self.data)
        #: The tile whose window is stepped, as (x low, x high, y low, y high) [m]; empty
        #: while the whole scene is (after `reset`), so the first step picks one.
        self._tile_box = _NO_TILE
        self._root = 0 if self._windows is None else self._windows.root_body
        # Sensor values: MjData's own array, or with windows a copy that stays put while
        # the stepped MjData changes (the RobotState's views point into it).
        self._sens = self.data.sensordata if self._windows is None else np.zeros(m.nsensordata)

        actuators = [m.actuator(i).name for i in range(m.nu)]
        if tuple(actuators) != robot.JOINTS:
            raise MartaInputError(
                f"scene {model_path}: its actuators are not Marta's 25 in canonical order "
                f"({len(actuators)} found); include the robot's marta.xml"
            )
        try:
            self._home_key = m.key("home").id
        except KeyError:
            raise MartaInputError(
                f"scene {model_path}: no keyframe 'home' (include the robot's marta.xml, which "
                "defines it, and add no other joints)"
            ) from None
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
            block = self._sens[adr[0] : adr[0] + width * len(names)]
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
        toes = [robot.JOINTS.index(j) for j in ("left_toe_pitch", "right_toe_pitch")]
        self._nominal_kp[toes] *= TOE_MODES[self.config.toe]

        # Buffers the RobotState views point at, refreshed in place.
        self._t = np.zeros(())
        self._q = np.zeros(robot.DOF)
        self._rpy = np.zeros((len(robot.IMUS), 3))
        self._force = np.zeros((2, robot.FOOT_FORCE_SENSORS_PER_FOOT))
        self._ctrl = np.zeros(robot.DOF)
        self._euler = ImuEuler(self._quat, self._rpy)
        # The per-step constants as arrays: a ufunc converts a Python float operand anew on
        # every call (~0.15 µs); the values, so the results, are the same doubles.
        self._enc_inv = np.full(robot.DOF, ENCODER_STEPS_PER_RAD)
        self._enc_res = np.full(robot.DOF, ENCODER_RESOLUTION_RAD)
        self._fsr_max = np.full(self._force.shape, robot.FOOT_FORCE_RANGE_N)
        # IMU noise, pre-scaled, for the next few control steps (see `_draw_noise`).
        self._noise_block = np.zeros((_NOISE_BLOCK_STEPS, len(robot.IMUS), 3))
        self._noise_rows: list[np.ndarray] = list(self._noise_block)
        # What `_read_sensors` refreshes (see `reading_only`); everything by default.
        self._read_q = self._read_force = True
        self._euler_read: Callable[[], None] = self._euler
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
            t=read_only(self._t),
            q=read_only(self._q),
            qd=read_only(self._vel),
            imu_rpy=read_only(self._rpy),
            imu_quat=read_only(self._quat),
            imu_gyro=read_only(self._gyro),
            imu_acc=read_only(self._acc),
            foot_force=read_only(self._force),
        )

        self.perturbation = Perturbation()
        self._rng = np.random.default_rng(0)
        self._imu_sigma = 0.0
        self._cos_fall = math.cos(math.radians(robot.FALL_TILT_DEG))
        self._push_steps_left = 0
        mujoco.mj_resetDataKeyframe(m, self.data, self._home_key)
        mujoco.mj_forward(m, self.data)
        self.terrain = Terrain(m, self.data)
        g = np.asarray(m.opt.gravity, dtype=np.float64)
        gn = float(np.linalg.norm(g))
        #: The world's "up": against gravity (unit vector).
        self.up = -g / gn if gn > 0 else np.array([0.0, 0.0, 1.0])
        # The shipped flat floor under plain gravity keeps the original, cheapest checks.
        self._plain_world = self.terrain.is_flat and g[0] == 0.0 and g[1] == 0.0 and g[2] < 0
        if self._plain_world:
            self.standing_pelvis_height = float(self.data.xpos[self._pelvis, 2])
        else:  # the same figure, measured from the soles rather than from z = 0
            soles = self.data.geom_xpos[self._pads, 2] - m.geom_size[self._pads, 0]
            self.standing_pelvis_height = float(self.data.xpos[self._pelvis, 2] - soles.min())
        self._lat_q, self._lat_r = divmod(self.config.latency_substeps, self._substeps)
        self._lat_hist = np.tile(self.home_targets, (self._lat_q + 2, 1))
        self._lat_next = 0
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
        if self._windows is not None:
            # Reset and seat the robot in the whole scene; the first step moves it into the
            # window of its tile.
            self._bind(*self._whole)
            self._tile_box = _NO_TILE
        m, d = self.model, self.data
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self._rng = rng
        # Our own generator may draw the noise of many steps at once (same numbers, same
        # order); a caller's generator must not be advanced beyond what the trial used.
        self._noise_steps = 1 if rng is seed else _NOISE_BLOCK_STEPS
        self._noise_next = self._noise_avail = 0
        pc = self.config.perturbation
        self.perturbation, noise = randomization.draw(pc, rng, robot.DOF, stratum)
        self._imu_sigma = math.radians(pc.imu_noise_deg)
        self._perturb(m, self._nominal_friction)

        mujoco.mj_resetDataKeyframe(m, d, self._home_key)
        if pc.joint_noise_rad > 0.0:
            q = d.qpos[self._joint_qadr] + noise
            d.qpos[self._joint_qadr] = np.clip(
                q, m.jnt_range[m.actuator_trnid[:, 0], 0], m.jnt_range[m.actuator_trnid[:, 0], 1]
            )
        if pc.joint_noise_rad > 0.0 or not self._plain_world:
            # Re-seat the feet on the ground so the trial starts neither mid-air nor inside it.
            mujoco.mj_kinematics(m, d)
            lowest = np.min(d.geom_xpos[self._pads, 2] - m.geom_size[self._pads, 0])
            if not self._plain_world:
                lowest = min(
                    float(d.geom_xpos[i, 2] - m.geom_size[i, 0])
                    - self.terrain.height(float(d.geom_xpos[i, 0]), float(d.geom_xpos[i, 1]))
                    for i in self._pads
                )
            d.qpos[2] -= lowest
        self._lat_hist[:] = self.home_targets
        self._lat_next = 0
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
        if self._windows is not None:
            x, y = self._xpos[self._root, 0], self._xpos[self._root, 1]
            b = self._tile_box
            if not (b[0] <= x < b[1] and b[2] <= y < b[3]):
                self._enter_window(float(x), float(y))
        d = self.data
        self._ctrl_in[:] = targets
        self.step_physics()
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
        if self._plain_world:
            self.fallen = self.diverged is not None or (
                self._xmat[self._chest, 8] < self._cos_fall
                or self._xpos[self._pelvis, 2] < self._fall_height
            )
        else:
            self.fallen = self.diverged is not None or self._fallen_on_terrain()
        return self.state

    def _fallen_on_terrain(self) -> bool:
        """Trunk tilt against gravity, pelvis height above the ground under it."""
        r, up = self._xmat[self._chest], self.up
        if r[2] * up[0] + r[5] * up[1] + r[8] * up[2] < self._cos_fall:
            return True
        x, y, z = self._xpos[self._pelvis]
        if z - self.terrain.max_top >= self._fall_height:
            return False  # above the highest ground: no ray needed
        return bool(z - self.terrain.height(float(x), float(y)) < self._fall_height)

    def step_physics(self) -> None:
        """Advance the physics alone by one control period, with the targets already in ctrl.

        No sensor refresh, divergence or fall check: `step` adds those. Public for benchmarks
        that time the physics of a trajectory apart from the rest of the loop.

        Sensors are read only after the period's last physics step, so their evaluation (the
        accelerometers' extra RNE pass included) is switched off for the others: ~6 % of the
        physics. Sensor values never feed back into the dynamics, so qpos, qvel and the final
        sensordata are bit-identical to one ``mj_step(nstep=substeps)``.
        """
        m, d = self.model, self.data
        if self._lat_q or self._lat_r:
            self._delayed_physics()
            return
        if self._quiet_substeps:
            opt = self._opt
            flags = opt.disableflags
            opt.disableflags = flags | _SENSOR_OFF
            try:
                mujoco.mj_step(m, d, self._quiet_substeps)
            finally:
                opt.disableflags = flags
        mujoco.mj_step(m, d)

    def _delayed_physics(self) -> None:
        """One control period with the targets arriving `latency_s` late.

        With a latency of q periods and r physics steps, the first r physics steps of this
        period apply the targets commanded q + 1 periods ago and the rest those of q periods
        ago (`home` before the trial had any).
        """
        m, d = self.model, self.data
        hist, n = self._lat_hist, len(self._lat_hist)
        k = self._lat_next
        hist[k] = self._ctrl_in
        self._lat_next = (k + 1) % n
        q, r = self._lat_q, self._lat_r
        older, newer = hist[(k - q - 1) % n], hist[(k - q) % n]
        if r:
            self._ctrl_in[:] = older
            mujoco.mj_step(m, d, r)
        self._ctrl_in[:] = newer
        mujoco.mj_step(m, d, self._substeps - r)
        self._ctrl_in[:] = hist[k]  # ctrl keeps showing what was commanded

    def _check_divergence(self) -> None:
        w = self.data.warning
        for k, code in enumerate(_FATAL_WARNINGS):
            if w[code].number != self._warn0[k]:
                self.diverged = f"MuJoCo warning {code.name} at t = {self.data.time:.3f} s"
                return
        if not math.isfinite(self.data.qacc.sum()):
            self.diverged = f"non-finite accelerations at t = {self.data.time:.3f} s"

    def _perturb(self, m: mujoco.MjModel, friction: np.ndarray) -> None:
        """Set this trial's friction and servo-gain scales in `m`.

        Args:
            m: The whole scene or a window.
            friction: Its geoms' unperturbed sliding friction [-].
        """
        gain = self.perturbation.servo_gain_scale
        m.geom_friction[:, 0] = friction * self.perturbation.friction_scale
        m.actuator_gainprm[:, 0] = self._nominal_kp * gain
        m.actuator_biasprm[:, 1] = -self._nominal_kp * gain

    def _bind(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        """Step `m` and `d` from now on: the per-step views point into them."""
        self.model, self.data = m, d
        self._ctrl_in = d.ctrl
        self._opt = m.opt
        self._qacc = d.qacc
        self._xmat = d.xmat
        self._xpos = d.xpos
        self._warn_numbers = d.warning.number

    def _enter_window(self, x: float, y: float) -> None:
        """Move the simulation into the window of the tile holding (x, y) [m].

        The state moves as MuJoCo's integration state; the trial's perturbations are set
        in the window's model; the warning counters are counted from here on.
        """
        assert self._windows is not None
        tile = self._windows.tile(x, y)
        try:
            w = self._windows.window(tile)
        except (ValueError, OSError):
            # No window file could be written or compiled (the scene's folder went away):
            # the whole scene, for the rest of the trial, gives the same results.
            move_state((self.model, self.data), self._whole)
            self._bind(*self._whole)
            self._tile_box = (-math.inf, math.inf, -math.inf, math.inf)
        else:
            move_state((self.model, self.data), (w.model, w.data))
            self._perturb(w.model, w.friction)
            self._bind(w.model, w.data)
            self._tile_box = self._windows.bounds(tile)
        self._warn0 = [self.data.warning[c].number for c in _FATAL_WARNINGS]
        self._warn_all0 = self._warn_numbers.tolist()

    def _read_sensors(self) -> None:
        if self._windows is not None:
            self._sens[:] = self.data.sensordata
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
            self._euler_read = nothing
        else:
            self._euler_read = ImuEuler(self._quat[:n], self._rpy[:n])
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
    def facts(self) -> dict[str, Any]:
        """Robot facts read from the compiled model (``marta info``).

        Returns:
            dof, joints, mass_kg, height_m (top of the highest geom at `home`), foot
            (length_m, width_m of the left sole and toe), per-actuator servo, max torque
            [N·m], max speed [rad/s] (torque / back-EMF damping), kp [N·m/rad] and range
            [rad], the sensors, and the physics and control periods [s].
        """
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, self._home_key)
        mujoco.mj_forward(m, d)
        top = max(
            d.geom_xpos[i, 2] + _half_height(m, d, i)
            for i in range(m.ngeom)
            if m.geom_bodyid[i] != 0
        )
        xs: list[float] = []
        ys: list[float] = []
        for i in range(m.ngeom):
            if m.geom(i).name in ("left_sole", "left_toe"):
                c, sz = d.geom_xpos[i], m.geom_size[i]
                xs += [c[0] - sz[0], c[0] + sz[0]]
                ys += [c[1] - sz[1], c[1] + sz[1]]
        actuators = {}
        for i, j in enumerate(robot.JOINTS):
            damping = m.dof_damping[m.jnt_dofadr[m.actuator_trnid[i, 0]]]
            actuators[j] = {
                "servo": robot.SERVO_OF[j].name,
                "max_torque_nm": float(m.actuator_forcerange[i, 1]),
                "max_speed_rad_s": round(float(m.actuator_forcerange[i, 1] / damping), 3),
                "kp_nm_per_rad": float(m.actuator_gainprm[i, 0]),
                "range_rad": [float(x) for x in m.actuator_ctrlrange[i]],
            }
        n_pads = robot.FOOT_FORCE_SENSORS_PER_FOOT
        return {
            "dof": m.nu,
            "joints": [m.actuator(i).name for i in range(m.nu)],
            "mass_kg": round(float(np.sum(m.body_mass)), 4),
            "height_m": round(float(top), 4),
            "foot": {
                "length_m": round(max(xs) - min(xs), 4),
                "width_m": round(max(ys) - min(ys), 4),
            },
            "actuators": actuators,
            "sensors": {
                "imu": list(robot.IMUS),
                "foot_force": {side: n_pads for side in robot.SIDES},
                "joint_encoders": m.nu,
            },
            "sim_dt_s": float(m.opt.timestep),
            "ctrl_dt_s": self.config.ctrl_dt,
        }

    @property
    def home_key(self) -> int:
        """Index of the `home` keyframe in the model."""
        return self._home_key

    @property
    def time(self) -> float:
        """Simulated time since reset [s]."""
        return float(self.data.time)

    def reference_xy(self) -> np.ndarray:
        """Mid-ankle reference position in the ground plane (thesis §6.4.3) [m], shape (2,)."""
        a, b = self._ankles
        return 0.5 * (self.data.site_xpos[a, :2] + self.data.site_xpos[b, :2])

    def trunk_tilt_deg(self) -> float:
        """Angle between the chest's z axis and the vertical (against gravity) [deg]."""
        r = self.data.xmat[self._chest]
        if self._plain_world:
            c = float(r[8])
        else:
            c = float(r[2] * self.up[0] + r[5] * self.up[1] + r[8] * self.up[2])
        return math.degrees(math.acos(max(-1.0, min(1.0, c))))

    def pelvis_height(self) -> float:
        """Pelvis height above the ground under it [m]."""
        x, y, z = self.data.xpos[self._pelvis]
        return float(z - self.terrain.height(float(x), float(y)))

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


def _half_height(m: mujoco.MjModel, d: mujoco.MjData, i: int) -> float:
    """Half the vertical extent of geom `i` in its current pose [m] (boxes, spheres, capsules)."""
    t = m.geom_type[i]
    s = m.geom_size[i]
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        r = d.geom_xmat[i].reshape(3, 3)
        return float(np.abs(r[2]) @ s)
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return float(s[0])
    if t == mujoco.mjtGeom.mjGEOM_CAPSULE:
        r = d.geom_xmat[i].reshape(3, 3)
        return float(abs(r[2, 2]) * s[1] + s[0])
    return 0.0
