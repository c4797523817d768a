"""The Ray backend: same results as the process pool, on a local instance and on a real
two-node cluster; dead actors are restarted and their genome re-run; a clear error without
Ray.

The two-node cluster is two `ray start --block` processes on this machine (head + worker,
one CPU each). They are stopped by signalling those two processes (Ray's fate sharing takes
their children along), not with `ray stop`, which would kill every Ray instance on the
machine, other users' included.
"""

import csv
import importlib.util
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from marta.cli import main
from marta.errors import MartaInputError
from marta.evaluation import EvalSpec, FaultPlan, ProcessEvaluator, make_evaluator
from marta.experiments import get_experiment

HAS_RAY = importlib.util.find_spec("ray") is not None
NO_RAY = "ray is not installed (pip install 'marta[ray]')"
needs_ray = pytest.mark.skipif(not HAS_RAY, reason=NO_RAY)
TRAIN = ["train", "--experiment", "EXP-05", "--population", "6", "--generations", "1",
         "--trials", "1", "--seconds", "2", "--seed", "7", "--quiet"]  # fmt: skip


def _spec(seconds: float = 1.0) -> EvalSpec:
    return EvalSpec.make(get_experiment("EXP-05"), "FF4", 1, seconds, 7)


def _batch(n: int = 6) -> tuple[list[int], np.ndarray]:
    from marta.control.tfs import LOWER, UPPER

    return list(range(n)), np.random.default_rng(3).uniform(LOWER, UPPER, (n, 9))


