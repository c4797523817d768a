import importlib
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import marta.envs
from marta.envs.pid_tuning import PIDTuningEnv
from marta.errors import MartaInputError
from marta.tuning.qlearning import synthetic_reward
from marta.tuning.ziegler_nichols import PIDGains


def test_check_env_passes():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker reports problems as warnings
        check_env(gym.make("MartaPIDTuning-v0").unwrapped)


def test_gym_make_without_arguments():
    env = gym.make("MartaPIDTuning-v0")
    obs, info = env.reset(seed=0)
    np.testing.assert_allclose(obs, [3.6, 0.021, 2.5], rtol=1e-6)
    assert info["gains"] == {"kp": 3.6, "ki": 0.021, "kd": 2.5}
    obs, reward, terminated, truncated, info = env.step(1)
    assert reward == pytest.approx(synthetic_reward(PIDGains(3.7, 0.021, 2.5)))
    assert info["action"] == "kp+"
    assert not terminated and not truncated
    env.close()


def test_module_prefixed_id_and_reimport():
    importlib.reload(marta.envs)  # registering again must neither raise nor warn twice
    env = gym.make("marta.envs:MartaPIDTuning-v0", max_steps=3)
    assert env.observation_space.shape == (3,)
    env.close()


def test_truncation_and_reset_to_start():
    env = PIDTuningEnv(max_steps=3)
    env.reset(seed=1)
    flags = [env.step(5)[3] for _ in range(3)]
    assert flags == [False, False, True]
    assert env.gains == PIDGains(3.6, 0.021, 2.8)
    obs, _ = env.reset()
    np.testing.assert_allclose(obs, [3.6, 0.021, 2.5], rtol=1e-6)


def test_custom_reward_and_cache():
    calls = []

    def reward(g):
        calls.append(g)
        return -abs(g.kp - 4.0)

    env = PIDTuningEnv(reward_fn=reward, start_gains=(3.0, 0.0, 1.0), max_steps=20)
    env.reset()
    rewards = [env.step(a)[1] for a in (1, 2, 1, 0, 0)]
    assert rewards == pytest.approx([-0.9, -1.0, -0.9, -0.9, -0.9])
    assert env.reward_evaluations == len(calls) == 2  # (3.1) and (3.0), cached afterwards
    # Gains never go below zero: Ki starts at 0 and "ki-" keeps it there.
    obs, *_ = env.step(4)
    assert obs[1] == 0.0
    assert env.observation_space.contains(obs)


def test_bad_arguments():
    with pytest.raises(MartaInputError):
        PIDTuningEnv(max_steps=0)
    env = PIDTuningEnv()
    env.reset()
    with pytest.raises(MartaInputError):
        env.step(7)


def test_robot_reward_option():
    from marta.tuning.robot import ROBOT_STEPS, THESIS_START_CONTINUOUS, RobotReward

    env = PIDTuningEnv(reward="robot", max_steps=2)
    assert isinstance(env.reward_fn, RobotReward) and env.reward_fn.joint == "waist_pitch"
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(obs, THESIS_START_CONTINUOUS, rtol=1e-6)
    obs, reward, _, _, info = env.step(1)  # kp + 0.1
    assert info["gains"]["kp"] == pytest.approx(THESIS_START_CONTINUOUS[0] + ROBOT_STEPS[0])
    # Deterministic simulation: a fresh reward object scores the same gains identically.
    assert reward == RobotReward("waist_pitch")(env.gains)
    assert -5.0 < reward < 0.0  # the standing robot keeps its trunk within a few degrees
    with pytest.raises(MartaInputError):
        PIDTuningEnv(reward="bogus")
