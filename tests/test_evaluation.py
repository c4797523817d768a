from pathlib import Path

import numpy as np
import pytest

from marta.control.tfs import LOWER, UPPER
from marta.errors import MartaInputError
from marta.evaluation import (
    BACKENDS,
    EvalResult,
    EvalSpec,
    FaultPlan,
    ProcessEvaluator,
    SerialEvaluator,
    fill_failures,
    make_evaluator,
)
from marta.evaluation.process import task_parts
from marta.experiments import get_experiment


@pytest.fixture(scope="module")
def spec():
    return EvalSpec.make(get_experiment("EXP-05"), "FF4", trials=2, seconds=1.0, run_seed=7)


@pytest.fixture(scope="module")
def genomes():
    rng = np.random.default_rng(0)
    return rng.uniform(LOWER, UPPER, (5, 9))


def _fits(results):
    return [(r.genome_id, r.fitness, r.status, [t["seed"] for t in r.trials]) for r in results]


def test_serial_equals_process_pool(spec, genomes):
    ids = list(range(10, 15))
    a = SerialEvaluator(spec).evaluate(ids, genomes)
    with ProcessEvaluator(spec, workers=2) as ev:
        b = ev.evaluate(ids, genomes)
    assert _fits(a) == _fits(b)
    assert all(len(r.trials) == 2 for r in a)
    assert a[0].fitness == pytest.approx(np.mean([t["fitness"]["FF4"] for t in a[0].trials]))


@pytest.mark.slow
def test_worker_crash_costs_one_evaluation(spec, genomes):
    ids = list(range(10, 15))
    with ProcessEvaluator(spec, workers=2, faults=FaultPlan(crash=frozenset({11}))) as ev:
        res = ev.evaluate(ids, genomes)
        assert res[1].status == "crashed" and res[1].attempts == 2
        others = [r for r in res if r.genome_id != 11]
        assert all(r.status == "ok" for r in others)
        assert res[1].fitness == min(r.fitness for r in others)
        # the pool was rebuilt and keeps working
        again = ev.evaluate([20], genomes[:1])
        assert again[0].status == "ok"


@pytest.mark.slow
def test_crash_once_is_retried_to_the_same_result(spec, genomes):
    ids = list(range(10, 15))
    ref = SerialEvaluator(spec).evaluate(ids, genomes)
    with ProcessEvaluator(spec, workers=2, faults=FaultPlan(crash_once=frozenset({12}))) as ev:
        res = ev.evaluate(ids, genomes)
    assert _fits(res) == _fits(ref)
    assert res[2].attempts == 2


def test_task_parts_cover_the_trials_in_near_equal_parts():
    assert task_parts(18) == [(0, 9), (9, 18)]
    assert task_parts(36) == [(0, 9), (9, 18), (18, 27), (27, 36)]
    assert task_parts(4) == [(0, 4)] and task_parts(9) == [(0, 9)]
    for n in range(1, 40):
        parts = task_parts(n, 4)
        assert parts[0][0] == 0 and parts[-1][1] == n
        assert all(a[1] == b[0] for a, b in zip(parts, parts[1:], strict=False))
        sizes = [hi - lo for lo, hi in parts]
        assert max(sizes) <= 4 and max(sizes) - min(sizes) <= 1


@pytest.mark.parametrize("arm", ["EXP-05", "ROBUST-O"])  # ROBUST-O: a condition per trial
def test_genomes_walked_in_parts_equal_whole_genomes(genomes, arm):
    spec5 = EvalSpec.make(get_experiment(arm), "FF5", trials=5, seconds=0.6, run_seed=7)
    ids = list(range(30, 35))
    ref = SerialEvaluator(spec5).evaluate(ids, genomes)
    seen = []
    with ProcessEvaluator(spec5, workers=2, progress=seen.append, trials_per_task=2) as ev:
        assert ev.parts == [(0, 2), (2, 3), (3, 5)]
        res = ev.evaluate(ids, genomes)
    assert [(r.genome_id, r.fitness, r.status, r.attempts, r.trials) for r in res] == [
        (r.genome_id, r.fitness, r.status, r.attempts, r.trials) for r in ref
    ]
    assert seen == [1] * len(ids)


@pytest.mark.slow
def test_a_crash_in_a_part_is_retried_to_the_same_result(genomes):
    spec5 = EvalSpec.make(get_experiment("EXP-05"), "FF4", trials=4, seconds=0.6, run_seed=7)
    ids = list(range(10, 15))
    ref = SerialEvaluator(spec5).evaluate(ids, genomes)
    plan = FaultPlan(crash_once=frozenset({12}))
    with ProcessEvaluator(spec5, workers=2, faults=plan, trials_per_task=2) as ev:
        res = ev.evaluate(ids, genomes)
    assert _fits(res) == _fits(ref)
    assert res[2].attempts == 2 and res[2].trials == ref[2].trials


def test_a_diverged_part_gives_the_genome_evaluate_with_retry_gives(genomes, monkeypatch):
    """Trial 2 of genome 12 diverges: the genome is evaluated again whole, as serially."""
    from concurrent.futures import ThreadPoolExecutor

    from marta.evaluation import base, process

    real = base.genome_trial

    def diverging(spec, genome_id, genes, experiment, i):
        r = real(spec, genome_id, genes, experiment, i)
        if genome_id == 12 and i == 2:
            r.status, r.error = "diverged", "MuJoCo warning (test)"
        return r

    monkeypatch.setattr(base, "genome_trial", diverging)  # what `genome_trials` calls
    # A thread, so the patched trial is what the "worker" runs (one: threads would share
    # the process's simulators).
    monkeypatch.setattr(
        process.ProcessEvaluator, "_new_pool", lambda self, n: ThreadPoolExecutor(n)
    )
    spec5 = EvalSpec.make(get_experiment("EXP-05"), "FF4", trials=5, seconds=0.4, run_seed=7)
    ids = list(range(10, 15))
    ref = SerialEvaluator(spec5).evaluate(ids, genomes)
    with ProcessEvaluator(spec5, workers=1, trials_per_task=2) as ev:
        res = ev.evaluate(ids, genomes)
    assert ref[2].status == "diverged" and ref[2].attempts == 2 and len(ref[2].trials) == 3
    assert [(r.genome_id, r.fitness, r.status, r.error, r.attempts, r.trials) for r in res] == [
        (r.genome_id, r.fitness, r.status, r.error, r.attempts, r.trials) for r in ref
    ]


