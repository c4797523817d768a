"""Walk every re-test candidate of a finished recipe's stages through its gate and the bar.

A stage re-tests its `select_top` fittest genomes and hands on the one with most trials up
(or fitness); this asks whether another candidate of the same stage passes more of the
bar's items, and whether the gate (the bar's items on the recipe's own trials) finds it.

Usage:
    python scripts/candidate_gates.py runs/recipe10/robust_s1 --stages tune harden \
        --out runs/cand/s1 [--bar] [--workers 2]

Writes OUT/<stage>/cNN/{gate,bar}/bar.json (cached: walked once) and OUT/candidates.json
(with ``--ranks R ...``, only those candidates, and OUT/candidates_<stages>.json).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from marta.atomic import atomic_write_json
from marta.gait import gait_from_dict
from marta.recipes import _as_candidate, gate_score, gate_settings, pick_gait, stage_outcomes
from marta.robustness import check_bar


def _walk(gait, out: Path, bar: bool, seed: int, workers: int) -> dict:
    if (out / "bar.json").is_file():
        return json.loads((out / "bar.json").read_text())
    if bar:
        res = check_bar(gait, out_dir=out, workers=workers, progress=False)
    else:
        gseed, layouts = gate_settings(seed)
        res = check_bar(
            gait, out_dir=out, seed=gseed, workers=workers, progress=False, bump_layouts=layouts
        )
    return res.to_dict()


def _brief(doc: dict) -> dict:
    items = {}
    for it in doc["items"]:
        key = it["item"].split()[0]
        items[key] = it.get("survival", it.get("mean_dx_m"))
    return {"items_passed": doc["items_passed"], "passed": doc["passed"], "items": items}


def main() -> None:
    """Gate (and bar) every candidate of the named stages; print rows, write JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root")
    ap.add_argument("--stages", nargs="+", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--bar", action="store_true", help="walk the bar too, not only the gate")
    ap.add_argument("--ranks", type=int, nargs="*", default=None,
                    help="only these re-test ranks (0: the stage's pick)")  # fmt: skip
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    recipe, seed, outcomes = stage_outcomes(a.root)
    root, out = Path(a.root), Path(a.out)
    table = []
    for k, o in enumerate(outcomes):
        if o.name not in a.stages:
            continue
        sel = json.loads((o.path / "selection.json").read_text())
        carried = outcomes[k - 1].learned if k else {}
        for r, cand in enumerate(sel["ranking"]):
            if a.ranks is not None and r not in a.ranks:
                continue
            oc = _as_candidate(o, cand, carried)
            gait = gait_from_dict(pick_gait(recipe, seed, [*outcomes[:k], oc], root), str(o.path))
            row = {"stage": o.name, "rank": r, "genome_id": cand["genome_id"],
                   "trials_up": cand["trials_up"], "mean_dx_m": cand["mean_dx_m"]}  # fmt: skip
            g = _walk(gait, out / o.name / f"c{r:02d}" / "gate", False, seed, a.workers)
            row["gate"] = _brief(g) | {"score": gate_score(g)}
            if a.bar:
                b = _walk(gait, out / o.name / f"c{r:02d}" / "bar", True, seed, a.workers)
                row["bar"] = _brief(b)
            print(json.dumps(row), flush=True)
            table.append(row)
    name = "candidates.json" if a.ranks is None else f"candidates_{'_'.join(a.stages)}.json"
    atomic_write_json(out / name, {"root": str(root), "seed": seed, "rows": table})


if __name__ == "__main__":
    main()
