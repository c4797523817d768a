import numpy as np
import pytest

from marta import robot
from marta.control.decoupled import TFS_JOINTS, ControllerConfig, DecoupledController
from marta.control.tfs import TFSGenerator, genome_from_dict
from marta.control.waist import WaistConfig

J = robot.JOINT_INDEX
G = genome_from_dict(
    {
        "T": 0.8,
        "D_plus": 0.2,
        "A_plvP": -0.15,
        "O_plvP": 0.12,
        "A_plvR": 0.06,
        "t2_plvR": 0.1,
        "C_knP": -0.3,
        "O_knP": -0.25,
        "t2_knP": 0.05,
    }
)


class _State:
    def __init__(self, t):
        self.t = np.array(t)
        self.imu_rpy = np.zeros((4, 3))
        self.imu_gyro = np.zeros((4, 3))


def _ctrl(sim, blend=0.0):
    cfg = ControllerConfig(WaistConfig.make({}), posture_blend_s=blend)
    return DecoupledController(cfg, G, sim.home_targets, 0.01, sim.ctrl_low, sim.ctrl_high)


def test_mapping_of_thesis_angles(sim):
    c = _ctrl(sim)
    c.reset(_State(0.0))
    t = 3.7
    out = c.act(_State(t)).copy()
    a = dict(
        zip(
            (
                "d_f",
                "RplvP",
                "LplvP",
                "RknP",
                "LknP",
                "RplvR",
                "LplvR",
                "shP",
                "RankP",
                "LankP",
                "RankR",
                "LankR",
            ),
            TFSGenerator(G).angles(t),
            strict=True,
        )
    )
    assert out[J["right_hip_pitch"]] == a["RplvP"] and out[J["left_hip_pitch"]] == a["LplvP"]
    assert out[J["right_knee_pitch"]] == a["RknP"] and out[J["left_knee_pitch"]] == a["LknP"]
    assert out[J["right_hip_roll"]] == a["RplvR"] and out[J["left_hip_roll"]] == a["LplvR"]
    assert out[J["left_shoulder_pitch"]] == a["shP"]
    assert out[J["right_shoulder_pitch"]] == -a["shP"]
    assert out[J["right_ankle_pitch"]] == a["RankP"] and out[J["left_ankle_roll"]] == a["LankR"]


def test_undriven_joints_stay_home(sim):
    c = _ctrl(sim)
    c.reset(_State(0.0))
    out = c.act(_State(2.3))
    for j in robot.JOINTS:
        if j not in TFS_JOINTS:
            assert out[J[j]] == sim.home_targets[J[j]], j


def test_posture_blend_starts_at_home(sim):
    c = _ctrl(sim, blend=0.5)
    c.reset(_State(0.0))
    assert np.allclose(c.act(_State(0.0)), sim.home_targets)
    mid = c.act(_State(0.25)).copy()
    end = _ctrl(sim).act(_State(0.25))
    k = J["left_knee_pitch"]
    assert min(sim.home_targets[k], end[k]) <= mid[k] <= max(sim.home_targets[k], end[k])


def test_no_tfs_means_home(sim):
    cfg = ControllerConfig(WaistConfig.make({}))
    c = DecoupledController(cfg, None, sim.home_targets, 0.01, sim.ctrl_low, sim.ctrl_high)
    assert np.array_equal(c.act(_State(1.0)), sim.home_targets)


def test_act_does_not_allocate_new_buffers(sim):
    c = _ctrl(sim)
    a = c.act(_State(1.0))
    b = c.act(_State(1.01))
    assert a is b
    with pytest.raises(AssertionError):
        np.testing.assert_array_equal(a, _ctrl(sim).act(_State(0.3)))
