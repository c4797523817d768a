"""The swing foot's clearance set by hand on a learned gait, off the bar.

Each lift value (`BalanceConfig.swing_lift` [rad]) is added to the gait's balance gains and
walked, N trials per condition with trial seed ``--seed`` (default 4242; never the bar's
7001): the flat floor for 35 s, then 20 s on 5 mm bumps of layout ``--bump-layout`` (default
501, a training layout; never the bar's 1000+), with 20 ms of latency, and on 3 deg slopes up
and down. This is how ROBUST-N's starting lift was chosen (RESULTS §14).

    python scripts/swing_clearance.py from-scratch 0,0.07,0.1,0.14 \
        --out results/robust_n/swing_clearance.json
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any

import marta
from marta import scenes
from marta.atomic import atomic_write_json
from marta.robustness import off_bar_problem

SEED = 4242
CONDITIONS = ("flat 35 s", "bumps 5 mm", "latency 20 ms", "slope up 3°", "slope down 3°")


def _scene(cond: str, folder: Path, layout: int) -> str | None:
    texts = {
        "bumps 5 mm": (f"bumps_5_{layout}", lambda: scenes.bumps(5.0, layout)),
        "slope up 3°": ("slope_up_3", lambda: scenes.slope(3.0, "up")),
        "slope down 3°": ("slope_down_3", lambda: scenes.slope(3.0, "down")),
    }
    if cond not in texts:
        return None
    name, make = texts[cond]
    path = folder / f"{name}.xml"
    if not path.exists():
        scenes.write_scene(make(), path)
    return str(path)


def _cell(task: tuple[dict[str, Any], str, int, str, int, int]) -> tuple[int, float]:
    from marta.gait import gait_from_dict

    gait, cond, trials, folder, seed, layout = task
    g = gait_from_dict(gait)
    kw: dict[str, Any] = {"seconds": 35.0 if cond == "flat 35 s" else 20.0}
    if cond == "latency 20 ms":
        kw["latency_ms"] = 20.0
    scene = _scene(cond, Path(folder), layout)
    if scene is not None:
        kw["scene"] = scene
    r = marta.walk(g, trials=trials, seed=seed, say=None, **kw)
    return sum(not t["fell"] for t in r.trials), float(r.mean["dx_m"])


def main() -> None:
    """Walk every lift in every condition; print a markdown table and write JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("gait")
    ap.add_argument("lifts", help="comma-separated swing_lift values [rad]")
    ap.add_argument("--trials", type=int, default=6)
    ap.add_argument("--seed", type=int, default=SEED, help="trial seed (not the bar's 7001)")
    ap.add_argument("--bump-layout", type=int, default=501, help="bump layout seed (< 1000)")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    if problem := off_bar_problem(a.seed, [a.bump_layout]):
        ap.error(problem)
    base = marta.load_gait(a.gait)
    folder = Path(a.out).parent / "scenes"
    folder.mkdir(parents=True, exist_ok=True)
    for c in CONDITIONS:
        _scene(c, folder, a.bump_layout)
    lifts = [float(x) for x in a.lifts.split(",")]
    gaits = {}
    for lift in lifts:
        bal = replace(base.experiment.controller.balance, swing_lift=lift)
        ctl = replace(base.experiment.controller, balance=bal)
        gaits[lift] = base.with_experiment(replace(base.experiment, controller=ctl)).to_dict()
    tasks = [(gaits[lift], c, a.trials, str(folder), a.seed, a.bump_layout)
             for lift in lifts for c in CONDITIONS]  # fmt: skip
    with ProcessPoolExecutor(2) as ex:
        res = list(ex.map(_cell, tasks))
    rows = []
    for (g, c, *_), (up, dx) in zip(tasks, res, strict=True):
        lift = g["experiment"]["controller"]["balance"].get("swing_lift", 0.0)
        rows.append({"swing_lift": lift, "condition": c, "trials_up": up, "mean_dx_m": dx})
    atomic_write_json(a.out, {"gait": a.gait, "seed": a.seed, "bump_layout": a.bump_layout,
                              "trials": a.trials, "rows": rows})  # fmt: skip
    print("| swing_lift [rad] | " + " | ".join(CONDITIONS) + " |")
    print("|---|" + "---|" * len(CONDITIONS))
    for lift in lifts:
        cells = {r["condition"]: r for r in rows if r["swing_lift"] == lift}
        flat = cells["flat 35 s"]
        out = [f"{flat['trials_up']}/{a.trials}, {flat['mean_dx_m']:.2f} m"]
        out += [f"{cells[c]['trials_up']}/{a.trials}" for c in CONDITIONS[1:]]
        print(f"| {lift:g} | " + " | ".join(out) + " |")


if __name__ == "__main__":
    main()
