"""Pick the most robust gait of a run by re-testing its best genomes on held-out trials.

A run's ``best.json`` is the genome with the highest fitness over its own few trials, so with
randomised trials it is partly the luckiest one (the winner's curse). This script takes the
``--top`` highest-fitness genomes of one or more runs' ``evaluations.csv``, runs each on the
same ``--trials`` fresh trials (common seeds: genome id 0 under ``--seed``, so every candidate
meets the same perturbations), and ranks them by trials up, then mean fitness. Use a
``--seed`` different from the one you report with (`marta walk --seed 2027`), so that the
report stays a held-out test.

    python scripts/select_gait.py runs/a runs/b --top 20 --trials 10 --seed 4242 \
        --out results/robust/selection.json [--best results/robust/selected_genome.json]
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

from marta.atomic import atomic_write_json
from marta.config import TrainConfig
from marta.control.tfs import GENE_NAMES
from marta.evaluation import EvalSpec, ProcessEvaluator
from marta.experiments import Experiment
from marta.rundir import EVALUATIONS, RunDir


def evaluation_rows(run: RunDir) -> list[dict[str, str]]:
    """The committed rows of a run's evaluations.csv (`RunDir` counts them, we read them)."""
    with (run.path / EVALUATIONS).open(newline="") as f:
        rows = list(csv.DictReader(f))
    return rows if run.n_evaluations is None else rows[: run.n_evaluations]


def candidates(runs: list[Path], top: int) -> tuple[list[dict], Experiment, str]:
    """The `top` best distinct genomes over the runs, and the runs' (common) experiment."""
    rows: list[dict] = []
    experiment: Experiment | None = None
    fitness = ""
    for path in runs:
        run = RunDir.read(path)
        cfg = TrainConfig.from_dict(run.config)
        if experiment is None:
            experiment, fitness = cfg.experiment, cfg.fitness
        elif cfg.experiment.to_dict() != experiment.to_dict() or cfg.fitness != fitness:
            sys.exit(f"select_gait: {path} has another experiment or fitness than {runs[0]}")
        for r in evaluation_rows(run):
            if r["status"] == "ok":
                rows.append(
                    {
                        "run": str(path),
                        "genome_id": int(r["genome_id"]),
                        "fitness": float(r["fitness"]),
                        "genome": [float(r[g]) for g in GENE_NAMES],
                    }
                )
    assert experiment is not None  # argparse requires at least one run
    rows.sort(key=lambda r: (-r["fitness"], r["run"], r["genome_id"]))
    out, seen = [], set()
    for r in rows:
        key = tuple(r["genome"])
        if key not in seen:
            seen.add(key)
            out.append(r)
        if len(out) == top:
            break
    return out, experiment, fitness


def main() -> None:
    """Command-line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--top", type=int, default=20)
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--seconds", type=float, default=35.0)
    ap.add_argument("--seed", type=int, default=4242)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--best", type=Path, help="also write the winner as a genome JSON")
    a = ap.parse_args()
    cands, experiment, fitness = candidates(a.runs, a.top)
    spec = EvalSpec.make(experiment, fitness, a.trials, a.seconds, a.seed)
    genomes = np.array([c["genome"] for c in cands])
    with ProcessEvaluator(spec, a.workers) as ev:
        results = ev.evaluate([0] * len(cands), genomes)
    table = []
    for c, r in zip(cands, results, strict=True):
        tr = r.trials
        table.append(
            {
                **c,
                "genome": dict(zip(GENE_NAMES, c["genome"], strict=True)),
                "selection_fitness": r.fitness,
                "trials_up": sum(not t["fell"] for t in tr),
                "mean_dx_m": float(np.mean([t["dx_m"] for t in tr])),
                "mean_abs_dy_m": float(np.mean([abs(t["dy_m"]) for t in tr])),
                "status": r.status,
            }
        )
    table.sort(key=lambda t: (-t["trials_up"], -t["selection_fitness"]))
    print(
        f"{'rank':>4s} {'run':32s} {'id':>5s} {'train fit':>9s} {'up':>5s} {'dx [m]':>7s} "
        f"{'sel fit':>8s}"
    )
    for i, t in enumerate(table):
        print(
            f"{i:4d} {t['run'][-32:]:32s} {t['genome_id']:5d} {t['fitness']:9.1f} "
            f"{t['trials_up']:2d}/{a.trials:<2d} {t['mean_dx_m']:7.2f} "
            f"{t['selection_fitness']:8.1f}"
        )
    atomic_write_json(
        a.out,
        {
            "command": " ".join(sys.argv),
            "experiment": experiment.name,
            "fitness": fitness,
            "trials": a.trials,
            "seconds": a.seconds,
            "seed": a.seed,
            "ranking": table,
        },
    )
    if a.best:
        atomic_write_json(a.best, table[0]["genome"])


if __name__ == "__main__":
    main()
