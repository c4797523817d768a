import csv
import io
import json

import numpy as np
import pytest

from conftest import run_cli
from marta.cli import main
from marta.control.tfs import genome_from_dict, thesis_angles


def test_info_json_facts(capsys):
    assert main(["info", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["dof"] == 25 and len(info["joints"]) == 25
    assert info["joints"][:3] == ["waist_yaw", "waist_roll", "waist_pitch"]
    assert abs(info["mass_kg"] - 8.0) <= 0.1
    assert abs(info["height_m"] - 0.956) <= 0.01
    assert info["foot"]["length_m"] <= 0.16 and info["foot"]["width_m"] <= 0.09
    mx = info["actuators"]["left_knee_pitch"]
    assert mx["servo"] == "MX-64T" and mx["max_torque_nm"] == 7.3
    assert mx["max_speed_rad_s"] == pytest.approx(8.17, abs=0.01)
    ax = info["actuators"]["head_pitch"]
    assert ax["servo"] == "AX-12" and ax["max_torque_nm"] == 1.5
    assert ax["max_speed_rad_s"] == pytest.approx(6.18, abs=0.01)
    assert info["sensors"]["imu"] == ["chest", "pelvis", "left_foot", "right_foot"]
    assert info["sensors"]["foot_force"] == {"left": 7, "right": 7}
    assert info["sim_dt_s"] == 0.002 and info["ctrl_dt_s"] == 0.01


def test_bogus_flag_exits_2_one_line():
    r = run_cli("info", "--bogus")
    assert r.returncode == 2
    assert r.stderr.strip().startswith("error:") and len(r.stderr.strip().splitlines()) == 1
    assert "Traceback" not in r.stderr


def test_stand_deterministic_and_upright():
    a = run_cli("stand", "--seconds", "10", "--seed", "3", "--json", check=True)
    b = run_cli("stand", "--seconds", "10", "--seed", "3", "--json", check=True)
    assert a.stdout == b.stdout
    out = json.loads(a.stdout)
    assert out["fell"] is False and out["max_trunk_tilt_deg"] < 5.0
    assert set(out) >= {"fell", "seconds", "max_trunk_tilt_deg", "drift_m"}


@pytest.mark.parametrize(
    "args",
    [
        ["stand", "--seconds", "-1"],
        ["stand", "--waist", "wobbly"],
        ["stand", "--push-n", "10", "--push-at", "20", "--seconds", "5"],
        ["walk", "--genome", "/nonexistent.json"],
        ["train", "--experiment", "EXP-99", "--out", "/tmp/never"],
        ["frobnicate"],
    ],
)
def test_bad_arguments_exit_2(args, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and len(err.splitlines()) == 1


def test_genome_out_of_bounds_names_gene(tmp_path, capsys):
    g = {
        "T": 5.0,
        "D_plus": 0.1,
        "A_plvP": 0.2,
        "O_plvP": 0.0,
        "A_plvR": 0.05,
        "t2_plvR": 0.0,
        "C_knP": 0.3,
        "O_knP": -0.3,
        "t2_knP": 0.0,
    }
    p = tmp_path / "g.json"
    p.write_text(json.dumps(g))
    for cmd in (["trajectory", "--genome", str(p)], ["walk", "--genome", str(p), "--json"]):
        assert main(cmd) == 2
        err = capsys.readouterr().err
        assert "T" in err and "0.1" in err and "2" in err


def test_trajectory_csv_matches_equations(genome_file, capsys):
    assert main(["trajectory", "--genome", str(genome_file), "--seconds", "6", "--csv"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert list(rows[0]) == [
        "t",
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
    ]
    assert len(rows) == 600
    t = np.array([float(r["t"]) for r in rows])
    ref = thesis_angles(t, genome_from_dict(json.loads(genome_file.read_text())))
    for k, v in ref.items():
        assert np.allclose([float(r[k]) for r in rows], v, atol=1e-6), k
    assert sorted(set(float(r["d_f"]) for r in rows)) == [0.0, 0.25, 0.5, 0.75, 1.0]


def test_experiments_json(capsys):
    assert main(["experiments", "--json"]) == 0
    names = set(json.loads(capsys.readouterr().out)["experiments"])
    assert {
        "EXP-01",
        "EXP-02",
        "EXP-03",
        "EXP-04",
        "EXP-05",
        "ANK-01",
        "ANK-02",
        "ANK-03",
        "FINAL",
    } <= names


def test_view_without_display_is_clear(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view"]) == 2
    assert "display" in capsys.readouterr().err


def test_shipped_gait_walks_randomised_trials(capsys):
    """`marta walk` with no genome: the shipped gait, its experiment and perturbations."""
    assert main(["walk", "--trials", "2", "--seconds", "12", "--seed", "2027", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["experiment"] == "ROBUST"
    for t in out["trials"]:
        assert not t["fell"] and t["dx_m"] > 2.0, t
        assert t["perturbation"]["joint_noise_rad"] >= 0.02
