import json
from dataclasses import replace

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


# ------------------------------------------------------------------ genome extension
def test_parse_learn_expands_groups_and_names_bad_input():
    from marta.experiments import LEARNABLE, parse_learn

    assert parse_learn("balance,waist_pitch_kp") == parse_learn("all")
    assert set(parse_learn("all,floor,swing,terrain,heading")) == set(LEARNABLE)
    assert parse_learn("heading") == ("heading_yaw",)
    assert parse_learn("terrain") == ("terrain_pitch", "terrain_roll")
    assert parse_learn("floor") == ("floor_pitch", "floor_roll")
    assert parse_learn(["kd_roll"]) == ("kd_roll",)
    assert parse_learn(None) == ()
    with pytest.raises(MartaInputError, match="'kq_pitch' is not learnable; allowed: balance"):
        parse_learn("kq_pitch")
    with pytest.raises(MartaInputError, match="named twice"):
        parse_learn("balance,kp_pitch")


def test_search_vector_splits_into_genome_and_gains_and_back():
    from marta.control.tfs import LOWER, UPPER
    from marta.experiments import LEARNABLE

    exp = replace(get_experiment("ROBUST-B"), learn=("kp_roll", "waist_pitch_kp"))
    genome = (LOWER + UPPER) / 2
    x = exp.extend(genome)
    assert x.shape == (11,)
    assert x[9] == exp.controller.balance.kp_roll
    assert x[10] == exp.controller.waist.gain("waist_pitch")[0]
    g, e = exp.split(x)
    assert np.array_equal(g, genome) and e.to_dict() == exp.to_dict()  # same values
    x2 = x.copy()
    x2[9], x2[10] = 0.25, 2.5
    g2, e2 = exp.split(x2)
    assert e2.controller.balance.kp_roll == 0.25
    _, ki, kd = exp.controller.waist.gain("waist_pitch")
    assert e2.controller.waist.gain("waist_pitch") == (2.5, ki, kd)
    assert e2.controller.balance.kp_pitch == exp.controller.balance.kp_pitch  # others kept
    lo, hi = exp.search_bounds()
    assert (lo[9], hi[9]) == LEARNABLE["kp_roll"] and np.array_equal(lo[:9], LOWER)
    with pytest.raises(ValueError, match="expected 11"):
        exp.split(genome)


def test_learn_round_trips_and_is_absent_from_old_experiments_json():
    plain = get_experiment("ROBUST-D")
    assert "learn" not in plain.to_dict()  # older config hashes stay valid
    exp = replace(plain, learn=("step_pitch",))
    assert experiment_from_dict(exp.to_dict()) == exp
    with pytest.raises(MartaInputError, match="not learnable"):
        experiment_from_dict({**exp.to_dict(), "learn": ["nope"]})


def test_toe_mode_round_trips_and_reaches_the_simulator():
    plain = get_experiment("ROBUST-B")
    assert "toe" not in plain.to_dict()
    exp = replace(plain, toe="compliant")
    assert experiment_from_dict(exp.to_dict()) == exp and exp.sim_config().toe == "compliant"
    with pytest.raises(MartaInputError, match="toe = 'x'"):
        replace(plain, toe="x")


def test_training_bump_layouts_are_varied_and_never_the_bars():
    from marta.robustness import BUMP_LAYOUT_SEED

    layouts = {
        name: [dict(c.scene)["seed"] for c in e.conditions
               if c.scene is not None and dict(c.scene)["kind"] == "bumps"]
        for name, e in EXPERIMENTS.items()
    }  # fmt: skip
    assert all(s < BUMP_LAYOUT_SEED for seeds in layouts.values() for s in seeds)
    # ROBUST-O is ROBUST-N plus three more layouts, one walked with latency.
    o, n = EXPERIMENTS["ROBUST-O"], EXPERIMENTS["ROBUST-N"]
    assert o.conditions[: len(n.conditions)] == n.conditions and o.trials == len(o.conditions)
    assert sorted(layouts["ROBUST-O"]) == [501, 502, 503, 504, 505]
    assert o.controller == n.controller
    assert [c.latency_ms for c in o.conditions[len(n.conditions) :]] == [0.0, 0.0, 20.0]


def test_robust_u_is_robust_b_on_the_flat_floor_and_three_bump_layouts():
    w, b = EXPERIMENTS["ROBUST-U"], EXPERIMENTS["ROBUST-B"]
    assert w.controller == b.controller and w.perturbation == b.perturbation
    assert w.trials == len(w.conditions) == 4 and w.conditions[0].scene is None
    bumps = [dict(c.scene) for c in w.conditions[1:]]
    assert [(s["kind"], s["height_mm"], s["seed"]) for s in bumps] == [
        ("bumps", 5.0, 501), ("bumps", 5.0, 503), ("bumps", 5.0, 504)
    ]  # fmt: skip


def test_robust_v_is_robust_o_with_downhill_twice_more():
    v, o = EXPERIMENTS["ROBUST-V"], EXPERIMENTS["ROBUST-O"]
    assert v.conditions[: len(o.conditions)] == o.conditions and v.controller == o.controller
    extra = v.conditions[len(o.conditions) :]
    assert [dict(c.scene or ()) for c in extra] == [
        {"kind": "slope", "degrees": 3.0, "direction": "down"}
    ] * 2
    assert [c.latency_ms for c in extra] == [0.0, 20.0] and v.trials == 20
    downhill = [c for c in v.conditions if dict(c.scene or ()).get("direction") == "down"]
    assert len(downhill) == 3


def test_registry_refuses_a_name_taken_twice():
    from marta.experiments import by_name

    a, b = EXPERIMENTS["ROBUST-B"], EXPERIMENTS["ROBUST-D"]
    assert by_name((a, b)) == {"ROBUST-B": a, "ROBUST-D": b}
    with pytest.raises(ValueError, match="registered twice: ROBUST-B"):
        by_name((a, b, replace(b, name="ROBUST-B")))
