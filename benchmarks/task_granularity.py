"""One genome per pool task (the process backend) against one trial per task, on a real batch.

    .venv/bin/python benchmarks/task_granularity.py STAGE_DIR GENERATION [--workers 2]

Takes generation GENERATION's genomes of a finished run (``STAGE_DIR``: its
``config.json`` and ``evaluations.csv``; a recipe stage's directory works) and scores
them twice on the same pool size: with `ProcessEvaluator` (each task one genome, all its
trials in turn) and with every (genome, trial) its own task. Both start warm. It prints
the two walls, their ratio and whether the trials came out identical (they must: a trial
is a function of the run seed, genome id and trial index only). A batch of few genomes
with long trials is where the per-genome tasks leave a worker idle at the batch's end;
whether that is worth splitting is what this measures (RESULTS §29: 4 % on a harden
generation, none on a walk generation). Wall-clock based: run it on an idle machine.
"""

from __future__ import annotations

import argparse
import csv
import multiprocessing as mp
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from marta.config import TrainConfig
from marta.control.tfs import GENE_NAMES
from marta.evaluation import EvalSpec, ProcessEvaluator
from marta.evaluation.base import genome_trial
from marta.rundir import read_json_object


def one_trial(spec: EvalSpec, genome_id: int, genome: list[float], i: int) -> dict:
    """Trial `i` of one genome, as `evaluation.base.evaluate_genome` runs it."""
    g, exp = spec.experiment.split(np.asarray(genome, dtype=np.float64))
    return genome_trial(spec, genome_id, g, exp, i).to_dict()


def main() -> None:
    """Time the generation both ways and print the ratio."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stage", type=Path, help="a finished run or recipe stage directory")
    ap.add_argument("generation", type=int)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    spec = TrainConfig.from_dict(read_json_object(a.stage / "config.json")).spec()
    with open(a.stage / "evaluations.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if int(r["generation"]) == a.generation]
    if not rows:
        ap.error(f"generation {a.generation}: no evaluations in {a.stage}")
    names = list(rows[0])
    # The search vector: the nine genes, then any learned gains, up to the fitness column.
    columns = names[names.index(GENE_NAMES[0]) : names.index("fitness")]
    ids = [int(r["genome_id"]) for r in rows]
    genomes = np.array([[float(r[k]) for k in columns] for r in rows])
    print(f"{len(ids)} genomes x {spec.trials} trials of {spec.seconds:g} s, {a.workers} workers")
    with ProcessEvaluator(spec, a.workers) as ev:
        ev.evaluate(ids[:1], genomes[:1])  # start the workers
        t0 = time.perf_counter()
        results = ev.evaluate(ids, genomes)
        per_genome = time.perf_counter() - t0
    tasks = [
        (gid, list(map(float, g)), i)
        for gid, g in zip(ids, genomes, strict=True)
        for i in range(spec.trials)
    ]
    with ProcessPoolExecutor(a.workers, mp_context=mp.get_context("spawn")) as pool:
        list(pool.map(one_trial, [spec] * a.workers, ids[:1] * a.workers,
                      [list(genomes[0])] * a.workers, [0] * a.workers))  # fmt: skip
        t0 = time.perf_counter()
        trials = [f.result() for f in [pool.submit(one_trial, spec, *t) for t in tasks]]
        per_trial = time.perf_counter() - t0
    n = spec.trials
    same = all(trials[k * n : (k + 1) * n] == r.trials for k, r in enumerate(results))
    sim = sum(r.sim_seconds for r in results)
    print(f"one genome per task: {per_genome:.1f} s ({sim / per_genome:.1f} x real time)")
    print(f"one trial per task:  {per_trial:.1f} s ({sim / per_trial:.1f} x real time)")
    print(f"per-genome wall / per-trial wall = {per_genome / per_trial:.3f}; identical: {same}")


if __name__ == "__main__":
    main()