def test_bad_trials_per_task(spec):
    with pytest.raises(MartaInputError, match="trials_per_task"):
        ProcessEvaluator(spec, workers=1, trials_per_task=0)


def test_fill_failures_uses_batch_worst():
    rs = [EvalResult(0, 3.0), EvalResult(1, float("nan"), status="diverged"), EvalResult(2, -1.0)]
    assert [r.fitness for r in fill_failures(rs)] == [3.0, -1.0, -1.0]


def test_bad_backend(spec):
    with pytest.raises(MartaInputError, match="backend"):
        make_evaluator(spec, "dask")
    with pytest.raises(MartaInputError, match="workers"):
        ProcessEvaluator(spec, workers=0)
    with pytest.raises(MartaInputError, match="FF9"):
        EvalSpec.make(get_experiment("EXP-05"), "FF9", 1, 1.0, 0)


def test_stratified_experiment_spreads_each_genomes_trials():
    spec = EvalSpec.make(get_experiment("ROBUST-S"), "FF5", trials=4, seconds=0.05, run_seed=3)
    g = np.tile(np.array([0.8, 0.0, 0.0, 0.12, 0.0, 0.0, 0.0, -0.25, 0.0]), (2, 1))
    res = SerialEvaluator(spec).evaluate([5, 6], g)
    for r in res:
        f = sorted(t["perturbation"]["friction_scale"] for t in r.trials)
        strata = [int((x - 0.7) / 0.6 * 4) for x in f]
        assert strata == [0, 1, 2, 3]
    assert res[0].trials[0]["perturbation"] != res[1].trials[0]["perturbation"]


def test_backends_register_themselves(spec):
    assert set(BACKENDS) == {"serial", "process", "ray"}
    with pytest.raises(MartaInputError, match="ray-address"):
        make_evaluator(spec, "process", ray_address="10.0.0.1:6379")


@pytest.mark.slow
def test_workers_die_with_their_parent(tmp_path):
    """A parent killed with SIGKILL takes its pool workers with it (PR_SET_PDEATHSIG)."""
    import signal
    import subprocess
    import sys
    import time

    code = (
        "import sys, time\n"
        "from marta.evaluation import EvalSpec, ProcessEvaluator\n"
        "from marta.experiments import get_experiment\n"
        "spec = EvalSpec.make(get_experiment('EXP-05'), 'FF4', 1, 0.05, 1)\n"
        "ev = ProcessEvaluator(spec, 2)\n"
        "ev.evaluate([0, 1], [[0.8, 0, 0, 0.12, 0, 0, 0, -0.25, 0]] * 2)\n"
        "print(*ev.worker_pids(), flush=True)\n"
        "time.sleep(60)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    pids = [int(x) for x in p.stdout.readline().split()]
    assert len(pids) == 2
    p.send_signal(signal.SIGKILL)
    p.wait()
    deadline = time.monotonic() + 5.0
    alive = pids
    while alive and time.monotonic() < deadline:
        time.sleep(0.1)
        alive = [pid for pid in alive if _alive(pid)]
    assert alive == []


def _alive(pid: int) -> bool:

    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_conditioned_trials_equal_walk_under_the_same_condition():
    """ROBUST-D's trial i walks its condition i; marta.walk under it gives the same figures."""
    from dataclasses import replace

    import marta
    from marta import scenes

    exp = get_experiment("ROBUST-D")
    g = marta.load_gait("balance")
    spec = EvalSpec.make(exp, "FF5", trials=7, seconds=9.0, run_seed=3)
    r = SerialEvaluator(spec).evaluate([0], g.genome[None, :])[0]
    plain = g.with_experiment(replace(exp, conditions=()))
    for i in (1, 5, 6):  # slope up, bumps, push +x
        c = exp.condition(i)
        kw = {}
        if c.scene is not None:
            kw["scene"] = scenes.write_scene(c.scene_text(), Path(f"/tmp/marta-test-c{i}.xml"))
        if c.push is not None:
            p = dict(c.push)
            kw["push"] = marta.Push(p["force_n"], p["direction"], p["at_s"], p["duration_s"])
        w = marta.walk(plain, trials=i + 1, seconds=9.0, seed=3, say=None, **kw)
        got, want = r.trials[i], w.trials[i]
        assert (got["dx_m"], got["time_s"], got["fell"]) == (want["dx_m"], want["time_s"],
                                                            want["fell"])  # fmt: skip


def test_conditions_round_trip_and_keep_old_hashes():
    from marta.experiments import TrialCondition, experiment_from_dict

    exp = get_experiment("ROBUST-D")
    assert experiment_from_dict(exp.to_dict()) == exp
    assert "conditions" not in get_experiment("ROBUST").to_dict()
    with pytest.raises(MartaInputError, match="kind"):
        TrialCondition.make({"kind": "lava"})
    with pytest.raises(MartaInputError, match="latency"):
        TrialCondition.make(latency_ms=-1)
