"""Genome or gains: which one makes a gait survive 5 mm bumps? Swap them between two gaits.

Walks the four combinations of (genome of A or B) x (controller of A or B: balance and
waist gains, swing clearance, floor feed-forward) on 5 mm bumps of layouts the bar never
uses (601, 602), 10 x 20 s trials each, trial seed ``--seed`` (not the bar's). The nominal
sway the balance feedback subtracts is the genome's own in every combination.

    python scripts/genome_vs_gains.py shipped runs/recipe9/robust_s1/best.json \
        --out results/recipe/live-floor/genome_vs_gains.json
"""

from __future__ import annotations

import argparse
import itertools
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import marta
from marta import scenes
from marta.atomic import atomic_write_json
from marta.robustness import off_bar_problem

LAYOUTS = (601, 602)


def _cell(task: tuple[str, str, str, str, int, int, int, str]) -> dict:
    a, b, genome_of, controller_of, layout, trials, seed, folder = task
    gaits = {"A": marta.load_gait(None if a == "shipped" else a),
             "B": marta.load_gait(None if b == "shipped" else b)}  # fmt: skip
    g = replace(gaits[controller_of], genome=gaits[genome_of].genome)
    scene = str(Path(folder) / f"bumps_{layout}.xml")
    r = marta.walk(g, trials=trials, seed=seed, seconds=20.0, scene=scene, say=None)
    up = sum(not t["fell"] for t in r.trials)
    return {"genome": genome_of, "controller": controller_of, "layout": layout,
            "trials_up": up, "trials": trials, "mean_dx_m": float(r.mean["dx_m"])}  # fmt: skip


def main() -> None:
    """Walk the four combinations on both layouts; print a table and write JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a", help="gait A (a gait file, or 'shipped')")
    ap.add_argument("b", help="gait B")
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--seed", type=int, default=4747)
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    if problem := off_bar_problem(a.seed, LAYOUTS):
        ap.error(problem)
    folder = a.out.parent / "genome_vs_gains_scenes"
    folder.mkdir(parents=True, exist_ok=True)
    for lay in LAYOUTS:
        scenes.write_scene(scenes.bumps(5.0, lay), folder / f"bumps_{lay}.xml")
    tasks = [(a.a, a.b, g, c, lay, a.trials, a.seed, str(folder))
             for g, c in itertools.product("AB", "AB") for lay in LAYOUTS]  # fmt: skip
    with ProcessPoolExecutor(2) as ex:
        rows = list(ex.map(_cell, tasks))
    atomic_write_json(a.out, {"a": a.a, "b": a.b, "seed": a.seed, "rows": rows})
    print("| genome | controller | " + " | ".join(f"layout {x}" for x in LAYOUTS) + " |")
    print("|---|---|" + "---|" * len(LAYOUTS))
    for g, c in itertools.product("AB", "AB"):
        cells = [f"{r['trials_up']}/{r['trials']}, {r['mean_dx_m']:.2f} m" for r in rows
                 if (r["genome"], r["controller"]) == (g, c)]  # fmt: skip
        print(f"| {g} | {c} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
