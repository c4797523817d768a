"""Waist PID tuning on the simulated robot (`marta.tuning.robot`, `marta tune`)."""

import csv
import json
from dataclasses import replace

import numpy as np
import pytest

import marta.tuning.robot as tr
from marta.cli import main
from marta.control.waist import TABLE7_GAINS
from marta.errors import MartaInputError
from marta.experiments import EXPERIMENTS, TUNED_GAINS_FILE, load_gains_file
from marta.rollout import run_trial
from marta.sim import PerturbationConfig, Simulator


@pytest.fixture(scope="module")
def zn_ultimate(sim):
    return tr.tune("zn-ultimate", "waist_pitch", progress=False, sim=sim).to_dict()


def test_zn_ultimate_table2_rule_exactly(zn_ultimate):
    r = zn_ultimate
    assert r["method"] == "zn-ultimate" and r["joint"] == "waist_pitch" and r["found"]
    ku, tu = r["ku"], r["tu"]
    assert ku > 0 and tu > 0
    kp = 0.6 * ku
    assert r["kp"] == kp
    assert r["ki"] == kp / (0.5 * tu)
    assert r["kd"] == kp * (0.125 * tu)
    # Ku lies inside the searched range and the sweep saw both sides of the boundary.
    lo, hi = tr.ULTIMATE_KP_RANGE
    assert lo < ku < hi
    classes = {c for _, c, _ in r["evaluations"]}
    assert "decaying" in classes and classes & {"growing", "sustained"}
    assert r["simulations"] <= 12 + 25 + 1  # bounded: sweep + bisection + the Ku run


