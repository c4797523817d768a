import numpy as np
import pytest

from marta import robot
from marta.control.ankle import AnkleConfig, AnkleController
from marta.errors import MartaInputError

J = robot.JOINT_INDEX


class _State:
    def __init__(self):
        self.imu_rpy = np.zeros((4, 3))


def test_ank01_is_pure_feedforward():
    st = _State()
    st.imu_rpy[2] = [0.2, 0.3, 0]
    out = np.ones(25)
    AnkleController(AnkleConfig("ANK-01")).act(st, out)
    assert np.array_equal(out, np.ones(25))


def test_ank02_levels_each_foot():
    st = _State()
    st.imu_rpy[robot.IMU_INDEX["left_foot"]] = [0.05, 0.1, 0.0]  # toes down, rolled right
    out = np.zeros(25)
    AnkleController(AnkleConfig("ANK-02")).act(st, out)
    assert out[J["left_ankle_pitch"]] == pytest.approx(0.1)  # dorsiflex to lift the toes
    assert out[J["left_ankle_roll"]] == pytest.approx(-0.05)
    assert out[J["right_ankle_pitch"]] == 0.0


def test_ank03_pelvis_term_beyond_max_incl():
    cfg = AnkleConfig("ANK-03", kp_ank=0.5, max_incl_rad=0.1)
    st = _State()
    st.imu_rpy[robot.IMU_INDEX["pelvis"], 1] = 0.05
    out = np.zeros(25)
    AnkleController(cfg).act(st, out)
    assert out[J["left_ankle_pitch"]] == 0.0
    st.imu_rpy[robot.IMU_INDEX["pelvis"], 1] = 0.2
    AnkleController(cfg).act(st, out)
    assert out[J["left_ankle_pitch"]] == pytest.approx(0.1)
    assert out[J["right_ankle_pitch"]] == pytest.approx(0.1)


def test_correction_is_limited():
    st = _State()
    st.imu_rpy[robot.IMU_INDEX["right_foot"], 1] = 2.0
    out = np.zeros(25)
    AnkleController(AnkleConfig("ANK-02", max_correction_rad=0.3)).act(st, out)
    assert out[J["right_ankle_pitch"]] == pytest.approx(0.3)


@pytest.mark.parametrize(
    "kw", [{"strategy": "ANK-04"}, {"k_foot": float("nan")}, {"max_incl_rad": -1.0}]
)
def test_bad_config(kw):
    with pytest.raises(MartaInputError):
        AnkleConfig(**kw)
