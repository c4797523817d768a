"""What a controller sees of the robot: plain numpy types, no simulator.

`RobotState` and `StateReads` live here, apart from the simulator, so that `marta.control`
(and anything else that only reads sensors) never imports MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from marta import robot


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
