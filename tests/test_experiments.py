import json

import numpy as np
import pytest

from conftest import GENOME
from marta.control.tfs import genome_from_dict
from marta.errors import MartaInputError
from marta.experiments import (
    EXPERIMENTS,
    experiment_from_dict,
    get_experiment,
    load_gains_file,
)
from marta.rollout import run_trial

G = genome_from_dict(GENOME)


def test_thesis_arms_registered():
    modes = {n: dict(EXPERIMENTS[n].controller.waist.modes) for n in EXPERIMENTS}
    assert set(modes["EXP-01"].values()) == {"fixed"}
    assert modes["EXP-02"] == {"waist_yaw": "fixed", "waist_roll": "fixed", "waist_pitch": "P"}
    assert modes["EXP-03"] == {"waist_yaw": "PID", "waist_roll": "fixed", "waist_pitch": "PID"}
    assert modes["EXP-04"] == {"waist_yaw": "fixed", "waist_roll": "PID", "waist_pitch": "PID"}
    assert set(modes["EXP-05"].values()) == {"PID"}
    for k in ("ANK-01", "ANK-02", "ANK-03"):
        assert EXPERIMENTS[k].controller.ankle.strategy == k
        assert modes[k] == modes["EXP-05"]
    assert modes["FINAL"] == modes["EXP-05"]


@pytest.mark.parametrize("name", list(EXPERIMENTS))
def test_every_experiment_runs_a_two_second_trial(name):
    e = EXPERIMENTS[name]
    r = run_trial(e, G, 3, 2.0)
    assert r.status == "ok" and 0 < r.time_s <= 2.0
    assert set(r.fitness) >= {"FF1", "FF2", "FF3", "FF4"}


@pytest.mark.parametrize("name", list(EXPERIMENTS))
def test_json_round_trip(name):
    e = EXPERIMENTS[name]
    assert experiment_from_dict(json.loads(json.dumps(e.to_dict()))) == e


def test_unknown_experiment():
    with pytest.raises(MartaInputError, match="EXP-05"):
        get_experiment("EXP-99")


def test_gains_file_forms(tmp_path):
    a = tmp_path / "a.json"
    a.write_text(json.dumps({"joint": "waist_pitch", "kp": 4.0, "ki": 0.5, "kd": 0.1}))
    assert load_gains_file(a) == {"waist_pitch": (4.0, 0.5, 0.1)}
    b = tmp_path / "b.json"
    b.write_text(json.dumps({"gains": {"waist_roll": [1, 0, 0.2]}}))
    e = get_experiment("EXP-05").with_gains(load_gains_file(b))
    assert e.controller.waist.gain("waist_roll") == (1.0, 0.0, 0.2)
    for bad, msg in [
        ({"gains": {"hip": [1, 2, 3]}}, "unknown field.*hip.*waist_pitch"),
        ({"gains": {"waist_roll": ["1", 0, 0]}}, "kp.*number"),
        ({"gains": {"waist_roll": [True, 0, 0]}}, "kp"),
        ({"gains": {}}, "gains"),
        ({}, "object|field"),
        ({"gains": {"waist_roll": [1, -2, 3]}}, "ki"),
        ([1, 2], "object"),
    ]:
        c = tmp_path / "c.json"
        c.write_text(json.dumps(bad))
        with pytest.raises(MartaInputError, match=msg):
            load_gains_file(c)
    with pytest.raises(MartaInputError, match="not found"):
        load_gains_file(tmp_path / "missing.json")


def test_thesis_perturbations_differ_by_trial():
    e = get_experiment("EXP-05")
    a = run_trial(e, G, 1, 1.0)
    b = run_trial(e, G, 2, 1.0)
    assert a.perturbation != b.perturbation
    assert np.isfinite(a.dx_m)
