import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from marta.atomic import atomic_write_json
from marta.cli import main
from marta.rundir import HISTORY_COLUMNS

ARGS = [
    "--experiment",
    "EXP-05",
    "--population",
    "10",
    "--generations",
    "4",
    "--trials",
    "2",
    "--seconds",
    "4",
    "--seed",
    "7",
    "--quiet",
]


def _history(d: Path, drop_wall: bool = True) -> list[dict]:
    with open(d / "history.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    if drop_wall:
        for r in rows:
            r.pop("wall_seconds")
    return rows


def _tiny_train(out: Path, *args: str) -> int:
    """One serial generation of 4 genomes, 1 trial x 1 s."""
    return main(
        [
            "train",
            *args,
            "--population",
            "4",
            "--generations",
            "1",
            "--trials",
            "1",
            "--seconds",
            "1",
            "--backend",
            "serial",
            "--quiet",
            "--out",
            str(out),
        ]
    )


def _train(out: Path, *extra: str) -> int:
    return main(["train", *ARGS, "--out", str(out), *extra])


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ref") / "run"
    assert _train(out, "--workers", "1", "--backend", "serial") == 0
    return out


@pytest.mark.slow
def test_run_directory_files(reference):
    for f in (
        "config.json",
        "history.csv",
        "evaluations.csv",
        "best.json",
        "checkpoint.json",
        "status.json",
    ):
        assert (reference / f).is_file(), f
    cfg = json.loads((reference / "config.json").read_text())
    assert cfg["seed"] == 7 and cfg["versions"]["mujoco"] == "4.0.1"
    assert cfg["experiment"]["name"] == "EXP-05"
    with open(reference / "history.csv") as f:
        assert next(csv.reader(f)) == list(HISTORY_COLUMNS)
    status = json.loads((reference / "status.json").read_text())
    assert status["state"] == "complete" and status["generation"] == 4
    assert isinstance(status["pid"], int)
    best = json.loads((reference / "best.json").read_text())
    assert set(best["genome"]) == {
        "T",
        "D_plus",
        "A_plvP",
        "O_plvP",
        "A_plvR",
        "t2_plvR",
        "C_knP",
        "O_knP",
        "t2_knP",
    }
    with open(reference / "evaluations.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 10 + 4 * 8
    assert [int(r["genome_id"]) for r in rows] == list(range(42))


def test_ga_best_never_decreases(reference):
    best = [float(r["best"]) for r in _history(reference)]
    assert all(b2 >= b1 for b1, b2 in zip(best, best[1:], strict=False))


@pytest.mark.slow
def test_workers_1_and_2_identical(reference, tmp_path):
    out = tmp_path / "w2"
    assert _train(out, "--workers", "2") == 0
    assert _history(out) == _history(reference)
    assert (out / "best.json").read_text() == (reference / "best.json").read_text()


def test_existing_out_refused_unless_force(reference, capsys):
    assert _train(reference) == 2
    assert "exists" in capsys.readouterr().err


@pytest.mark.slow
def test_cma_writes_the_same_files(tmp_path):
    out = tmp_path / "cma"
    assert (
        main(["train", *ARGS, "--optimizer", "cma", "--backend", "serial", "--out", str(out)]) == 0
    )
    for f in (
        "config.json",
        "history.csv",
        "evaluations.csv",
        "best.json",
        "checkpoint.json",
        "status.json",
    ):
        assert (out / f).is_file()
    assert len(_history(out)) == 4


@pytest.mark.slow
def test_kill_9_then_resume_equals_uninterrupted(reference, tmp_path):
    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "marta.cli",
        "train",
        *ARGS,
        "--backend",
        "serial",
        "--out",
        str(out),
    ]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.time()
    while not (out / "checkpoint.json").exists():
        assert p.poll() is None, "run finished before its first checkpoint was seen"
        assert time.time() - t0 < 120
        time.sleep(0.005)
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    status = json.loads((out / "status.json").read_text())
    assert status["state"] == "running"
    assert main(["resume", str(out), "--quiet"]) == 0
    assert _history(out) == _history(reference)
    assert (out / "best.json").read_text() == (reference / "best.json").read_text()
    assert (out / "evaluations.csv").read_text() == (reference / "evaluations.csv").read_text()


def test_resume_extends_generations(reference, tmp_path):
    import shutil

    out = tmp_path / "more"
    shutil.copytree(reference, out)
    assert main(["resume", str(out), "--generations", "5", "--quiet"]) == 0
    assert len(_history(out)) == 6


def test_corrupted_checkpoint_is_refused_and_kept(reference, tmp_path, capsys):
    import shutil

    out = tmp_path / "corrupt"
    shutil.copytree(reference, out)
    (out / "checkpoint.json").write_text("{ not json")
    assert main(["resume", str(out)]) == 2
    assert "corrupted" in capsys.readouterr().err
    assert (out / "checkpoint.json").read_text() == "{ not json"


def test_foreign_checkpoint_is_refused(reference, tmp_path, capsys):
    import shutil

    out = tmp_path / "foreign"
    shutil.copytree(reference, out)
    ck = json.loads((out / "checkpoint.json").read_text())
    ck["config_hash"] = "0" * 16
    atomic_write_json(out / "checkpoint.json", ck)
    before = (out / "checkpoint.json").read_text()
    assert main(["resume", str(out)]) == 2
    assert "different run" in capsys.readouterr().err
    assert (out / "checkpoint.json").read_text() == before


def test_resume_of_non_run_dir(tmp_path, capsys):
    assert main(["resume", str(tmp_path)]) == 2
    assert "not a run directory" in capsys.readouterr().err


@pytest.mark.parametrize(
    "name",
    [
        "EXP-01",
        "EXP-02",
        "EXP-03",
        "EXP-04",
        "EXP-05",
        "ANK-01",
        "ANK-02",
        "ANK-03",
        "FINAL",
        "ROBUST",
    ],
)
def test_every_experiment_trains_one_tiny_generation(name, tmp_path):
    out = tmp_path / name
    assert _tiny_train(out, "--experiment", name) == 0
    assert len(_history(out)) == 2


@pytest.mark.parametrize("ff", ["FF1", "FF2", "FF3", "FF4", "FF5"])
def test_fitness_option(ff, tmp_path):
    out = tmp_path / ff
    assert _tiny_train(out, "--experiment", "EXP-05", "--fitness", ff) == 0
    assert json.loads((out / "best.json").read_text())["fitness_name"] == ff


@pytest.mark.parametrize(
    "bad", [["--population", "1"], ["--fitness", "FF9"], ["--optimizer", "pso"], ["--seconds", "0"]]
)
def test_bad_train_arguments(bad, tmp_path, capsys):
    args = ["train", "--experiment", "EXP-05", "--out", str(tmp_path / "x"), *bad]
    assert main(args) == 2
    assert not (tmp_path / "x").exists()
    assert capsys.readouterr().err.startswith("error:")
