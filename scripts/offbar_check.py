"""The bar's conditions on seeds and bump layouts the bar never uses: for choosing, not judging.

Walks a gait, and copies of it with other floor feed-forward gains, through the bar's twelve
conditions (flat floor 35 s; 3 deg slopes up / down / left / right, 5 mm bumps of layout 501,
the elliptic cone with impratio 10, 20 ms of latency and 10 N x 0.1 s chest pushes at 8 s in
four directions, 20 s each) with trial seed ``--seed`` (default 4343; the bar's is 7001 and
its layouts 1000+). A choice made here is then judged once on the bar
(`marta robustness --bar`). This is how the shipped gait's floor gain was chosen (RESULTS §14).

    python scripts/offbar_check.py results/robust_n/tune_run/best.json --floor 0,-0.3,-0.6 \
        --out results/robust_n/floor_choice.json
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

#: The bump layout of the bumps condition (a training layout, never the bar's).
BUMP_LAYOUT = 501
SCENES = {
    "up": lambda: scenes.slope(3.0, "up"),
    "down": lambda: scenes.slope(3.0, "down"),
    "left": lambda: scenes.slope(3.0, "left"),
    "right": lambda: scenes.slope(3.0, "right"),
    "bumps": lambda: scenes.bumps(5.0, BUMP_LAYOUT),
    "elliptic": lambda: scenes.contact("elliptic", 10.0),
}
CONDITIONS = ("flat", *SCENES, "latency", "+x", "-x", "+y", "-y")


def _cell(task: tuple[dict[str, Any], str, int, int, str]) -> tuple[int, float]:
    from marta.gait import gait_from_dict

    gait, cond, trials, seed, folder = task
    kw: dict[str, Any] = {"seconds": 35.0 if cond == "flat" else 20.0}
    if cond in SCENES:
        kw["scene"] = str(Path(folder) / f"{cond}.xml")
    elif cond == "latency":
        kw["latency_ms"] = 20.0
    elif cond != "flat":
        kw["push"] = marta.Push(10.0, cond, 8.0, 0.1)
    r = marta.walk(gait_from_dict(gait), trials=trials, seed=seed, say=None, **kw)
    return sum(not t["fell"] for t in r.trials), float(r.mean["dx_m"])


def main() -> None:
    """Walk every variant in every condition; print a markdown table and write JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("gait")
    ap.add_argument("--floor", default=None, help="comma-separated floor_pitch values to try")
    ap.add_argument("--floor-tau", type=float, default=2.0, help="their filter's tau [s]")
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--seed", type=int, default=4343)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    if problem := off_bar_problem(a.seed, [BUMP_LAYOUT]):
        ap.error(problem)
    base = marta.load_gait(a.gait)
    folder = Path(a.out).parent / "offbar_scenes"
    folder.mkdir(parents=True, exist_ok=True)
    for name, make in SCENES.items():
        scenes.write_scene(make(), folder / f"{name}.xml")
    variants = {"as is": base}
    for f in [] if a.floor is None else [float(x) for x in a.floor.split(",")]:
        tau = a.floor_tau if f else 0.3
        bal = replace(base.experiment.controller.balance, floor_pitch=f, floor_tau_s=tau)
        ctl = replace(base.experiment.controller, balance=bal)
        variants[f"floor_pitch {f:g}"] = base.with_experiment(
            replace(base.experiment, controller=ctl)
        )
    tasks = [(g.to_dict(), c, a.trials, a.seed, str(folder))
             for g in variants.values() for c in CONDITIONS]  # fmt: skip
    with ProcessPoolExecutor(2) as ex:
        res = iter(list(ex.map(_cell, tasks)))
    table = {v: {c: dict(zip(("trials_up", "mean_dx_m"), next(res), strict=True))
                 for c in CONDITIONS} for v in variants}  # fmt: skip
    atomic_write_json(a.out, {"gait": a.gait, "seed": a.seed, "trials": a.trials, "table": table})
    print("| variant | " + " | ".join(CONDITIONS) + " | trials fallen |")
    print("|---|" + "---|" * (len(CONDITIONS) + 1))
    for v, row in table.items():
        cells = [f"{row['flat']['trials_up']}/{a.trials}, {row['flat']['mean_dx_m']:.2f} m"]
        cells += [f"{row[c]['trials_up']}" for c in CONDITIONS[1:]]
        fallen = sum(a.trials - row[c]["trials_up"] for c in CONDITIONS)
        print(f"| {v} | " + " | ".join(cells) + f" | {fallen} |")


if __name__ == "__main__":
    main()
