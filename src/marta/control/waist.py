"""Waist controller: PID on the three waist DOFs keeps the trunk (chest IMU) vertical.

Each waist DOF has its own mode: ``fixed`` (held at `home`), ``P`` or ``PID``. The PID is in
position form: its output is the joint's offset from `home` [rad], so zero error means the
`home` waist posture. Its measurement is the chest IMU angle about the joint's axis and its
derivative is the chest rate gyro, not a difference of noisy angles.

Sign: every waist joint turns the chest in the same sense as the IMU angle it is paired with
(`robot` module docstring), so a positive trunk pitch is corrected by a negative waist pitch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from marta import robot
from marta.control.pid import PID
from marta.errors import MartaInputError
from marta.types import RobotState

MODES = ("fixed", "P", "PID")

#: Thesis Table 7 (Ziegler–Nichols in V-REP) as printed: waist ("hip" in the thesis)
#: (Kp, Ki, Kd) of a discrete PID, per control step.
TABLE7_PRINTED: dict[str, tuple[float, float, float]] = {
    "waist_pitch": (3.60, 0.0262, 2.475),
    "waist_roll": (0.36, 0.0007, 0.900),
    "waist_yaw": (0.60, 0.0044, 0.413),
}
#: Thesis §7.1.2 Q-learning result for the waist pitch, as printed.
THESIS_QLEARNING_PITCH_PRINTED = (3.8, 0.025, 2.5)
#: Control period the thesis's discrete gains refer to: V-REP's default 50 ms step [s].
THESIS_STEP_S = 0.05


def from_discrete(
    gains: tuple[float, float, float], step_s: float = THESIS_STEP_S
) -> tuple[float, float, float]:
    """Convert discrete per-step PID gains (u = Kp·e + Ki·Σe + Kd·Δe) to continuous ones.

    Returns:
        (kp [rad/rad], ki [1/s], kd [s]) for u = kp·e + ki·∫e dt + kd·de/dt.
    """
    kp, ki, kd = gains
    return kp, ki / step_s, kd * step_s


#: Table 7 in continuous units (kp [rad/rad], ki [1/s], kd [s]). Read literally as
#: continuous gains, Kd = 2.475 s turns rate-gyro jitter into ±35° target swings on our robot.
TABLE7_GAINS: dict[str, tuple[float, float, float]] = {
    j: from_discrete(g) for j, g in TABLE7_PRINTED.items()
}
THESIS_QLEARNING_PITCH = from_discrete(THESIS_QLEARNING_PITCH_PRINTED)
#: First-order filter on the derivative term [s].
DERIVATIVE_TAU_S = 0.02


@dataclass(frozen=True)
class WaistConfig:
    """Mode and gains of each waist DOF.

    Attributes:
        modes: Joint name -> "fixed" | "P" | "PID" for the three waist joints.
        gains: Joint name -> (kp, ki, kd); P mode uses kp only.
    """

    modes: tuple[tuple[str, str], ...]
    gains: tuple[tuple[str, tuple[float, float, float]], ...]

    @classmethod
    def make(
        cls, modes: dict[str, str], gains: dict[str, tuple[float, float, float]] | None = None
    ) -> WaistConfig:
        """Build from dicts; missing gains come from Table 7."""
        g = dict(TABLE7_GAINS)
        g.update(gains or {})
        for j, mode in modes.items():
            if j not in robot.WAIST_JOINTS:
                raise MartaInputError(f"waist: unknown joint {j!r}; allowed: {robot.WAIST_JOINTS}")
            if mode not in MODES:
                raise MartaInputError(f"waist: mode of {j} = {mode!r}; allowed: {MODES}")
        full = {j: modes.get(j, "fixed") for j in robot.WAIST_JOINTS}
        triples = []
        for j in robot.WAIST_JOINTS:
            kp, ki, kd = (float(x) for x in g[j])
            triples.append((j, (kp, ki, kd)))
        return cls(tuple(full.items()), tuple(triples))

    def mode(self, joint: str) -> str:
        """Mode of one waist joint."""
        return dict(self.modes)[joint]

    def gain(self, joint: str) -> tuple[float, float, float]:
        """(kp, ki, kd) of one waist joint."""
        return dict(self.gains)[joint]

    def to_dict(self) -> dict:
        """JSON-able form."""
        return {"modes": dict(self.modes), "gains": {j: list(v) for j, v in self.gains}}


class WaistController:
    """Keeps the chest vertical (and its heading) by moving the waist joints.

    Args:
        config: Modes and gains.
        home: The 25 `home` targets [rad].
        ctrl_dt: Control period [s].
        ctrl_low: Lower joint target limits, 25 values [rad].
        ctrl_high: Upper joint target limits, 25 values [rad].
    """

    def __init__(
        self,
        config: WaistConfig,
        home: np.ndarray,
        ctrl_dt: float,
        ctrl_low: np.ndarray,
        ctrl_high: np.ndarray,
    ):
        self.config = config
        self._loops: list[tuple[int, int, float, PID]] = []
        for j in robot.WAIST_JOINTS:
            mode = config.mode(j)
            if mode == "fixed":
                continue
            kp, ki, kd = config.gain(j)
            if mode == "P":
                ki = kd = 0.0
            idx = robot.JOINT_INDEX[j]
            h = float(home[idx])
            pid = PID(
                kp,
                ki,
                kd,
                ctrl_dt,
                float(ctrl_low[idx]) - h,
                float(ctrl_high[idx]) - h,
                tau=DERIVATIVE_TAU_S,
            )
            self._loops.append((idx, robot.WAIST_IMU_AXIS[j], h, pid))
        self._yaw0 = 0.0

    @property
    def active(self) -> bool:
        """Whether any waist DOF is under feedback."""
        return bool(self._loops)

    def reset(self, state: RobotState) -> None:
        """Clear the PID states and take the current chest heading as the yaw reference."""
        for _, _, _, pid in self._loops:
            pid.reset()
        self._yaw0 = float(state.imu_rpy[robot.IMU_INDEX["chest"], 2])

    def act(self, state: RobotState, out: np.ndarray) -> None:
        """Write the waist targets into `out` (the 25-vector) in place."""
        # Two small lists of Python floats (the same values float() gives) instead of six
        # numpy scalar reads; the chest is row 0.
        rpy = state.imu_rpy[0].tolist()
        gyro = state.imu_gyro[0].tolist()
        yaw0 = self._yaw0
        for idx, axis, home, pid in self._loops:
            setpoint = yaw0 if axis == 2 else 0.0
            out[idx] = home + pid.update(setpoint, rpy[axis], gyro[axis])
