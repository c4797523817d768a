"""Balance while walking: feedback from the robot's own IMUs and foot pads (ours).

The thesis's future work asks for ankle strategies that balance the walking robot, not only
the standing one. The open-loop TFS legs play the same pattern whatever the floor does; this
module adds, on top of the gait's targets:

* **ankle feedback** from the pelvis IMU: pitch and roll errors (P), their rates (D) and a
  slow integral (I, for slopes), applied to the ankles of the feet that carry the weight
  (each foot's share of the pad load);
* **stepping feedback**: hip pitch and roll offsets of the swing leg from the trunk's error
  and rate (a capture-point-style foot placement);
* **floor feed-forward** from the foot IMUs (the thesis's ANK-02 levels the feet with them
  on the flat floor): a loaded sole lies on the floor, so its tilt, low-pass filtered, is
  the floor's slope, and both ankles are offset by a gain times it from the first step;
* **swing-foot clearance**: the leg whose pads carry (almost) nothing is folded further
  (hip and ankle flex by half of the extra knee bend, so the sole stays parallel) and its
  toe is lifted, so that the swing foot clears bump edges it would otherwise catch;
* **terrain adaptation** from the foot IMUs: a loaded sole that a bump tilts away from the
  gait's own foot attitude at this phase takes its ankle with it, so the tilt stays in the
  ankle and does not reach the leg and the trunk (the opposite of ANK-02's levelling, which
  turns a sole that cannot move, so the leg above it turns instead);
* **heading hold** from the pelvis IMU's yaw: the loaded leg's hip yaw turns the pelvis
  back towards the heading it had at the first control step, so that a small asymmetry of
  the gait does not add up to a curved path (the thesis's robot has no yaw feedback: its
  hip yaw joints hold their pose).

The error is measured against the gait's **own sway**: the pelvis normally swings a few
degrees every cycle, and feedback on the raw angles would fight the gait. The sway is a
per-phase table of the nominal gait on the flat floor (`rollout.nominal_sway`), scaled by the
damping factor during the ramp; the feet's attitude per phase is in the same table, for the
terrain adaptation. All gains default to 0 (no feedback).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from marta import robot
from marta.errors import MartaInputError
from marta.types import RobotState

#: Phase bins of the sway table (per gait cycle).
SWAY_BINS = 40
#: Columns of the sway table: the pelvis's pitch, roll [rad], pitch rate, roll rate [rad/s],
#: then the left and the right foot IMU's pitch and roll [rad].
SWAY_COLUMNS = 8
_PELVIS = robot.IMU_INDEX["pelvis"]
_FOOT_IMU = (robot.IMU_INDEX["left_foot"], robot.IMU_INDEX["right_foot"])
_J = robot.JOINT_INDEX
_ANKLE_PITCH = (_J["left_ankle_pitch"], _J["right_ankle_pitch"])
_ANKLE_ROLL = (_J["left_ankle_roll"], _J["right_ankle_roll"])
_HIP_PITCH = (_J["left_hip_pitch"], _J["right_hip_pitch"])
_HIP_ROLL = (_J["left_hip_roll"], _J["right_hip_roll"])
_KNEE_PITCH = (_J["left_knee_pitch"], _J["right_knee_pitch"])
_HIP_YAW = (_J["left_hip_yaw"], _J["right_hip_yaw"])


@dataclass(frozen=True)
class BalanceConfig:
    """Gains of the walking-balance feedback (all 0: none).

    Attributes:
        kp_pitch: Ankle pitch per pelvis pitch error [rad/rad].
        kd_pitch: Ankle pitch per pelvis pitch-rate error [rad/(rad/s)].
        ki_pitch: Ankle pitch per integrated pitch error [rad/(rad·s)].
        kp_roll: Ankle roll per pelvis roll error [rad/rad].
        kd_roll: Ankle roll per pelvis roll-rate error [rad/(rad/s)].
        ki_roll: Ankle roll per integrated roll error [rad/(rad·s)].
        step_pitch: Swing hip pitch per (pitch error + 0.1 s x pitch rate) [rad/rad].
        step_roll: Swing hip roll per (roll error + 0.1 s x roll rate) [rad/rad].
        floor_pitch: Floor feed-forward: both ankles' pitch targets move by
            −floor_pitch × the estimated floor pitch [rad/rad] (the loaded soles' IMU
            pitch, low-pass filtered). Which sign helps was measured (RESULTS §13).
        floor_roll: The same for ankle roll and the floor's roll [rad/rad].
        floor_tau_s: Time constant of the floor estimate's low-pass filter [s].
        swing_lift: Extra knee bend of the swing leg [rad] (hip pitch and ankle pitch
            each take half of it, the sole stays parallel), scaled by the swing gate
            max(0, 1 − 2 × the leg's share of the pad load) × the damping factor: full
            with an unloaded foot once the ramp is over, none from double support on.
        swing_toe: Toe-up ankle pitch of the swing foot [rad], by the same gate.
        terrain_pitch: Terrain adaptation: each foot's ankle pitch moves by
            −terrain_pitch × its share of the pad load × (its IMU pitch − the nominal gait's
            foot pitch at this phase) [rad/rad]. Positive: a sole tilted by a bump keeps its
            tilt in the ankle, so the leg keeps its attitude (1: all of it); negative levels
            the sole, as ANK-02 does.
        terrain_roll: The same for ankle roll and the foot's roll [rad/rad].
        heading_yaw: Heading hold: each foot's hip yaw moves by this times the pelvis's yaw
            error (its yaw minus the first control step's, low-pass filtered over one gait
            period, which averages out the gait's own yaw swing), times the foot's share of
            the pad load [rad/rad]. Positive: a loaded foot stands still on the floor, so
            its hip yaw turns the pelvis back (yaw joints turn about +z).
        limit_rad: Largest correction of any one joint [rad].
        integral_limit: Largest |integral| of an error [rad·s].
    """

    kp_pitch: float = 0.0
    kd_pitch: float = 0.0
    ki_pitch: float = 0.0
    kp_roll: float = 0.0
    kd_roll: float = 0.0
    ki_roll: float = 0.0
    step_pitch: float = 0.0
    step_roll: float = 0.0
    floor_pitch: float = 0.0
    floor_roll: float = 0.0
    floor_tau_s: float = 0.3
    swing_lift: float = 0.0
    swing_toe: float = 0.0
    terrain_pitch: float = 0.0
    terrain_roll: float = 0.0
    heading_yaw: float = 0.0
    limit_rad: float = 0.3
    integral_limit: float = 0.5

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            lo, hi = _SETTING_RANGES.get(f.name, (-20.0, 20.0))
            if (
                isinstance(v, bool)
                or not isinstance(v, int | float)
                or not (math.isfinite(v) and lo <= v <= hi)
            ):
                raise MartaInputError(f"balance.{f.name} = {v!r} is outside [{lo:g}, {hi:g}]")

    @property
    def active(self) -> bool:
        """Whether any gain is non-zero."""
        return any(
            getattr(self, f.name) != 0.0 for f in fields(self) if f.name not in _SETTING_RANGES
        )

    def to_dict(self) -> dict[str, float]:
        """JSON form.

        The floor, swing, terrain and heading settings appear only when they differ from
        their defaults, so that older experiments keep their hash.
        """
        d = asdict(self)
        if (self.floor_pitch, self.floor_roll, self.floor_tau_s) == (0.0, 0.0, 0.3):
            for k in ("floor_pitch", "floor_roll", "floor_tau_s"):
                d.pop(k)
        if (self.swing_lift, self.swing_toe) == (0.0, 0.0):
            d.pop("swing_lift")
            d.pop("swing_toe")
        if (self.terrain_pitch, self.terrain_roll) == (0.0, 0.0):
            d.pop("terrain_pitch")
            d.pop("terrain_roll")
        if self.heading_yaw == 0.0:
            d.pop("heading_yaw")
        return d


#: Settings that are not gains, and their ranges.
_SETTING_RANGES: dict[str, tuple[float, float]] = {
    "limit_rad": (0.0, 1.0),
    "integral_limit": (0.0, 1.0),
    "floor_tau_s": (0.01, 10.0),
}


#: The gains a search may set, with their bounds (for tuning and genome extensions).
GAIN_BOUNDS: dict[str, tuple[float, float]] = {
    "kp_pitch": (-3.0, 3.0),
    "kd_pitch": (-0.5, 0.5),
    "ki_pitch": (-5.0, 5.0),
    "kp_roll": (-3.0, 3.0),
    "kd_roll": (-0.5, 0.5),
    "ki_roll": (-5.0, 5.0),
    "step_pitch": (-2.0, 2.0),
    "step_roll": (-2.0, 2.0),
    "floor_pitch": (-2.0, 2.0),
    "floor_roll": (-2.0, 2.0),
    "swing_lift": (0.0, 0.5),
    "swing_toe": (-0.3, 0.3),
    "terrain_pitch": (-1.0, 1.5),
    "terrain_roll": (-1.0, 1.5),
    "heading_yaw": (-1.0, 3.0),
}


class BalanceController:
    """Adds the balance feedback to the 25 targets already in `out`.

    Args:
        config: The gains.
        period_s: The gait period T [s].
        sway: The nominal gait's pelvis (pitch, roll, pitch rate, roll rate) and feet (left
            pitch, roll, right pitch, roll) per phase bin, shape (`SWAY_BINS`,
            `SWAY_COLUMNS`) [rad, rad/s], at full amplitude (d_f = 1).
        ctrl_dt: Control period [s].
        home: The 25 home targets [rad]: the heading hold writes the hip yaw targets as their
            home value plus its correction (no other part drives them, so `out` keeps
            whatever was last written there). None: 0.
    """

    def __init__(
        self,
        config: BalanceConfig,
        period_s: float,
        sway: np.ndarray,
        ctrl_dt: float,
        home: np.ndarray | None = None,
    ):
        if sway.shape != (SWAY_BINS, SWAY_COLUMNS):
            raise ValueError(
                f"sway must have shape ({SWAY_BINS}, {SWAY_COLUMNS}), got {sway.shape}"
            )
        self.config = config
        self._inv_T = 1.0 / period_s
        self._T = period_s
        self._sway = [tuple(row[:4]) for row in sway.tolist()]
        self._feet = [(tuple(row[4:6]), tuple(row[6:8])) for row in sway.tolist()]
        self._dt = ctrl_dt
        self._ip = self._ir = 0.0
        self._floor: list[float] | None = None
        self._floor_alpha = min(1.0, ctrl_dt / config.floor_tau_s)  # per control step
        self._swing = config.swing_lift != 0.0 or config.swing_toe != 0.0
        #: Whether the floor feed-forward is on.
        self.uses_floor = config.floor_pitch != 0.0 or config.floor_roll != 0.0
        self._terrain = config.terrain_pitch != 0.0 or config.terrain_roll != 0.0
        #: Whether `act` reads the feet's IMUs (the floor feed-forward or the terrain
        #: adaptation is on); the controller's `reads` declares them from this.
        self.reads_feet = self.uses_floor or self._terrain
        self._heading = config.heading_yaw != 0.0
        self._yaw_home = (0.0, 0.0) if home is None else (float(home[_HIP_YAW[0]]),
                                                          float(home[_HIP_YAW[1]]))  # fmt: skip
        self._yaw_alpha = min(1.0, ctrl_dt / period_s)  # the filter's time constant: T
        self._yaw0: float | None = None
        self._ey = 0.0

    def reset(self) -> None:
        """Clear the integrals, the floor estimate and the heading reference."""
        self._ip = self._ir = 0.0
        self._floor = None
        self._yaw0 = None
        self._ey = 0.0

    def act(self, state: RobotState, out: np.ndarray, t: float, d_f: float) -> None:
        """Correct `out` in place.

        Args:
            state: The robot's state.
            out: The 25 targets (gait and ankle strategy already in).
            t: Time since the gait started [s].
            d_f: The gait's damping factor now (scales the sway reference).
        """
        c = self.config
        u = t / self._T + 1e-9
        k = int((u - math.floor(u)) * SWAY_BINS) % SWAY_BINS
        rp, rr, rwp, rwr = self._sway[k]
        rpy = state.imu_rpy[_PELVIS].tolist()
        gyro = state.imu_gyro[_PELVIS].tolist()
        ep = rpy[1] - d_f * rp
        er = rpy[0] - d_f * rr
        wp = gyro[1] - d_f * rwp
        wr = gyro[0] - d_f * rwr
        lim_i = c.integral_limit
        self._ip = max(-lim_i, min(lim_i, self._ip + ep * self._dt))
        self._ir = max(-lim_i, min(lim_i, self._ir + er * self._dt))
        f = state.foot_force
        fl, fr = float(f[0].sum()), float(f[1].sum())
        total = fl + fr
        share = (0.5, 0.5) if total < 1.0 else (fl / total, fr / total)
        ank_p = c.kp_pitch * ep + c.kd_pitch * wp + c.ki_pitch * self._ip
        ank_r = c.kp_roll * er + c.kd_roll * wr + c.ki_roll * self._ir
        step_p = c.step_pitch * (ep + 0.1 * wp)
        step_r = c.step_roll * (er + 0.1 * wr)
        lim = c.limit_rad
        floor_p = floor_r = 0.0
        if self.uses_floor:
            floor_p, floor_r = self._floor_estimate(state, share, total)
        if self._terrain:
            feet = self._feet[k]
            foot_rpy = (state.imu_rpy[_FOOT_IMU[0]].tolist(), state.imu_rpy[_FOOT_IMU[1]].tolist())
        if self._heading:
            self._heading_hold(rpy[2], share, total, out)
        for side in (0, 1):
            w = share[side]
            out[_ANKLE_PITCH[side]] += _clip(w * ank_p - c.floor_pitch * floor_p, lim)
            out[_ANKLE_ROLL[side]] += _clip(w * ank_r - c.floor_roll * floor_r, lim)
            if self._terrain and total >= 1.0:
                # The foot's tilt beyond its own at this phase is the ground's under it; the
                # ankle takes it (the sole cannot turn on the ground, so a stiff ankle would
                # pass it to the leg). Ankle pitch turns about -y, IMU pitch about +y.
                roll, pitch, _ = foot_rpy[side]
                nominal_p, nominal_r = feet[side]
                tp = pitch - d_f * nominal_p
                tr = roll - d_f * nominal_r
                out[_ANKLE_PITCH[side]] -= _clip(w * c.terrain_pitch * tp, lim)
                out[_ANKLE_ROLL[side]] += _clip(w * c.terrain_roll * tr, lim)
            out[_HIP_PITCH[side]] += _clip((1.0 - w) * step_p, lim)
            out[_HIP_ROLL[side]] += _clip((1.0 - w) * step_r, lim)
            if self._swing and total >= 1.0:
                # Joint signs: pitch joints turn about -y, so + swings the leg forward and
                # lifts the toe; the knee bends negative (decoupled's mapping).
                # Scaled by d_f: the clearance is part of the stride, grown by the same ramp.
                gate = d_f * max(0.0, 1.0 - 2.0 * w)
                lift = _clip(gate * c.swing_lift, lim)
                out[_KNEE_PITCH[side]] -= lift
                out[_HIP_PITCH[side]] += 0.5 * lift
                out[_ANKLE_PITCH[side]] += 0.5 * lift + _clip(gate * c.swing_toe, lim)

    def _heading_hold(
        self, yaw: float, share: tuple[float, float], total: float, out: np.ndarray
    ) -> None:
        """Write the hip yaw targets: home plus the heading correction of the loaded legs."""
        if self._yaw0 is None:
            self._yaw0 = yaw
        e = math.remainder(yaw - self._yaw0, math.tau)  # wrapped: the error, not the turns
        self._ey += self._yaw_alpha * (e - self._ey)
        c = self.config
        for side in (0, 1):
            # Airborne or unloaded: no foot to turn the pelvis against, so no correction.
            w = share[side] if total >= 1.0 else 0.0
            corr = _clip(w * c.heading_yaw * self._ey, c.limit_rad)
            out[_HIP_YAW[side]] = self._yaw_home[side] + corr

    def _floor_estimate(
        self, state: RobotState, share: tuple[float, float], total: float
    ) -> tuple[float, float]:
        """The floor's pitch and roll under the feet [rad], low-pass filtered.

        A loaded sole lies on the floor, so its IMU's tilt is the floor's; each foot counts
        by its share of the pad load. The first reading initialises the filter, so the
        feet are level with the floor from the first control step.
        """
        rpy = state.imu_rpy
        meas_p = share[0] * float(rpy[_FOOT_IMU[0], 1]) + share[1] * float(rpy[_FOOT_IMU[1], 1])
        meas_r = share[0] * float(rpy[_FOOT_IMU[0], 0]) + share[1] * float(rpy[_FOOT_IMU[1], 0])
        if self._floor is None:
            self._floor = [meas_p, meas_r]
        elif total >= 1.0:  # airborne or unloaded feet say nothing about the floor
            a = self._floor_alpha
            self._floor[0] += a * (meas_p - self._floor[0])
            self._floor[1] += a * (meas_r - self._floor[1])
        return self._floor[0], self._floor[1]


def _clip(x: float, lim: float) -> float:
    return lim if x > lim else (-lim if x < -lim else x)