def _history(path: Path) -> list[dict]:
    with open(path / "history.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r.pop("wall_seconds")
    return rows


def _same_run(a: Path, b: Path) -> None:
    assert json.loads((a / "best.json").read_text()) == json.loads((b / "best.json").read_text())
    assert _history(a) == _history(b)
    assert (a / "evaluations.csv").read_text() == (b / "evaluations.csv").read_text()


@pytest.fixture(scope="module")
def process_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("process") / "run"
    assert main([*TRAIN, "--backend", "process", "--workers", "2", "--out", str(out)]) == 0
    return out


# ------------------------------------------------------------------ without Ray
def test_missing_ray_is_a_clear_input_error(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now raises ImportError
    with pytest.raises(MartaInputError, match=r"pip install 'marta\[ray\]'"):
        make_evaluator(_spec(), "ray")
    assert main([*TRAIN, "--backend", "ray", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines()[-1].startswith("error: ") and "Traceback" not in err
    assert "install the ray extra: pip install 'marta[ray]'" in err


# ------------------------------------------------------------------ local Ray
@needs_ray
@pytest.mark.slow
def test_local_ray_train_equals_process_pool(process_run, tmp_path, capsys):
    import ray

    out = tmp_path / "ray"
    assert main([*TRAIN, "--backend", "ray", "--workers", "2", "--out", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["evaluations"] == 11  # stdout: one JSON object
    _same_run(out, process_run)
    assert not ray.is_initialized()  # the evaluator shut down the instance it started


@needs_ray
@pytest.mark.slow
def test_dead_actor_is_restarted_and_its_genome_rerun(monkeypatch):
    import ray

    from marta.evaluation.ray import RayEvaluator, local_ray

    ids, genomes = _batch()
    with ProcessEvaluator(_spec(), 2) as pe:
        clean = pe.evaluate(ids, genomes)
    with local_ray(2):
        with RayEvaluator(_spec(), 2) as ev:
            same = ev.evaluate(ids, genomes)
        assert [r.__dict__ for r in same] == [r.__dict__ for r in clean]

        # crash-once: the actor dies, is restarted, the genome's second attempt succeeds
        with RayEvaluator(_spec(), 2, faults=FaultPlan(crash_once=frozenset({2, 4}))) as ev:
            once = ev.evaluate(ids, genomes)
        for k, r in enumerate(once):
            assert r.status == "ok" and r.fitness == clean[k].fitness
            assert r.attempts == (2 if k in (2, 4) else 1)  # only the culprits were re-run

        # crash: the genome kills its actor twice and is marked crashed, the rest carry on
        with RayEvaluator(_spec(), 2, faults=FaultPlan(crash=frozenset({3}))) as ev:
            res = ev.evaluate(ids, genomes)
            again = ev.evaluate(ids[:2], genomes[:2])  # the restarted actors still work
        assert res[3].status == "crashed" and res[3].attempts == 2
        assert res[3].fitness == min(r.fitness for r in res)  # the batch's worst (fill_failures)
        assert all(r.status == "ok" for k, r in enumerate(res) if k != 3)
        assert [r.fitness for k, r in enumerate(res) if k != 3] == [
            r.fitness for k, r in enumerate(clean) if k != 3
        ]
        assert [r.fitness for r in again] == [r.fitness for r in clean[:2]]
        assert ray.is_initialized()  # an instance it did not start is left running
    assert not ray.is_initialized()


# ------------------------------------------------------------------ two-node cluster
def _free_ports(n: int) -> list[int]:
    """`n` distinct free ports: all sockets are held open together, so the kernel
    cannot hand the same port out twice (one at a time it may, and did: Ray then
    refuses to start because two of its components share a port)."""
    socks = [socket.socket() for _ in range(n)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def _ray_start(args: list[str], timeout: float = 90.0) -> subprocess.Popen:
    """`ray start --block ...`, returned once the node is up (its stdout says so)."""
    ray_cli = Path(sys.executable).with_name("ray")
    cmd = [str(ray_cli) if ray_cli.exists() else "ray", "start", "--block", *args]
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    lines: list[str] = []
    ready = threading.Event()

    def pump() -> None:  # keep reading so the pipe never fills up
        for line in p.stdout:
            lines.append(line)
            if "Ray runtime started" in line:
                ready.set()

    threading.Thread(target=pump, daemon=True).start()
    t0 = time.monotonic()
    while not ready.wait(0.2):
        if p.poll() is not None or time.monotonic() - t0 > timeout:
            _stop([p])
            raise RuntimeError("ray start failed:\n" + "".join(lines))
    return p


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)  # --block: shuts its node's processes down
    for p in procs:
        try:
            p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            p.kill()  # its children die with it (Ray's fate sharing)
            p.wait(timeout=10)


@pytest.fixture(scope="module")
def two_node_cluster():
    if not HAS_RAY:
        pytest.skip(NO_RAY)
    temp = tempfile.mkdtemp(prefix="marta-ray-")  # short: Ray's socket paths must stay < 108
    flags = ["node-manager", "object-manager", "dashboard-agent-listen",
             "dashboard-agent-grpc", "runtime-env-agent", "metrics-export"]  # fmt: skip
    # two nodes on one machine, and the head's GCS, must not share any port
    port, *ports = _free_ports(1 + 2 * len(flags))

    def node_ports(k: int) -> list[str]:
        mine = ports[k * len(flags) : (k + 1) * len(flags)]
        return [f"--{f}-port={q}" for f, q in zip(flags, mine, strict=True)]

    common = ["--node-ip-address=127.0.0.1", "--num-cpus=1", "--disable-usage-stats",
              "--object-store-memory=100000000"]  # fmt: skip
    procs: list[subprocess.Popen] = []
    try:
        procs.append(
            _ray_start(
                [
                    "--head",
                    f"--port={port}",
                    "--include-dashboard=false",
                    f"--temp-dir={temp}",
                    *common,
                    *node_ports(0),
                ]
            )  # fmt: skip
        )
        procs.append(_ray_start([f"--address=127.0.0.1:{port}", *common, *node_ports(1)]))
        yield f"127.0.0.1:{port}"
    finally:
        _stop(procs)
        shutil.rmtree(temp, ignore_errors=True)


@needs_ray
@pytest.mark.slow
def test_two_node_cluster_train_equals_process_pool(two_node_cluster, process_run, tmp_path):
    import ray

    from marta.evaluation.ray import RayEvaluator

    with RayEvaluator(_spec(), 2, address=two_node_cluster) as ev:
        assert len(set(ev.worker_nodes())) == 2  # one actor on each node
        ids, genomes = _batch(4)
        assert all(math.isfinite(r.fitness) for r in ev.evaluate(ids, genomes))
    assert not ray.is_initialized()  # disconnected; the cluster itself keeps running

    out = tmp_path / "ray"
    args = [*TRAIN, "--backend", "ray", "--ray-address", two_node_cluster, "--out", str(out)]
    assert main(args) == 0
    _same_run(out, process_run)
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["backend"] == "ray" and cfg["ray_address"] == two_node_cluster
