import csv

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from marta.errors import MartaInputError
from marta.tuning.qlearning import (
    ACTIONS,
    THESIS_START_GAINS,
    GainGrid,
    qlearning_tuning,
    synthetic_cost,
    synthetic_reward,
)
from marta.tuning.ziegler_nichols import PIDGains

# The thesis's reported result (§7.1.2) is (+2, +4, 0) grid steps from its start gains.
OPT = (3.8, 0.025, 2.5)


def l1_steps_to_opt(g: PIDGains) -> float:
    return -(
        round(abs(g.kp - OPT[0]) / 0.1)
        + round(abs(g.ki - OPT[1]) / 0.001)
        + round(abs(g.kd - OPT[2]) / 0.1)
    )


def test_grid_moves_and_bounds():
    grid = GainGrid(max_offsets=(3, 30, 30))
    assert len(ACTIONS) == 7
    s = (0, 0, 0)
    assert grid.move(s, 0) == s
    assert grid.gains(grid.move(s, 1)) == PIDGains(3.7, 0.021, 2.5)
    assert grid.gains(grid.move(s, 4)) == PIDGains(3.6, 0.020, 2.5)
    assert grid.gains(grid.move(s, 6)) == PIDGains(3.6, 0.021, 2.4)
    # Ki can go down 21 steps to exactly 0, never below.
    low = grid.clip((-100, -100, -100))
    assert grid.gains(low) == PIDGains(3.3, 0.0, 0.0)
    assert grid.move(low, 4) == low
    # Kp is limited by max_offsets = 3.
    assert grid.clip((10, 0, 0)) == (3, 0, 0)
    lo, hi = grid.gain_bounds()
    np.testing.assert_allclose(lo, [3.3, 0.0, 0.0])
    np.testing.assert_allclose(hi, [3.9, 0.051, 5.5])


@settings(max_examples=60, deadline=None)
@given(
    start=st.tuples(*[st.floats(0.0, 5.0, allow_nan=False)] * 3),
    actions=st.lists(st.integers(0, 6), max_size=80),
)
def test_grid_walk_stays_in_bounds(start, actions):
    grid = GainGrid(PIDGains(*start), max_offsets=(5, 5, 5))
    lo, hi = grid.gain_bounds()
    s = (0, 0, 0)
    for a in actions:
        s = grid.move(s, a)
        assert all(
            lo_i <= s_i <= hi_i for s_i, lo_i, hi_i in zip(s, grid.lower, grid.upper, strict=True)
        )
        g = np.array(grid.gains(s).as_tuple())
        assert np.all(g >= 0.0)
        assert np.all(g >= lo - 1e-12) and np.all(g <= hi + 1e-12)


def test_reaches_toy_optimum_and_policy_learns_it():
    for seed in (0, 1, 2):
        res = qlearning_tuning(l1_steps_to_opt, episodes=1000, seed=seed)
        assert res.best_gains == PIDGains(*OPT)
        assert res.best_reward == 0.0
        # Not only random search: the greedy policy of the learnt Q walks to the optimum.
        assert res.greedy_gains == PIDGains(*OPT)
        assert res.q_table_size > 1
        assert res.episodes == len(res.curve) == 1000
        bests = [r.best_reward for r in res.curve]
        assert bests == sorted(bests)


def test_same_seed_same_curve_and_other_seed_differs():
    a = qlearning_tuning(l1_steps_to_opt, episodes=50, seed=7)
    b = qlearning_tuning(l1_steps_to_opt, episodes=50, seed=7)
    c = qlearning_tuning(l1_steps_to_opt, episodes=50, seed=8)
    assert a.curve == b.curve
    assert a.best_gains == b.best_gains
    assert a.curve != c.curve


def test_reward_cache_counts_calls():
    calls = []

    def reward(g):
        calls.append(g)
        return l1_steps_to_opt(g)

    cached = qlearning_tuning(reward, episodes=30, seed=3)
    assert cached.reward_evaluations == len(calls) == len(set(calls))
    calls.clear()
    uncached = qlearning_tuning(reward, episodes=30, seed=3, cache_rewards=False)
    # One call for the start state plus one per step.
    assert uncached.reward_evaluations == len(calls) == 1 + 30 * 10
    assert uncached.curve == cached.curve  # deterministic reward: caching changes nothing


def test_callback_and_csv(tmp_path):
    seen = []
    res = qlearning_tuning(l1_steps_to_opt, episodes=5, steps_per_episode=4, callback=seen.append)
    assert seen == res.curve
    path = res.save_curve_csv(tmp_path / "sub" / "curve.csv")
    rows = list(csv.DictReader(path.open()))
    assert list(rows[0]) == ["episode", "return", "best_reward", "kp", "ki", "kd"]
    assert len(rows) == 5
    assert float(rows[-1]["best_reward"]) == res.best_reward
    assert float(rows[2]["kp"]) == res.curve[2].gains.kp
    d = res.to_dict()
    assert {"kp", "ki", "kd", "episodes"} <= set(d)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"episodes": 0},
        {"steps_per_episode": 0},
        {"epsilon": 1.5},
        {"gamma": -0.1},
        {"start_gains": (-1.0, 0.0, 0.0)},
        {"steps": (0.1, 0.0, 0.1)},
    ],
)
def test_bad_settings(kwargs):
    with pytest.raises(MartaInputError):
        qlearning_tuning(l1_steps_to_opt, **kwargs)


def test_non_finite_reward_is_an_error():
    with pytest.raises(ValueError, match="finite"):
        qlearning_tuning(lambda g: float("nan"), episodes=1)


def test_synthetic_reward_shape():
    start = synthetic_reward(THESIS_START_GAINS)
    better = synthetic_reward(PIDGains(4.3, 0.032, 2.0))
    assert -1.0 < start < better < 0.0
    # Unstable gains (kp below the gravity stiffness, or no integral action) hit the floor.
    assert synthetic_reward(PIDGains(0.5, 0.02, 2.5)) == -100.0
    assert synthetic_reward(PIDGains(3.6, 0.0, 2.5)) == -100.0
    # Exact infinite-horizon value against numerically integrated responses. The fast modes
    # decay within seconds but the integral mode (pole near -ki/(kp - mgl)) needs ~1000 s,
    # so integrate on a fine grid first and a coarse one after.
    from scipy import signal

    kp, ki, kd = 3.6, 0.021, 2.5
    den = [0.6, 0.3 + kd, kp - 1.0, ki]
    t = np.concatenate([np.linspace(0.0, 40.0, 40001), np.linspace(40.0, 3000.0, 30001)[1:]])

    def impulse(num):
        A, B, C, _ = signal.tf2ss(num, den)
        lam, V = np.linalg.eig(A)
        w = (C @ V).ravel() * np.linalg.solve(V, B).ravel()
        return np.real(w @ np.exp(np.outer(lam, t)))

    def ise(num):
        return np.trapezoid(impulse(num) ** 2, t)

    push = ise([1.0, 0.0]) + 0.1 * ise([kd, kp, ki])
    load = 1e-4 * ise([1.0])
    assert synthetic_cost(PIDGains(kp, ki, kd), load_weight=0.0) == pytest.approx(push, rel=1e-4)
    assert synthetic_cost(PIDGains(kp, ki, kd)) == pytest.approx(push + load, rel=1e-4)
