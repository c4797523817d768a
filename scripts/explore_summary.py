"""Summarise search runs from a random population: evaluations and wall time to a walker.

For each run directory (from ``scripts/explore_study.sh`` or ``marta train --recipe``'s
first stage) this finds the first evaluation that stayed up in every one of its trials
and walked at least ``--dx`` metres on average, and the run's wall time at the end of that
generation. Runs are grouped by method (the directory name up to ``_s<seed>``).

    python scripts/explore_summary.py runs/explore/*_s*/ --dx 1.0 --out results/explore
"""

from __future__ import annotations

import argparse
import csv
import json
import re
from pathlib import Path

import numpy as np

from marta.atomic import atomic_write_json
from marta.rundir import EVALUATIONS, RunDir


def first_walker(path: Path, dx_min: float) -> dict:
    """The first evaluation that stayed up in all its trials with mean dx >= dx_min."""
    run = RunDir.read(path)
    trials = int(run.config["trials"])
    seconds = float(run.config["seconds"])
    with (path / EVALUATIONS).open(newline="") as f:
        rows = list(csv.DictReader(f))[: run.n_evaluations]
    walls = dict(
        zip(
            (int(g) for g in run.history["generation"]),
            (float(w) for w in run.history["wall_seconds"]),
            strict=True,
        )
    )
    hit = None
    for i, r in enumerate(rows):
        up = all(r[f"t{k}_fell"] == "0" for k in range(trials))
        if r["status"] == "ok" and up and float(r["mean_dx_m"]) >= dx_min:
            hit = {
                "evaluations": i + 1,
                "wall_s": walls[int(r["generation"])],
                "dx_m": float(r["mean_dx_m"]),
            }
            break
    best_dx = max(
        (float(r["mean_dx_m"]) for r in rows
         if all(r[f"t{k}_fell"] == "0" for k in range(trials))),
        default=0.0,
    )  # fmt: skip
    return {
        "run": str(path),
        "optimizer": run.config["optimizer"],
        "evaluations": len(rows),
        "wall_s": float(run.history["wall_seconds"][-1]),
        "trials": trials,
        "seconds": seconds,
        "first_walker": hit,
        "best_dx_up_m": best_dx,
    }


def main() -> None:
    """Command-line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--dx", type=float, default=1.0, help="least mean dx of a walker [m]")
    ap.add_argument("--out", type=Path, required=True, help="folder for the JSON and PNG")
    a = ap.parse_args()
    rows = [first_walker(p, a.dx) for p in a.runs]
    groups: dict[str, list[dict]] = {}
    for r in rows:
        groups.setdefault(re.sub(r"_s\d+$", "", Path(r["run"]).name), []).append(r)
    print("| method | runs | walker found | evaluations to it: median (range) | "
          "wall [s] to it | best dx up [m] |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    summary = {}
    for name, rs in groups.items():
        hits = [r["first_walker"] for r in rs if r["first_walker"]]
        ev = [h["evaluations"] for h in hits]
        wall = [h["wall_s"] for h in hits]
        med = f"{np.median(ev):.0f} ({min(ev)}-{max(ev)})" if ev else "-"
        medw = f"{np.median(wall):.0f} ({min(wall):.0f}-{max(wall):.0f})" if wall else "-"
        dxs = ", ".join(f"{r['best_dx_up_m']:.2f}" for r in rs)
        print(f"| {name} | {len(rs)} | {len(hits)}/{len(rs)} | {med} | {medw} | {dxs} |")
        summary[name] = {"runs": rs, "found": len(hits)}
    a.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(a.out / "explore.json", {"dx_min_m": a.dx, "methods": summary})
    from marta.reporting.plots import _new_figure, _save, _style

    fig = _new_figure(8.0, 4.0)
    ax = fig.add_subplot()
    for name, rs in groups.items():
        n = max(r["evaluations"] for r in rs)
        grid = np.arange(0, n + 1)
        frac = np.zeros(grid.size)
        for r in rs:
            if r["first_walker"]:
                frac += grid >= r["first_walker"]["evaluations"]
        ax.step(grid, frac / len(rs), where="post", lw=1.8, label=f"{name} ({len(rs)} seeds)")
    _style(ax, xlabel="evaluations", ylabel="fraction of runs with a walker",
           title=f"First walker (all trials up, mean dx >= {a.dx:g} m)")  # fmt: skip
    ax.set_ylim(-0.05, 1.05)
    ax.legend(loc="best")
    _save(fig, a.out / "walker_rate.png")
    print(json.dumps({"out": str(a.out)}))


if __name__ == "__main__":
    main()
