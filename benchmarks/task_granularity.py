"""One genome per pool task against a genome's trials in parts, on a real batch.

    .venv/bin/python benchmarks/task_granularity.py STAGE_DIR GENERATION [--workers 2]
        [--per-task N]

Takes generation GENERATION's genomes of a finished run (``STAGE_DIR``: its
``config.json`` and ``evaluations.csv``; a recipe stage's directory works) and scores
them twice on the same pool size with `ProcessEvaluator`: each task one whole genome (all
its trials in turn), and each task a part of at most ``--per-task`` trials (default
`marta.evaluation.process.TRIALS_PER_TASK`, what training uses). Both start warm. It prints
the two walls, their ratio and whether the results came out identical (they must: a trial
is a function of the run seed, genome id and trial index only). A batch of few genomes
with long trials is where whole-genome tasks leave a worker idle at the batch's end
(RESULTS §29: one trial per task was 4 % faster on a harden generation, none on a walk
generation). Wall-clock based: run it on an idle machine.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np

from marta.config import TrainConfig
from marta.control.tfs import GENE_NAMES
from marta.evaluation import ProcessEvaluator
from marta.evaluation.process import TRIALS_PER_TASK
from marta.rundir import read_json_object


def main() -> None:
    """Time the generation both ways and print the ratio."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stage", type=Path, help="a finished run or recipe stage directory")
    ap.add_argument("generation", type=int)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--per-task", type=int, default=TRIALS_PER_TASK)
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
    walls, results = {}, {}
    for label, per_task in (("whole genomes", spec.trials), ("in parts", a.per_task)):
        with ProcessEvaluator(spec, a.workers, trials_per_task=per_task) as ev:
            ev.evaluate(ids[:1], genomes[:1])  # start the workers
            t0 = time.perf_counter()
            results[label] = ev.evaluate(ids, genomes)
            walls[label] = time.perf_counter() - t0
            print(f"{label:>13}: {len(ev.parts)} task(s) per genome, {walls[label]:.1f} s")
    sim = sum(r.sim_seconds for r in results["whole genomes"])
    same = [(r.fitness, r.trials) for r in results["whole genomes"]] == [
        (r.fitness, r.trials) for r in results["in parts"]
    ]
    print(f"simulated {sim:.0f} s; whole / parts wall = "
          f"{walls['whole genomes'] / walls['in parts']:.3f}; identical: {same}")  # fmt: skip


if __name__ == "__main__":
    main()
