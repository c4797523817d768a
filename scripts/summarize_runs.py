"""Markdown tables of finished run directories, grouped by arm (for docs/RESULTS.md).

For each run: evaluations, best fitness, and the best genome's mean dx, |dy| and time up
over its trials; for arms with several seeds, the mean and range over seeds.

Usage: python scripts/summarize_runs.py results/thesis/EXP-0*_s* [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from marta.config import TrainConfig
from marta.rundir import BEST, RunDir


def load(run: Path) -> dict:
    """Figures of one run (read through `marta.rundir.RunDir`: committed rows only)."""
    rd = RunDir.read(run)
    cfg = TrainConfig.from_dict(rd.config)
    best = rd.best
    tr = best["trials"]
    return {
        "run": run.name,
        "arm": run.name.rsplit("_s", 1)[0],
        "seed": cfg.seed,
        "experiment": cfg.experiment.name,
        "fitness_name": cfg.fitness,
        "evaluations": int(rd.history["evaluations"][-1]),
        # history rows: the initial population (generation 0) and every generation after it
        "generations": len(rd.history["generation"]),
        "best": float(best["fitness"]),
        "dx_m": float(np.mean([t["dx_m"] for t in tr])),
        "abs_dy_m": float(np.mean([abs(t["dy_m"]) for t in tr])),
        "time_s": float(np.mean([t["time_s"] for t in tr])),
        "fell": int(sum(t["fell"] for t in tr)),
        "trials": len(tr),
        "genome": best["genome"],
    }


def main() -> int:
    """Print the per-run and per-arm tables."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+")
    p.add_argument("--json", default=None)
    a = p.parse_args()
    rows = [load(Path(r)) for r in a.runs if (Path(r) / BEST).exists()]
    print(
        "| run | experiment | fitness | evaluations | best fitness | best dx [m] | "
        "best abs(dy) [m] | time up [s] | trials fallen |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['run']} | {r['experiment']} | {r['fitness_name']} | {r['evaluations']} | "
            f"{r['best']:.1f} | {r['dx_m']:.2f} | {r['abs_dy_m']:.2f} | {r['time_s']:.2f} | "
            f"{r['fell']}/{r['trials']} |"
        )
    arms = defaultdict(list)
    for r in rows:
        arms[r["arm"]].append(r)
    multi = {k: v for k, v in arms.items() if len(v) > 1}
    if multi:
        print(
            "\n| arm | seeds | best fitness mean (min–max) | best dx [m] mean (min–max) | "
            "time up [s] mean |"
        )
        print("|---|---|---|---|---|")
        for k, v in multi.items():
            b = [x["best"] for x in v]
            d = [x["dx_m"] for x in v]
            print(
                f"| {k} | {len(v)} | {np.mean(b):.1f} ({min(b):.1f}–{max(b):.1f}) | "
                f"{np.mean(d):.2f} ({min(d):.2f}–{max(d):.2f}) | "
                f"{np.mean([x['time_s'] for x in v]):.2f} |"
            )
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
