import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest

from conftest import run_cli
from marta import robot
from marta.cli import main
from marta.control.tfs import genome_from_dict, thesis_angles


def test_info_json_facts(capsys):
    assert main(["info", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["dof"] == 25 and len(info["joints"]) == 25
    assert info["joints"][:3] == ["waist_yaw", "waist_roll", "waist_pitch"]
    # the model against the thesis's Table 5 facts in marta.robot
    assert abs(info["mass_kg"] - robot.MASS_KG) <= 0.1
    assert abs(info["height_m"] - robot.HEIGHT_M) <= 0.01
    assert info["foot"]["length_m"] <= robot.FOOT_MAX_LENGTH_M
    assert info["foot"]["width_m"] <= robot.FOOT_MAX_WIDTH_M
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
    assert out["experiment"] == "ROBUST-N"
    for t in out["trials"]:
        assert not t["fell"] and t["dx_m"] > 2.0, t
        assert t["perturbation"]["joint_noise_rad"] >= 0.02


# ------------------------------------------------------------------ bad input is exit 2, one line
def _bad_files(tmp: Path) -> dict[str, Path]:
    from pathlib import Path

    files = {
        "huge_int": '{"T": 1' + "0" * 5000 + "}",
        "deep": "[" * 100000 + "]" * 100000,
        "strings_gains": '{"gains": {"waist_pitch": ["1", "0", "0"]}}',
        "bool_gains": '{"gains": {"waist_pitch": [true, 0, 0]}}',
        "empty_gains": "{}",
        "empty_inner_gains": '{"gains": {}}',
    }
    out = {}
    for name, text in files.items():
        p = Path(tmp) / f"{name}.json"
        p.write_text(text)
        out[name] = p
    out["afile"] = Path(tmp) / "afile.txt"
    out["afile"].write_text("x")
    ro = Path(tmp) / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    out["ro"] = ro
    out["dangling"] = Path(tmp) / "dangling"
    out["dangling"].symlink_to(Path(tmp) / "nowhere" / "at_all")
    return out


BAD_ARGV = [
    ["walk", "--genome", "{huge_int}"],
    ["walk", "--genome", "{deep}"],
    ["trajectory", "--genome", "{deep}"],
    ["walk", "--gains", "{strings_gains}", "--trials", "1", "--seconds", "1"],
    ["walk", "--gains", "{bool_gains}", "--trials", "1", "--seconds", "1"],
    ["walk", "--gains", "{empty_gains}", "--trials", "1", "--seconds", "1"],
    ["stand", "--waist", "pid", "--gains", "{empty_inner_gains}"],
    ["stand", "--seed", "-1"],
    ["tune", "--method", "zn-step", "--seed", "-1"],
    ["walk", "--seed", "-1"],
    ["walk", "--seed", str(2**64)],
    ["walk", "--seed", str(2**70)],
    ["train", "--experiment", "EXP-05", "--seed", "-1", "--out", "{tmp}/t"],
    ["train", "--experiment", "EXP-05", "--out", "{afile}"],
    ["train", "--experiment", "EXP-05", "--out", "{ro}/sub"],
    ["train", "--experiment", "EXP-05", "--out", "{dangling}"],
    ["train", "--experiment", "EXP-05", "--out", "/proc/marta-run"],
    ["train", "--experiment", "EXP-05", "--out", "{tmp}/g", "--generations", "1000000000000"],
    ["train", "--experiment", "EXP-05", "--out", "{tmp}/w", "--workers", "4096"],
    ["train", "--experiment", "EXP-05", "--out", "{tmp}/r", "--ray-address", "1.2.3.4:1"],
    ["train", "--experiment", "EXP-05", "--out", "{tmp}/s", "--sigma0", "0.1"],
    ["tune", "--method", "zn-step", "--out", "{afile}/x.json"],
    ["tune", "--method", "zn-step", "--out", "{ro}/x.json"],
    ["tune", "--method", "zn-step", "--episodes", "5"],
    ["compare", "results/cost/ga_s1", "--out", "{afile}"],
    ["compare", "results/cost/ga_s1", "--out", "{ro}"],
    ["walk", "--trials", "1", "--seconds", "1", "--video", "{ro}/v.mp4"],
    ["walk", "--trials", "1", "--seconds", "1", "--video", "{tmp}/v.npz"],
    ["walk", "--trials", "1", "--seconds", "1", "--video", "{afile}/v.mp4"],
    ["report", "{afile}"],
    ["report", "{tmp}"],
    ["stand", "--push-at", "3"],
    ["walk", "--push-dir", "+y"],
    ["stand", "--waist", "fixed", "--gains", "{empty_inner_gains}"],
    ["bench", "--backends", "gpu"],
    ["resume", "{afile}"],
    ["view"],
]


@pytest.mark.parametrize("argv", BAD_ARGV, ids=lambda a: " ".join(a)[:60])
def test_bad_input_is_exit_2_with_one_line(argv, tmp_path, capsys, monkeypatch):
    import os

    if os.geteuid() == 0 and any("{ro}" in a for a in argv):
        pytest.skip("root writes through read-only modes")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    files = _bad_files(tmp_path)
    fmt = {k: str(v) for k, v in files.items()} | {"tmp": str(tmp_path)}
    args = [a.format(**fmt) for a in argv]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and len(err.splitlines()) == 1, err
    assert "internal failure" not in err


def test_version_and_help_show_defaults(capsys):
    from marta import __version__

    with pytest.raises(SystemExit):
        main(["--version"])
    assert __version__ in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    out = capsys.readouterr().out
    assert "(default: 100)" in out and "--ray-address" in out


def test_every_flag_has_help():
    from marta.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name, sp in sub.choices.items():
        for action in sp._actions:
            if action.dest != "help":
                assert action.help, f"marta {name} {action.option_strings} has no help"


def test_walk_records_its_conditions(tmp_path, capsys):
    scene = tmp_path / "up.xml"
    assert main(["scene", "slope", "--deg", "2", "--dir", "up", "--out", str(scene)]) == 0
    capsys.readouterr()
    argv = ["walk", "--trials", "2", "--seconds", "1", "--scene", str(scene), "--latency-ms",
            "20", "--push-n", "5", "--push-dir", "-y", "--push-at", "0.5", "--json"]  # fmt: skip
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    for c in [out["conditions"], *(t["conditions"] for t in out["trials"])]:
        assert c["scene"] == str(scene) and len(c["scene_sha256"]) == 16
        assert c["latency_ms"] == 20.0
        assert c["push"] == {"force_n": 5.0, "dir": "-y", "at_s": 0.5, "duration_s": 0.1}


@pytest.mark.parametrize(
    "argv",
    [
        ["walk", "--latency-ms", "3"],
        ["walk", "--scene", "/nonexistent.xml"],
        ["scene", "slope", "--deg", "40", "--out", "/tmp/x.xml"],
        ["scene", "bumps", "--out", "/nonexistent/dir/x.xml"],
    ],
)
def test_bad_conditions_exit_2(argv, capsys):
    assert main(argv) == 2
    assert capsys.readouterr().err.startswith("error:")


def test_train_learn_bad_name_is_one_line_exit_2(tmp_path):
    r = run_cli("train", "--experiment", "ROBUST-B", "--learn", "balance,bogus",
                "--out", str(tmp_path / "r"))  # fmt: skip
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "learn: 'bogus' is not learnable" in r.stderr.strip().splitlines()[-1]
    assert not (tmp_path / "r").exists()
    r = run_cli("train", "--recipe", "quick", "--learn", "balance", "--out", str(tmp_path / "q"))
    assert r.returncode == 2 and "drop --learn" in r.stderr
