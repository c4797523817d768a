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


@pytest.mark.slow
def test_a_pool_walking_genomes_in_parts_writes_the_serial_files(tmp_path):
    """10 trials per genome: the process pool walks each genome in 2 parts."""
    args = ["--experiment", "EXP-05", "--population", "4", "--generations", "1",
            "--trials", "10", "--seconds", "0.5", "--seed", "3", "--quiet"]  # fmt: skip
    a, b = tmp_path / "serial", tmp_path / "pool"
    assert main(["train", *args, "--backend", "serial", "--out", str(a)]) == 0
    assert main(["train", *args, "--workers", "2", "--out", str(b)]) == 0
    for name in ("evaluations.csv", "best.json"):
        assert (a / name).read_text() == (b / name).read_text()
    assert _history(a) == _history(b)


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


# ------------------------------------------------- nothing lost, nothing overwritten
def _tiny_args(out: Path, *extra: str) -> list[str]:
    return ["train", "--experiment", "EXP-05", "--population", "4", "--generations", "1",
            "--trials", "1", "--seconds", "0.5", "--backend", "serial", "--quiet",
            "--out", str(out), *extra]  # fmt: skip


def test_force_refuses_a_directory_that_is_not_a_run(tmp_path, capsys):
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "thesis.pdf").write_text("precious")
    assert main(_tiny_args(docs, "--force")) == 2
    assert "not a marta run" in capsys.readouterr().err
    assert (docs / "thesis.pdf").read_text() == "precious"
    # a real run with a foreign file in it is refused too
    run = tmp_path / "run"
    assert main(_tiny_args(run)) == 0
    (run / "notes.txt").write_text("mine")
    assert main(_tiny_args(run, "--force")) == 2
    assert (run / "notes.txt").read_text() == "mine"
    (run / "notes.txt").unlink()
    assert main(_tiny_args(run, "--force")) == 0  # a plain run is replaced


@pytest.mark.parametrize("target", [".", "..", "~", "/"])
def test_force_never_deletes_cwd_parents_home_or_root(tmp_path, monkeypatch, target, capsys):
    work = tmp_path / "w"
    work.mkdir()
    (work / "keep.txt").write_text("x")
    monkeypatch.chdir(work)
    out = str(Path(target).expanduser())
    assert main(_tiny_args(Path(out), "--force")) == 2
    assert (work / "keep.txt").exists()
    assert capsys.readouterr().err.startswith("error:")


STANDING = {"T": 0.8, "D_plus": 0.0, "A_plvP": 0.0, "O_plvP": 0.12, "A_plvR": 0.0,
            "t2_plvR": 0.0, "C_knP": 0.0, "O_knP": -0.25, "t2_knP": 0.0}  # fmt: skip


def _long_train_args(tmp_path: Path, out: Path, seconds: str = "4") -> list[str]:
    """A training whose genomes stand for the whole trial, so it lasts several seconds."""
    g = tmp_path / "standing.json"
    g.write_text(json.dumps(STANDING))
    return ["train", "--experiment", "EXP-05", "--optimizer", "cma", "--init-genome", str(g),
            "--sigma0", "0.0001", "--population", "4", "--generations", "30", "--trials", "1",
            "--seconds", seconds, "--backend", "serial", "--quiet", "--out", str(out)]  # fmt: skip


