"""How much of a gait's 5 mm bump survival is the layout's: survival per layout.

Walks each gait on each 5 mm bump layout (`marta.scenes.bumps(5.0, layout)`), ``--trials``
20 s trials per layout on one trial seed, and prints survival per layout and its spread.
A measurement, not a selection: it may include the bar's layout (1000) to ask how typical
it is; nothing here feeds training.

    python scripts/bump_layouts.py runs/recipe10/robust_s2b/best.json \
        --layouts 501 503 504 702 703 704 1000 610-619 --out runs/probe/layouts_s2.json
"""

from __future__ import annotations

import argparse
import itertools
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

import marta
from marta import scenes
from marta.atomic import atomic_write_json


def parse_layouts(specs: list[str]) -> list[int]:
    """Layout seeds from ``--layouts`` words: single seeds or inclusive ranges ``a-b``."""
    out: list[int] = []
    for s in specs:
        lo, _, hi = s.partition("-")
        out.extend(range(int(lo), int(hi or lo) + 1))
    return out


def _cell(task: tuple[str, int, int, int, str]) -> dict:
    path, layout, trials, seed, folder = task
    g = marta.load_gait(path)
    r = marta.walk(
        g, trials=trials, seed=seed, seconds=20.0, scene=str(Path(folder) / f"b{layout}.xml"),
        say=None,
    )  # fmt: skip
    up = sum(not t["fell"] for t in r.trials)
    return {"gait": path, "layout": layout, "trials_up": up, "trials": trials}


def main() -> None:
    """Walk every (gait, layout) cell; print a table and write JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("gaits", nargs="+")
    ap.add_argument("--layouts", nargs="+", required=True, help="seeds, or ranges a-b")
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--seed", type=int, default=4949)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    layouts = parse_layouts(a.layouts)
    folder = a.out.parent / "bump_layout_scenes"
    folder.mkdir(parents=True, exist_ok=True)
    for lay in layouts:
        scenes.write_scene(scenes.bumps(5.0, lay), folder / f"b{lay}.xml")
    tasks = [(p, lay, a.trials, a.seed, str(folder))
             for p, lay in itertools.product(a.gaits, layouts)]  # fmt: skip
    with ProcessPoolExecutor(a.workers) as ex:
        rows = list(ex.map(_cell, tasks))
    atomic_write_json(a.out, {"seed": a.seed, "trials": a.trials, "rows": rows})
    for p in a.gaits:
        mine = [r for r in rows if r["gait"] == p]
        surv = np.array([r["trials_up"] / r["trials"] for r in mine])
        cells = " ".join(f"{r['layout']}:{r['trials_up']}" for r in mine)
        print(f"{p}: mean {surv.mean():.0%}, min {surv.min():.0%}, max {surv.max():.0%} | {cells}")


if __name__ == "__main__":
    main()
