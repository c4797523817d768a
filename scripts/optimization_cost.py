"""Optimization cost and GA vs CMA-ES (issue 8, items 3-4), from finished run directories.

For each run: the number of genome evaluations before the first genome that stayed up the
full trial in all its trials (from evaluations.csv), and best fitness against evaluations
(from history.csv). Prints the per-optimizer medians and writes one plot of the median best
fitness against evaluations, GA vs CMA-ES.

Usage:
    python scripts/optimization_cost.py results/cost/ga_s*/ results/cost/cma_s*/ \
        --out results/cost
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

from marta.config import TrainConfig
from marta.rundir import EVALUATIONS, RunDir


def evaluation_rows(run: RunDir) -> list[dict[str, str]]:
    """The committed rows of a run's evaluations.csv (`RunDir` counts them, we read them)."""
    with (run.path / EVALUATIONS).open(newline="") as f:
        rows = list(csv.DictReader(f))
    return rows if run.n_evaluations is None else rows[: run.n_evaluations]


def first_stable(run: RunDir, min_dx_m: float | None = None) -> int | None:
    """1-based count of evaluations up to and including the first all-trials-up genome.

    With `min_dx_m`, the genome must also have walked at least that far on average (a
    robot that stands still for 35 s "stays up" too).
    """
    cfg = TrainConfig.from_dict(run.config)
    seconds, trials = float(cfg.seconds), int(cfg.trials)
    for k, row in enumerate(evaluation_rows(run), 1):
        if (
            row["status"] == "ok"
            and all(
                row[f"t{i}_fell"] == "0" and float(row[f"t{i}_time_s"]) >= seconds
                for i in range(trials)
            )
            and (min_dx_m is None or float(row["mean_dx_m"]) >= min_dx_m)
        ):
            return k
    return None


def _median_or_none(xs: list[int | None]) -> float | None:
    """Median where an unfound run counts as beyond its budget; None if that is the median."""
    med = float(np.median([x if x is not None else np.inf for x in xs]))
    return med if np.isfinite(med) else None


def curve(run: RunDir) -> tuple[np.ndarray, np.ndarray]:
    """(evaluations, best-so-far fitness) per generation, from history.csv."""
    return run.history["evaluations"], run.history["best"]


def main() -> int:
    """Summarise the runs and draw the GA-vs-CMA plot."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+")
    p.add_argument("--out", required=True)
    a = p.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    by_opt: dict[str, list[dict]] = {}
    for r in map(Path, a.runs):
        run = RunDir.read(r)
        cfg = TrainConfig.from_dict(run.config)
        ev, best = curve(run)
        by_opt.setdefault(cfg.optimizer, []).append(
            {
                "run": str(r),
                "seed": cfg.seed,
                "fitness_name": cfg.fitness,
                "first_stable": first_stable(run),
                "first_walker_1m": first_stable(run, 1.0),
                "evaluations": int(ev[-1]),
                "best": float(best[-1]),
                "ev": ev,
                "curve": best,
            }
        )
    summary = {}
    for opt, runs in by_opt.items():
        fs = [x["first_stable"] for x in runs]
        found = [x for x in fs if x is not None]
        # an unfound run counts as "more than its budget" for the median
        med = float(np.median([x if x is not None else np.inf for x in fs]))
        summary[opt] = {
            "runs": [{k: v for k, v in x.items() if k not in ("ev", "curve")} for x in runs],
            "median_first_stable": None if not np.isfinite(med) else med,
            "found_in": f"{len(found)}/{len(fs)}",
            "median_first_walker_1m": _median_or_none([x["first_walker_1m"] for x in runs]),
            "walker_found_in": f"{sum(x['first_walker_1m'] is not None for x in runs)}/{len(runs)}",
        }
    (out / "optimization_cost.json").write_text(json.dumps(summary, indent=2) + "\n")

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 4.5), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for opt, runs in sorted(by_opt.items()):
        grid = np.linspace(0, min(x["ev"][-1] for x in runs), 200)
        ys = np.array(
            [np.interp(grid, x["ev"], np.maximum.accumulate(x["curve"]), left=np.nan) for x in runs]
        )
        med = np.nanmedian(ys, axis=0)
        label = {"ga": "steady-state GA", "cma": "CMA-ES"}.get(opt, opt)
        line = ax.plot(grid, med, lw=2, label=f"{label}: median of {len(runs)} seeds")[0]
        ax.fill_between(
            grid, np.nanmin(ys, axis=0), np.nanmax(ys, axis=0), color=line.get_color(), alpha=0.15
        )
    ax.set_xlabel("genome evaluations")
    names = sorted({x["fitness_name"] for runs in by_opt.values() for x in runs})
    ax.set_ylabel(f"best fitness so far ({', '.join(names)})")
    ax.set_title("GA vs CMA-ES at equal budgets (band: min-max over seeds)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(out / "ga_vs_cma.png")
    for opt, s in summary.items():
        print(
            f"{opt}: median evaluations to the first all-trials-stable genome = "
            f"{s['median_first_stable']} (found in {s['found_in']} runs); first that also walked "
            f">= 1 m: {s['median_first_walker_1m']} ({s['walker_found_in']})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