@pytest.mark.slow
def test_second_writer_is_refused_while_the_first_trains(tmp_path):
    out = tmp_path / "held"
    args = _long_train_args(tmp_path, out)
    first = subprocess.Popen([sys.executable, "-m", "marta.cli", *args],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    deadline = time.monotonic() + 60
    while not (out / "status.json").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    second = subprocess.run([sys.executable, "-m", "marta.cli", *args, "--force"],
                            capture_output=True, text=True)  # fmt: skip
    resume = subprocess.run([sys.executable, "-m", "marta.cli", "resume", str(out),
                             "--quiet"], capture_output=True, text=True)  # fmt: skip
    assert first.poll() is None, "the first training ended too soon for this test"
    assert first.wait(timeout=300) == 0
    for r in (second, resume):
        assert r.returncode == 2, r.stderr
        assert f"pid {first.pid}" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    status = json.loads((out / "status.json").read_text())
    assert status["state"] == "complete" and status["pid"] == first.pid
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["seed"] == 100 and cfg["generations"] == 30
    assert len((out / "history.csv").read_text().splitlines()) == 31


@pytest.mark.slow
def test_resume_never_dials_what_config_json_says(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(_tiny_args(out)) == 0
    cfg = json.loads((out / "config.json").read_text())
    cfg.update(backend="ray", ray_address="10.255.255.1:6379", workers=64)
    atomic_write_json(out / "config.json", cfg)
    t0 = time.monotonic()
    assert main(["resume", str(out), "--generations", "2", "--backend", "serial", "--quiet",
                 "--json"]) == 0  # fmt: skip
    assert time.monotonic() - t0 < 60
    assert "ray" not in capsys.readouterr().err.lower()


@pytest.mark.slow
def test_kill_9_of_a_two_worker_training_leaves_no_process(tmp_path):
    out = tmp_path / "k"
    args = [
        "train",
        "--experiment",
        "EXP-05",
        "--population",
        "8",
        "--generations",
        "50",
        "--trials",
        "1",
        "--seconds",
        "5",
        "--workers",
        "2",
        "--quiet",
        "--out",
        str(out),
    ]
    p = subprocess.Popen([sys.executable, "-m", "marta.cli", *args],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    children: list[int] = []
    deadline = time.monotonic() + 60
    while len(children) < 2 and time.monotonic() < deadline:
        time.sleep(0.2)
        children = _descendants(p.pid)
    assert children, "the training never started its workers"
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and [c for c in children if _running(c)]:
        time.sleep(0.1)
    assert [c for c in children if _running(c)] == []


def _descendants(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            if ppid == pid:
                out.append(int(d.name))
    return out + [g for c in out for g in _descendants(c)]


def _running(pid: int) -> bool:
    try:
        return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


@pytest.mark.parametrize(
    "field, value",
    [
        ("history_rows", -1),
        ("best", None),
        ("next_genome_id", -5),
        ("evaluation_rows", "7"),
        ("sim_seconds", "fast"),
    ],
)
def test_hand_edited_checkpoint_is_refused(tmp_path, field, value, capsys):
    out = tmp_path / "c"
    assert main(_tiny_args(out)) == 0
    ck = json.loads((out / "checkpoint.json").read_text())
    ck[field] = value
    atomic_write_json(out / "checkpoint.json", ck)
    before = {f.name: f.read_bytes() for f in out.iterdir() if f.is_file()}
    capsys.readouterr()
    assert main(["resume", str(out), "--generations", "2", "--backend", "serial", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert field in err and len(err.strip().splitlines()) == 1
    after = {f.name: f.read_bytes() for f in out.iterdir() if f.is_file()}
    assert before == after


def test_resume_cannot_shrink_a_run(tmp_path, capsys):
    out = tmp_path / "s"
    args = _tiny_args(out)
    args[args.index("--generations") + 1] = "3"
    assert main(args) == 0
    assert main(["resume", str(out), "--generations", "1", "--quiet"]) == 2
    assert "fewer" in capsys.readouterr().err
    assert json.loads((out / "config.json").read_text())["generations"] == 3


def test_interrupted_status_and_stale_running(tmp_path):
    from marta.rundir import RunDir

    out = tmp_path / "st"
    assert main(_tiny_args(out)) == 0
    status = json.loads((out / "status.json").read_text())
    atomic_write_json(out / "status.json", {**status, "state": "running", "pid": 2**22 + 12345})
    assert RunDir.read(out).state == "stopped"


@pytest.mark.slow
def test_sigterm_is_like_ctrl_c(tmp_path):
    out = tmp_path / "term"
    args = _long_train_args(tmp_path, out, seconds="3")
    p = subprocess.Popen([sys.executable, "-m", "marta.cli", *args],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    deadline = time.monotonic() + 60
    while not (out / "checkpoint.json").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130
    assert f"resume with `marta resume {out}`" in err
    assert json.loads((out / "status.json").read_text())["state"] == "interrupted"
    assert main(["resume", str(out), "--backend", "serial", "--quiet"]) == 0
    assert json.loads((out / "status.json").read_text())["state"] == "complete"


def test_garbage_rows_in_history_are_refused(tmp_path, capsys):
    out = tmp_path / "g"
    assert main(_tiny_args(out)) == 0
    lines = (out / "history.csv").read_text().splitlines()
    cells = lines[1].split(",")
    cells[4] = "lots"
    (out / "history.csv").write_text("\n".join([lines[0], ",".join(cells), *lines[2:]]) + "\n")
    capsys.readouterr()
    assert main(["resume", str(out), "--generations", "2", "--backend", "serial", "--quiet"]) == 2
    assert "not a number" in capsys.readouterr().err
