"""The decoupled controller: waist PID + TFS gait + ankle strategy -> 25 joint targets.

Mapping of the thesis's angles (thesis sign convention, `tfs.ANGLE_NAMES`) onto the model's
joints (`robot` conventions; see docs/thesis-mapping.md):

==================  =====================================  =====
thesis angle        joint                                  sign
==================  =====================================  =====
RplvP / LplvP       right_hip_pitch / left_hip_pitch       +1
RknP / LknP         right_knee_pitch / left_knee_pitch     +1
RplvR / LplvR       right_hip_roll / left_hip_roll         +1
RankP / LankP       right_ankle_pitch / left_ankle_pitch   +1
RankR / LankR       right_ankle_roll / left_ankle_roll     +1
shP                 left_shoulder_pitch                    +1
shP                 right_shoulder_pitch                   -1
==================  =====================================  =====

The leg pitch joints all turn about -y, so the thesis's "knee bent = negative" and eq. 105's
foot-levelling sum hold with sign +1. The single shoulder curve (eq. 104) drives the arms in
antiphase: the left arm swings forward (+shP) while the right leg does (RplvP > 0 when
A_plvP > 0), as in human gait. The TFS angles are absolute joint angles; they replace `home`
after a short smooth blend from `home` (`posture_blend_s`) so the first cycle's static
offset pose is not a step input. Joints neither part drives (toes, head, hip yaw, shoulder
roll, elbows; Figure 21's uncontrolled joints) stay at `home`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from marta import robot
from marta.control.ankle import AnkleConfig, AnkleController
from marta.control.balance import BalanceConfig, BalanceController
from marta.control.tfs import ANGLE_INDEX, TFSGenerator
from marta.control.waist import WaistConfig, WaistController
from marta.types import RobotState, StateReads

_J = robot.JOINT_INDEX
_A = ANGLE_INDEX
#: (thesis angle index, joint index, sign), in `tfs.ANGLE_NAMES` order.
THESIS_TO_JOINT: tuple[tuple[int, int, float], ...] = (
    (_A["RplvP"], _J["right_hip_pitch"], 1.0),
    (_A["LplvP"], _J["left_hip_pitch"], 1.0),
    (_A["RknP"], _J["right_knee_pitch"], 1.0),
    (_A["LknP"], _J["left_knee_pitch"], 1.0),
    (_A["RplvR"], _J["right_hip_roll"], 1.0),
    (_A["LplvR"], _J["left_hip_roll"], 1.0),
    (_A["shP"], _J["left_shoulder_pitch"], 1.0),
    (_A["shP"], _J["right_shoulder_pitch"], -1.0),
    (_A["RankP"], _J["right_ankle_pitch"], 1.0),
    (_A["LankP"], _J["left_ankle_pitch"], 1.0),
    (_A["RankR"], _J["right_ankle_roll"], 1.0),
    (_A["LankR"], _J["left_ankle_roll"], 1.0),
)
_SRC = np.array([s for s, _, _ in THESIS_TO_JOINT], dtype=np.intp)
_DST = np.array([d for _, d, _ in THESIS_TO_JOINT], dtype=np.intp)
_SIGN = np.array([g for _, _, g in THESIS_TO_JOINT])
# The signs are ±1, so the per-step "multiply by the sign" is a negation of the few -1 rows
# (x * -1.0 and -x are the same double); checked here so a new mapping cannot break that.
assert set(_SIGN.tolist()) <= {1.0, -1.0}
_NEG: tuple[int, ...] = tuple(i for i, g in enumerate(_SIGN.tolist()) if g < 0.0)
#: Joints the TFS generator drives (the rest of the body below the waist stays at home).
TFS_JOINTS: tuple[str, ...] = tuple(robot.JOINTS[d] for d in _DST)


@dataclass(frozen=True)
class ControllerConfig:
    """Everything that defines the decoupled controller apart from the genome.

    Attributes:
        waist: Waist modes and gains.
        ankle: Ankle strategy.
        ramp_cycles: Damping-factor ramp length (thesis §6.4.4) [cycles].
        posture_blend_s: Smooth blend from `home` to the gait's posture at the start [s].
        balance: Walking-balance feedback (`control.balance`); off by default.
    """

    waist: WaistConfig
    ankle: AnkleConfig = field(default_factory=AnkleConfig)
    ramp_cycles: int = 4
    posture_blend_s: float = 0.5
    balance: BalanceConfig = field(default_factory=BalanceConfig)

    def to_dict(self) -> dict:
        """JSON-able form (``balance`` only when on, so older configs keep their hash)."""
        d = {
            "waist": self.waist.to_dict(),
            "ankle": self.ankle.to_dict(),
            "ramp_cycles": self.ramp_cycles,
            "posture_blend_s": self.posture_blend_s,
        }
        if self.balance.active:
            d["balance"] = self.balance.to_dict()
        return d


class DecoupledController:
    """`RobotState` -> 25 joint targets. Allocation-free per step.

    Args:
        config: Waist, ankle and ramp settings.
        genome: The 9 TFS parameters (`tfs.GENES` order), or None to stand at `home` (TFS off).
        home: The 25 `home` targets [rad].
        ctrl_dt: Control period [s].
        ctrl_low: Lower target limits [rad].
        ctrl_high: Upper target limits [rad].
        sway: The nominal gait's pelvis sway per phase (`control.balance`), needed when the
            balance feedback is on.
    """

    def __init__(
        self,
        config: ControllerConfig,
        genome: np.ndarray | None,
        home: np.ndarray,
        ctrl_dt: float,
        ctrl_low: np.ndarray,
        ctrl_high: np.ndarray,
        sway: np.ndarray | None = None,
    ):
        self.config = config
        self.home = np.array(home, dtype=np.float64)
        self.tfs = None if genome is None else TFSGenerator(genome, config.ramp_cycles)
        self.waist = WaistController(config.waist, self.home, ctrl_dt, ctrl_low, ctrl_high)
        self.ankle = AnkleController(config.ankle)
        self._angles = np.zeros(len(ANGLE_INDEX))
        self._gait = np.zeros(len(_DST))
        self._home_gait = self.home[_DST].copy()
        self._targets = self.home.copy()
        self._blend = float(config.posture_blend_s)
        # Fixed at construction; looked up once instead of every control step.
        self._ankle_act = self.ankle.act if config.ankle.strategy != "ANK-01" else None
        self._waist_act = self.waist.act if self.waist.active else None
        self.balance: BalanceController | None = None
        if config.balance.active and self.tfs is not None:
            if sway is None:
                raise ValueError("the balance feedback needs the gait's nominal sway")
            self.balance = BalanceController(
                config.balance, self.tfs.period, sway, ctrl_dt, home=self.home
            )

    @property
    def reads(self) -> StateReads:
        """The parts of the state `act` reads; `rollout.run_trial` refreshes only these.

        t, and the imu_rpy/imu_gyro rows of the chest (waist PID), of the pelvis (balance
        feedback) and of the feet (ANK-02/03 feedback, the floor feed-forward's estimate);
        foot_force with the balance feedback; never q. Keep this in step with `act` and the
        parts it calls (tests/test_rollout.py compares every experiment's unlogged trial
        with a logged one, which refreshes everything).
        """
        rows = 0
        if self._waist_act is not None:
            rows = robot.IMU_INDEX["chest"] + 1
        if self._ankle_act is not None:
            rows = len(robot.IMUS)  # pelvis and both feet (rows 1..3)
        if self.balance is not None:
            rows = max(rows, robot.IMU_INDEX["pelvis"] + 1)
            if self.balance.reads_feet:
                # The floor estimate and the terrain adaptation read the soles' tilt: without
                # these rows the estimate froze at the first step's reading in every
                # unlogged trial (RESULTS §17).
                rows = len(robot.IMUS)
        return StateReads(imu_rows=rows, joints=False, foot_force=self.balance is not None)

    def reset(self, state: RobotState) -> None:
        """Start a trial (time origin = the state's time)."""
        self.waist.reset(state)
        if self.balance is not None:
            self.balance.reset()
        self._targets[:] = self.home

    def act(self, state: RobotState) -> np.ndarray:
        """Joint targets for this control step [rad] (an internal buffer; do not keep it)."""
        out = self._targets
        if self.tfs is not None:
            t = float(state.t)
            a = self.tfs.angles(t, self._angles)
            g = self._gait
            # ndarray.take, not np.take: the function's dispatch costs ~1.3 µs more per call;
            # mode="clip" writes straight into `g` (the indices are valid, so no clipping).
            a.take(_SRC, out=g, mode="clip")
            for i in _NEG:
                g[i] = -g[i]
            if t < self._blend:
                # smoothstep from home so the first cycle's offset pose is not a step input
                s = t / self._blend
                s = s * s * (3.0 - 2.0 * s)
                g -= self._home_gait
                g *= s
                g += self._home_gait
            out[_DST] = g
            if self._ankle_act is not None:  # ANK-01 adds no feedback
                self._ankle_act(state, out)
            if self.balance is not None:
                self.balance.act(state, out, t, float(a[0]))
        if self._waist_act is not None:
            self._waist_act(state, out)
        return out
