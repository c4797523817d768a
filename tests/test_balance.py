from dataclasses import replace

import numpy as np
import pytest

import marta
from marta.control.balance import GAIN_BOUNDS, SWAY_BINS, BalanceConfig
from marta.errors import MartaInputError
from marta.experiments import experiment_from_dict
from marta.rollout import nominal_sway, run_trial


def _with(gait, **gains):
    exp = gait.experiment
    return replace(exp, controller=replace(exp.controller, balance=BalanceConfig(**gains)))


def test_zero_gains_change_nothing():
    g = marta.load_gait()
    a = run_trial(g.experiment, g.genome, 5, 3.0)
    b = run_trial(_with(g), g.genome, 5, 3.0)
    assert (a.dx_m, a.dy_m, a.time_s) == (b.dx_m, b.dy_m, b.time_s)
    assert "balance" not in g.experiment.to_dict()["controller"]  # old hashes hold


def test_feedback_changes_the_walk_and_round_trips():
    g = marta.load_gait()
    exp = _with(g, kp_pitch=-1.0, kp_roll=1.0, ki_pitch=-1.0)
    a = run_trial(g.experiment, g.genome, 5, 4.0)
    b = run_trial(exp, g.genome, 5, 4.0)
    assert (a.dx_m, a.dy_m) != (b.dx_m, b.dy_m)
    assert experiment_from_dict(exp.to_dict()) == exp
    c = run_trial(experiment_from_dict(exp.to_dict()), g.genome, 5, 4.0)
    assert (c.dx_m, c.dy_m) == (b.dx_m, b.dy_m)


def test_nominal_sway_is_the_gaits_own_and_deterministic():
    g = marta.load_gait()
    s1 = nominal_sway(g.experiment.controller, g.genome)
    from marta import rollout

    rollout._SWAY_CACHE.clear()
    s2 = nominal_sway(g.experiment.controller, g.genome)
    assert s1.shape == (SWAY_BINS, 4) and np.array_equal(s1, s2)
    # the pelvis rolls from side to side every cycle: a few degrees, zero-mean-ish
    roll = np.degrees(s1[:, 1])
    assert 1.0 < roll.max() - roll.min() < 30.0


def test_bad_gains_are_named():
    with pytest.raises(MartaInputError, match="kp_pitch"):
        BalanceConfig(kp_pitch=float("nan"))
    with pytest.raises(MartaInputError, match="limit_rad"):
        BalanceConfig(limit_rad=2.0)
    assert set(GAIN_BOUNDS) <= set(BalanceConfig().to_dict())
