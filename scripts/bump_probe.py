"""Bump survival of gaits off the bar, and what one changed knob does to it.

Walks each gait (and each variant of it) on 5 mm bumps of layouts the bar never uses (601,
602; 20 s trials) and on the flat floor (35 s), ``--trials`` trials per cell, trial seed
``--seed`` (not the bar's). A variant changes one thing of the gait: ``lift=0.1`` its swing
clearance [rad], ``GENE=VALUE`` one TFS gene (``O_knP=-0.88``), ``GENE=shipped`` that gene
taken from the shipped gait.

    python scripts/bump_probe.py runs/recipe10/robust_s1/stages/02-walk/best.json \
        runs/recipe9/robust_s1/stages/02-walk/best.json shipped --out runs/probe/walk.json
    python scripts/bump_probe.py runs/recipe9/robust_s1/stages/03-robust/best.json \
        --variant lift=0.1 --variant lift=0.14 --out runs/probe/lift.json
"""

from __future__ import annotations

import argparse
import itertools
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

import marta
from marta import scenes
from marta.atomic import atomic_write_json
from marta.control.tfs import GENE_NAMES
from marta.gait import Gait
from marta.robustness import off_bar_problem

LAYOUTS = (601, 602)


def _load(path: str) -> Gait:
    return marta.load_gait(None if path == "shipped" else path)


def variant(g: Gait, tag: str) -> Gait:
    """`g` with the one change `tag` names ("base": none)."""
    if tag == "base":
        return g
    name, _, value = tag.partition("=")
    if name == "lift":
        c = g.experiment.controller
        bal = replace(c.balance, swing_lift=float(value))
        return replace(g, experiment=replace(g.experiment, controller=replace(c, balance=bal)))
    if name in GENE_NAMES:
        i = GENE_NAMES.index(name)
        genome = np.array(g.genome, dtype=float)
        genome[i] = _load("shipped").genome[i] if value == "shipped" else float(value)
        return replace(g, genome=genome)
    raise SystemExit(f"--variant {tag!r}: allowed: base, lift=RAD, GENE=VALUE, GENE=shipped")


def _cell(task: tuple[str, str, int, int, int, str]) -> dict:
    path, tag, layout, trials, seed, folder = task
    g = variant(_load(path), tag)
    if layout:
        scene = str(Path(folder) / f"bumps_{layout}.xml")
        r = marta.walk(g, trials=trials, seed=seed, seconds=20.0, scene=scene, say=None)
    else:
        r = marta.walk(g, trials=trials, seed=seed, seconds=35.0, say=None)
    up = sum(not t["fell"] for t in r.trials)
    return {"gait": path, "variant": tag, "floor": f"bumps {layout}" if layout else "flat",
            "trials_up": up, "trials": trials, "mean_dx_m": float(r.mean["dx_m"])}  # fmt: skip


def main() -> None:
    """Walk every (gait, variant, floor) cell; print a table and write JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("gaits", nargs="+", help="gait files (or 'shipped')")
    ap.add_argument("--variant", action="append", default=None, help="lift=RAD, GENE=VALUE")
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--seed", type=int, default=4747)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    if problem := off_bar_problem(a.seed, LAYOUTS):
        ap.error(problem)
    tags = ["base", *(a.variant or [])]
    for p, t in itertools.product(a.gaits, tags):
        variant(_load(p), t)  # bad input fails here, before any trial
    folder = a.out.parent / "bump_probe_scenes"
    folder.mkdir(parents=True, exist_ok=True)
    for lay in LAYOUTS:
        scenes.write_scene(scenes.bumps(5.0, lay), folder / f"bumps_{lay}.xml")
    tasks = [(p, t, lay, a.trials, a.seed, str(folder))
             for p, t in itertools.product(a.gaits, tags) for lay in (*LAYOUTS, 0)]  # fmt: skip
    with ProcessPoolExecutor(a.workers) as ex:
        rows = list(ex.map(_cell, tasks))
    atomic_write_json(a.out, {"seed": a.seed, "trials": a.trials, "rows": rows})
    print("| gait | variant | bumps 601 | bumps 602 | flat 35 s |\n|---|---|---|---|---|")
    for p, t in itertools.product(a.gaits, tags):
        cells = [f"{r['trials_up']}/{r['trials']}, {r['mean_dx_m']:.2f} m" for r in rows
                 if (r["gait"], r["variant"]) == (p, t)]  # fmt: skip
        print(f"| {p} | {t} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
