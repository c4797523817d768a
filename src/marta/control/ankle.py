"""Ankle strategies ANK-01..ANK-03 (thesis §5.1.1 eq. 105–109, §6.4.5).

All three start from the open-loop ANK-01 feed-forward (eq. 105–106 for pitch, 108–109 for
roll, computed by `tfs.TFSGenerator`) and differ in the IMU feedback added on top:

* ANK-01: none.
* ANK-02: each ankle adds the tilt its foot IMU measures, so the sole is levelled towards
  the ground plane (pitch and roll): ``ank += k_foot * foot_tilt``.
* ANK-03: roll as ANK-02; pitch as ANK-02 plus ``Kp_ank * pelvis_pitch`` while the pelvis
  IMU pitch exceeds ``MaxIncl`` in magnitude (eq. 107).

Interpretation of eq. 107 (ambiguous in the thesis: absolute target or correction?): we read
it as a correction added to the eq. 105–106 feed-forward. An absolute target of
``-FeetSensor`` would ignore the leg posture: with a bent knee (O_knP < 0) and a flat foot the
sensor reads 0, the ankle would go to 0 and tip the sole by the whole hip + knee angle at the
first step. The thesis's ``-1.0`` factor is a sign convention (its sensor angle is measured in
the joint sense); in our joint convention the levelling correction is ``+foot_pitch`` (ankle
pitch turns about -y, IMU pitch about +y) and ``-foot_roll`` (both about +x).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from marta import robot
from marta.errors import MartaInputError
from marta.types import RobotState

STRATEGIES = ("ANK-01", "ANK-02", "ANK-03")

_CHEST, _PELVIS, _LFOOT, _RFOOT = (robot.IMU_INDEX[n] for n in robot.IMUS)
_J = robot.JOINT_INDEX
_LANKP, _RANKP = _J["left_ankle_pitch"], _J["right_ankle_pitch"]
_LANKR, _RANKR = _J["left_ankle_roll"], _J["right_ankle_roll"]


@dataclass(frozen=True)
class AnkleConfig:
    """Ankle strategy and its parameters.

    Attributes:
        strategy: "ANK-01", "ANK-02" or "ANK-03".
        k_foot: Gain on the foot IMU tilt (the thesis's 1.0 of eq. 107) [rad/rad].
        kp_ank: Gain on the pelvis IMU pitch beyond MaxIncl (eq. 107's Kp_ank) [rad/rad].
        max_incl_rad: Pelvis pitch magnitude above which the pelvis term acts (MaxIncl) [rad].
        max_correction_rad: Limit on the total feedback correction per ankle [rad].
    """

    strategy: str = "ANK-01"
    k_foot: float = 1.0
    kp_ank: float = 0.5
    max_incl_rad: float = 0.1
    max_correction_rad: float = 0.5

    def __post_init__(self) -> None:
        if self.strategy not in STRATEGIES:
            raise MartaInputError(f"ankle.strategy = {self.strategy!r}; allowed: {STRATEGIES}")
        for name, v, lo, hi in (
            ("k_foot", self.k_foot, -5.0, 5.0),
            ("kp_ank", self.kp_ank, -5.0, 5.0),
            ("max_incl_rad", self.max_incl_rad, 0.0, 1.0),
            ("max_correction_rad", self.max_correction_rad, 0.0, 1.0),
        ):
            if not (math.isfinite(v) and lo <= v <= hi):
                raise MartaInputError(f"ankle.{name} = {v!r} is outside [{lo}, {hi}]")

    def to_dict(self) -> dict:
        """JSON-able form."""
        return asdict(self)


class AnkleController:
    """Adds the strategy's IMU feedback to the ankle feed-forward already in `out`."""

    def __init__(self, config: AnkleConfig):
        self.config = config
        self._feedback = config.strategy != "ANK-01"
        self._pelvis_term = config.strategy == "ANK-03"

    def act(self, state: RobotState, out: np.ndarray) -> None:
        """Correct the ankle targets in `out` (the 25-vector, feed-forward filled) in place."""
        if not self._feedback:
            return
        c = self.config
        rpy = state.imu_rpy
        lim = c.max_correction_rad
        extra = 0.0
        if self._pelvis_term:
            pp = float(rpy[_PELVIS, 1])
            if abs(pp) >= c.max_incl_rad:
                extra = c.kp_ank * pp
        for pitch_idx, roll_idx, imu in ((_LANKP, _LANKR, _LFOOT), (_RANKP, _RANKR, _RFOOT)):
            dp = c.k_foot * float(rpy[imu, 1]) + extra
            dr = -c.k_foot * float(rpy[imu, 0])
            out[pitch_idx] += lim if dp > lim else (-lim if dp < -lim else dp)
            out[roll_idx] += lim if dr > lim else (-lim if dr < -lim else dr)
