"""The Python API: the README's and docs/api.md's examples run, and gaits replay exactly."""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import marta
from marta.cli import main
from marta.experiments import get_experiment

ROOT = Path(__file__).resolve().parents[1]


def _python_blocks(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(), flags=re.S)


@pytest.mark.slow
@pytest.mark.parametrize("doc", ["README.md", "docs/api.md"])
def test_documented_examples_run(doc, tmp_path, monkeypatch):
    blocks = _python_blocks(ROOT / doc)
    assert blocks, f"{doc} has no python examples"
    monkeypatch.chdir(tmp_path)
    env: dict = {}
    for code in blocks:
        exec(compile(code, doc, "exec"), env)  # noqa: S102 - our own documentation


def test_one_liner_of_the_issue():
    code = (
        "import marta; g = marta.load_gait(); r = marta.walk(g, trials=1, seconds=2, seed=1); "
        "print(r)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "WalkResult" in out.stdout


def test_walk_matches_the_cli(capsys):
    res = marta.walk(trials=2, seconds=3, seed=5, say=None)
    assert main(["walk", "--trials", "2", "--seconds", "3", "--seed", "5", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == json.loads(json.dumps(res.to_dict()))


def test_walk_indices_are_those_trials_of_the_whole_set():
    # Its seed and its stratum (which depends on the set's size) are the whole set's.
    whole = marta.walk(trials=4, seconds=0.5, seed=5, say=None)
    part = marta.walk(trials=4, seconds=0.5, seed=5, indices=[3, 1], say=None)
    assert part.trials == [whole.trials[3], whole.trials[1]]
    assert part.trials != marta.walk(trials=2, seconds=0.5, seed=5, say=None).trials
    for bad in ([], [4], [-1], [1, 1], [True]):
        with pytest.raises(marta.MartaInputError, match=r"indices = .* in \[0, 3\]"):
            marta.walk(trials=4, seconds=0.5, indices=bad, say=None)


def test_walk_keeps_every_trials_log_when_asked():
    every = marta.walk(trials=2, seconds=0.5, seed=5, log="all", say=None)
    first = marta.walk(trials=2, seconds=0.5, seed=5, log=True, say=None)
    assert every.logs is not None and len(every.logs) == 2 and first.logs is None
    assert every.log is every.logs[0]
    np.testing.assert_array_equal(every.logs[0]["qpos"], first.log["qpos"])
    assert not np.array_equal(every.logs[1]["qpos"], every.logs[0]["qpos"])  # trial 2's own
    assert every.logs[1]["t"][-1] == pytest.approx(every.trials[1]["time_s"])
    with pytest.raises(marta.MartaInputError, match="log = 'some'; allowed"):
        marta.walk(trials=1, seconds=0.5, log="some", say=None)  # type: ignore[arg-type]


GAINS = {"gains": {"waist_pitch": [1.7, 0.3, 0.02], "waist_roll": [0.4, 0.01, 0.03]}}


@pytest.fixture(scope="module")
def gains_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("gains")
    g = d / "gains.json"
    g.write_text(json.dumps(GAINS))
    out = d / "run"
    args = ["train", "--experiment", "EXP-05", "--population", "4", "--generations", "1",
            "--trials", "2", "--seconds", "2", "--seed", "11", "--backend", "serial",
            "--gains", str(g), "--quiet", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    return out


def test_gains_are_in_the_gait_file(gains_run):
    g = marta.load_gait(gains_run / "best.json")
    assert g.migrated == ""
    assert g.experiment.controller.waist.gain("waist_pitch") == (1.7, 0.3, 0.02)


def test_walk_replays_a_run_bit_for_bit(gains_run, capsys):
    best = json.loads((gains_run / "best.json").read_text())
    assert main(["walk", "--genome", str(gains_run / "best.json"), "--replay", "--json"]) == 0
    walked = json.loads(capsys.readouterr().out)
    keys = ("seed", "dx_m", "dy_m", "time_s", "fell", "fitness")
    assert [{k: t[k] for k in keys} for t in walked["trials"]] == [
        {k: t[k] for k in keys} for t in best["trials"]
    ]
    assert "overrides" not in walked


def test_report_replays_the_same_trial(gains_run):
    from marta.reporting.build import replay_best

    log = replay_best(gains_run)
    best = json.loads((gains_run / "best.json").read_text())
    ref = np.asarray(log["ref_xy"])
    assert float(ref[-1, 0] - ref[0, 0]) == pytest.approx(best["trials"][0]["dx_m"], abs=1e-3)


def test_override_is_explicit_and_reported(gains_run, capsys):
    argv = ["walk", "--genome", str(gains_run), "--experiment", "EXP-01", "--trials", "1",
            "--seconds", "1", "--json"]  # fmt: skip
    assert main(argv) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert out["experiment"] == "EXP-01" and out["overrides"]
    assert "override: experiment EXP-01" in captured.err


@pytest.mark.slow
def test_train_api_returns_a_result(tmp_path):
    run = marta.train("ROBUST", tmp_path / "r", population=4, generations=1, trials=1,
                      seconds=1, backend="serial", progress=False, say=None)  # fmt: skip
    assert run.config.fitness == "FF5"  # the experiment's fitness, not a default
    assert run.evaluations == 4 + round(0.8 * 4) and run.gait.label == "ROBUST"
    cfg = json.loads((tmp_path / "r" / "config.json").read_text())
    assert cfg["fitness"] == "FF5" and cfg["backend"] == "serial"


def test_learned_gains_end_in_the_gait_file_and_replay_to_the_training_score(tmp_path):
    run = marta.train("ROBUST-B", tmp_path / "r", optimizer="cma", population=4, generations=1,
                      trials=1, seconds=1.5, learn="kp_pitch,waist_pitch_kp",
                      init_genome="shipped", backend="serial", progress=False,
                      say=None)  # fmt: skip
    cfg = json.loads((tmp_path / "r" / "config.json").read_text())
    assert len(cfg["optimizer_options"]["x0"]) == 11  # nine genes, then the two gains
    best = json.loads((tmp_path / "r" / "best.json").read_text())
    assert set(best["learned"]) == {"kp_pitch", "waist_pitch_kp"} and len(best["genome"]) == 9
    bal = best["experiment"]["controller"]["balance"]
    assert bal["kp_pitch"] == best["learned"]["kp_pitch"]
    gait = marta.load_gait(tmp_path / "r" / "best.json")
    again = marta.walk(gait, replay=True, say=None)
    assert again.trials[0]["fitness"]["FF5"] == run.best["fitness"]
    with pytest.raises(marta.MartaInputError, match="learn: 'kp' is not learnable"):
        marta.train("ROBUST-B", tmp_path / "x", learn="kp", progress=False, say=None)

    # Going on from that gait: the gains this run learns start from the gait's values
    # (kp_pitch), not the experiment's; one it does not learn (waist_pitch_kp) is not taken.
    marta.train("ROBUST-B", tmp_path / "on", optimizer="cma", population=2, generations=1,
                trials=1, seconds=0.2, learn="kp_pitch,kd_roll", init_genome=gait,
                backend="serial", progress=False, say=None)  # fmt: skip
    on = json.loads((tmp_path / "on" / "config.json").read_text())
    default = get_experiment("ROBUST-B").controller
    assert on["optimizer_options"]["x0"] == [*best["genome"].values(), best["learned"]["kp_pitch"],
                                             default.balance.kd_roll]  # fmt: skip
    on_ctrl = on["experiment"]["controller"]
    assert on_ctrl["balance"]["kp_pitch"] == best["learned"]["kp_pitch"]
    assert on_ctrl["waist"]["gains"]["waist_pitch"][0] == default.waist.gain("waist_pitch")[0]
