import numpy as np
import pytest

from conftest import GENOME
from marta.control.tfs import genome_from_dict
from marta.experiments import EXPERIMENTS, get_experiment
from marta.fitness import FITNESS, EpisodeSummary
from marta.gait import load_gait
from marta.rollout import run_trial, save_log, trial_seed
from marta.sim.simulator import Simulator

G = genome_from_dict(GENOME)


def test_trial_seed_is_pure_and_distinct():
    assert trial_seed(7, 3, 1) == trial_seed(7, 3, 1)
    seeds = {trial_seed(7, g, t) for g in range(20) for t in range(3)}
    assert len(seeds) == 60


def test_fitness_consistent_with_figures():
    r = run_trial(get_experiment("EXP-05"), G, 11, 3.0)
    s = EpisodeSummary(r.dx_m, r.dy_m, r.time_s, r.fell, 3.0)
    for name, f in FITNESS.items():
        assert r.fitness[name] == pytest.approx(f(s))


def test_stops_the_moment_it_falls():
    wild = genome_from_dict(
        {
            "T": 0.3,
            "D_plus": 0.7,
            "A_plvP": 0.7,
            "O_plvP": -0.7,
            "A_plvR": 0.7,
            "t2_plvR": 0.0,
            "C_knP": 1.0,
            "O_knP": -1.0,
            "t2_knP": 0.0,
        }
    )
    r = run_trial(get_experiment("EXP-01"), wild, 1, 10.0, log=True)
    assert r.fell and r.time_s < 10.0
    assert r.sim_seconds == pytest.approx(r.time_s, abs=1e-9)
    assert len(r.log["t"]) == round(r.time_s / 0.01)


def test_log_contents(tmp_path):
    r = run_trial(get_experiment("EXP-05"), G, 1, 1.0, log=True)
    log = r.log
    n = len(log["t"])
    assert log["qpos"].shape[0] == n and log["foot_pos"].shape == (n, 2, 3)
    assert log["targets"].shape == (n, 25) and log["waist_q"].shape == (n, 3)
    save_log(log, tmp_path / "x.npz")
    back = np.load(tmp_path / "x.npz", allow_pickle=False)
    assert np.array_equal(back["qpos"], log["qpos"])
    assert list(back["joint_names"])[0] == "waist_yaw"


def test_same_seed_same_trial():
    e = get_experiment("ROBUST")
    a = run_trial(e, G, 5, 2.0)
    b = run_trial(e, G, 5, 2.0)
    assert a.to_dict() == b.to_dict()
    assert a.perturbation["servo_gain_scale"] != 1.0


@pytest.mark.parametrize("name", sorted(EXPERIMENTS))
def test_unlogged_trial_equals_logged_trial(name):
    # The training loop refreshes only what the controller declares it reads
    # (`DecoupledController.reads`); a logged trial refreshes everything. A part read but
    # not declared goes stale in training alone, so the videos and pushed trials would walk
    # a different controller from the one trained (the floor feed-forward's foot IMUs did).
    exp = get_experiment(name)
    g = load_gait().genome
    sim = Simulator(exp.sim_config())
    a = run_trial(exp, g, 5, 3.0, sim=sim)
    b = run_trial(exp, g, 5, 3.0, log=True)
    assert (a.dx_m, a.dy_m, a.time_s, a.fell) == (b.dx_m, b.dy_m, b.time_s, b.fell)
    assert sim.data.qpos.tobytes() == b.log["qpos"][-1].tobytes()
