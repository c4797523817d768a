import numpy as np
import pytest

from marta import robot
from marta.control.waist import (
    TABLE7_GAINS,
    TABLE7_PRINTED,
    THESIS_STEP_S,
    WaistConfig,
    WaistController,
    from_discrete,
)
from marta.errors import MartaInputError
from marta.experiments import get_experiment
from marta.rollout import run_trial


def test_table7_conversion():
    kp, ki, kd = TABLE7_PRINTED["waist_pitch"]
    assert from_discrete((kp, ki, kd)) == (kp, ki / THESIS_STEP_S, kd * THESIS_STEP_S)
    assert TABLE7_GAINS["waist_pitch"] == pytest.approx((3.6, 0.524, 0.12375))


def test_modes_validated():
    with pytest.raises(MartaInputError, match="mode"):
        WaistConfig.make({"waist_pitch": "PD"})
    with pytest.raises(MartaInputError, match="unknown joint"):
        WaistConfig.make({"hip": "PID"})
    cfg = WaistConfig.make({"waist_pitch": "P"})
    assert cfg.mode("waist_roll") == "fixed" and cfg.mode("waist_pitch") == "P"


class _State:
    def __init__(self, rpy, gyro):
        self.imu_rpy = np.array(rpy)
        self.imu_gyro = np.array(gyro)


def test_correction_sign_opposes_trunk_lean(sim):
    cfg = WaistConfig.make({j: "PID" for j in robot.WAIST_JOINTS})
    w = WaistController(cfg, sim.home_targets, 0.01, sim.ctrl_low, sim.ctrl_high)
    st = _State(np.zeros((4, 3)), np.zeros((4, 3)))
    w.reset(st)
    st.imu_rpy[0] = [0.05, 0.1, 0.0]  # leaning right and forward
    out = sim.home_targets.copy()
    w.act(st, out)
    assert (
        out[robot.JOINT_INDEX["waist_pitch"]] < sim.home_targets[robot.JOINT_INDEX["waist_pitch"]]
    )
    assert out[robot.JOINT_INDEX["waist_roll"]] < sim.home_targets[robot.JOINT_INDEX["waist_roll"]]


def test_fixed_mode_holds_home(sim):
    w = WaistController(WaistConfig.make({}), sim.home_targets, 0.01, sim.ctrl_low, sim.ctrl_high)
    assert not w.active


def test_pid_waist_keeps_trunk_closer_to_vertical_under_push():
    push = (1.0, (10.0, 0.0, 0.0), 0.1)
    fixed = run_trial(get_experiment("EXP-01"), None, 1, 4.0, log=True, push=push)
    pid = run_trial(get_experiment("EXP-05"), None, 1, 4.0, log=True, push=push)
    assert not fixed.fell and not pid.fell
    assert pid.log["tilt_deg"].max() < 0.6 * fixed.log["tilt_deg"].max()