def test_p_loop_at_ku_does_not_need_a_fall(sim, zn_ultimate):
    # Just above Ku the servo saturates into a bounded limit cycle: the robot stays up.
    plant = tr.WaistPlant("waist_pitch", sim)
    t, y = plant.simulate_p(1.2 * zn_ultimate["ku"])
    assert np.all(np.isfinite(y)) and t[-1] == pytest.approx(tr.ULTIMATE_SECONDS)
    late = y[len(y) // 2 :]
    assert 1e-3 < np.ptp(late) < np.radians(10)


def test_zn_step_standard_rule_exactly(sim):
    r = tr.tune("zn-step", "waist_pitch", progress=False, sim=sim).to_dict()
    assert r["method"] == "zn-step" and r["found"]
    L, T, K = r["L"], r["T"], r["K"]
    assert L > 0 and T > 0 and K > 0
    kp = 1.2 * (T / (K * L))
    assert r["kp"] == kp
    assert r["ki"] == kp / (2.0 * L)
    assert r["kd"] == kp * (0.5 * L)
    assert "K L" in r["rule"]  # the output says the rule is divided by the plant gain


@pytest.mark.slow
def test_qlearning_two_episodes_and_files(sim, tmp_path, capsys):
    out = tmp_path / "gains.json"
    res = tr.tune("qlearning", "waist_pitch", episodes=2, seed=3, out=out, progress=True, sim=sim)
    r = res.to_dict()
    assert r["method"] == "qlearning" and r["episodes"] == 2
    assert res.gains.as_tuple() == (r["kp"], r["ki"], r["kd"]) and res.out == str(out)
    for k in ("kp", "ki", "kd"):
        assert np.isfinite(r[k]) and r[k] >= 0
    assert r["start"]["source"] == "zn-ultimate"
    assert r["reward"] >= r["start"]["reward"]  # the best state seen includes the start
    gains = load_gains_file(out)
    assert gains == {"waist_pitch": (r["kp"], r["ki"], r["kd"])}
    doc = json.loads(out.read_text())
    assert doc["method"] == "qlearning" and doc["provenance"]["episodes"] == 2
    assert "--episodes 2 --seed 3" in doc["provenance"]["command"]
    with open(r["curve_csv"], newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["episode", "return", "best_reward", "kp", "ki", "kd"]
    assert len(rows) == 3
    assert doc["result"] == {k: v for k, v in r.items() if k not in ("curve", "out")}
    err = capsys.readouterr().err
    # A line per stage, and the episodes counted (a pipe gets lines, not a tqdm bar).
    assert "tune: zn-ultimate waist_pitch" in err and "tune: qlearning waist_pitch" in err
    assert "qlearning waist_pitch: 2/2 episode (100 %)" in err


def test_tune_result_is_frozen_and_keeps_the_json_order(zn_ultimate, sim):
    res = tr.tune("zn-step", "waist_roll", progress=False, sim=sim)
    with pytest.raises(AttributeError):
        res.kp = 0.0
    d = res.to_dict()
    assert list(d)[:7] == ["method", "joint", "kp", "ki", "kd", "found", "reason"]
    assert list(d)[-2:] == ["units", "table7"]  # no thesis_qlearning off waist_pitch
    assert list(zn_ultimate)[-3:] == ["units", "table7", "thesis_qlearning"]
    json.dumps(d, allow_nan=False)


def test_bad_inputs_raise():
    with pytest.raises(MartaInputError):
        tr.tune("pso")
    with pytest.raises(MartaInputError, match="not a waist DOF; allowed: waist_roll"):
        tr.tune("zn-step", "left_knee_pitch")
    with pytest.raises(MartaInputError):
        tr.tune("qlearning", episodes=0)


def test_reward_is_deterministic_and_penalises_falls(sim):
    reward = tr.RobotReward("waist_pitch", sim=sim)
    g = TABLE7_GAINS["waist_pitch"]
    a, b = reward.evaluate(g), reward.evaluate(g)
    assert a == b and not a["fell"] and a["reward"] == -a["rms_deg"]
    # The ZN step gains are beyond the P loop's critical gain: the robot shakes itself over.
    fallen = reward.evaluate((9.2, 459.0, 0.046))
    assert fallen["fell"] and fallen["reward"] < -10 * a["rms_deg"]


def _after_push(experiment, gains, sim, force_n):
    """Max and RMS of the true trunk tilt [deg] after a 0.1 s chest push at t = 1 s."""
    r = run_trial(
        experiment.with_gains({"waist_pitch": gains}),
        None,
        seed=0,
        seconds=4.0,
        sim=sim,
        log=True,
        push=(1.0, (force_n, 0.0, 0.0), 0.1),
    )
    after = r.log["t"] > 1.0
    tilt = r.log["tilt_deg"][after]
    return r.fell, float(tilt.max()), float(np.sqrt(np.mean(tilt**2)))


def test_shipped_tuned_gains_are_final_and_steadier_than_table7(sim):
    """Standing, pushed fore-aft: the shipped Q-learning gains vs Table 7 (EXP-05 waist).

    Measured (perturbations off, 6 N, 0.1 s): max tilt 0.15-0.16 deg vs 0.52-0.72 deg,
    RMS 0.05 deg vs 0.23-0.27 deg.
    """
    tuned = load_gains_file(TUNED_GAINS_FILE)["waist_pitch"]
    assert EXPERIMENTS["FINAL"].controller.waist.gain("waist_pitch") == tuned
    clean = replace(EXPERIMENTS["EXP-05"], perturbation=PerturbationConfig())
    for force in (6.0, -6.0):
        fell_q, max_q, rms_q = _after_push(clean, tuned, sim, force)
        fell_7, max_7, rms_7 = _after_push(clean, TABLE7_GAINS["waist_pitch"], sim, force)
        assert not fell_q and not fell_7
        assert max_q < 0.5 * max_7 and rms_q < 0.5 * rms_7


def test_with_thesis_imu_noise_the_advantage_disappears():
    """Honest limit: the reward is noise-free, so it rewards bandwidth.

    With the thesis arms' perturbations (0.2 deg IMU noise, joint noise, friction) the
    high-gain tuned loop passes more IMU noise into the waist, and after the same push it
    holds the trunk about as well as Table 7, not better (measured RMS tilt 0.25-0.29 deg
    vs 0.26-0.32 deg over seeds 0-2). This test pins "about equal", not "better".
    """
    tuned = load_gains_file(TUNED_GAINS_FILE)["waist_pitch"]
    noisy = EXPERIMENTS["EXP-05"]
    sim = Simulator(noisy.sim_config())
    fell_q, _, rms_q = _after_push(noisy, tuned, sim, 6.0)
    fell_7, _, rms_7 = _after_push(noisy, TABLE7_GAINS["waist_pitch"], sim, 6.0)
    assert not fell_q and not fell_7
    assert 0.7 * rms_7 < rms_q < 1.3 * rms_7


def test_cli_tune_json(capsys):
    assert main(["tune", "--method", "zn-ultimate", "--joint", "waist_pitch", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert {"method", "joint", "kp", "ki", "kd", "ku", "tu"} <= set(r)
    assert r["method"] == "zn-ultimate" and r["kp"] == 0.6 * r["ku"]


def test_cli_tune_not_found_exits_2(monkeypatch, capsys):
    # A kp range below the critical gain holds no sustained oscillation.
    monkeypatch.setattr(tr, "ULTIMATE_KP_RANGE", (0.5, 1.0))
    assert main(["tune", "--method", "zn-ultimate", "--json"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: zn-ultimate on waist_pitch found no gains")
    assert len(err.splitlines()) == 1
