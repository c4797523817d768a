"""Summarise `marta train --recipe` directories: cost per stage, the first walker, the bar.

For each recipe directory: the explore attempts it took, the evaluations and wall time up
to the first walker (an evaluation up in every trial with a mean dx of at least ``--dx``
metres, counted over every attempt of the first stage, in stage order: explore attempts that
a refused walk pick asked for count before the walk attempts), each stage's evaluations and
wall time (over all its attempts), the pick's re-test (of the attempt that went on), and the
bar's items. It prints a markdown table, writes ``summary.json`` and copies each recipe's
small result files (recipe.json, best.json, bar.json) into ``--out/<dir name>/``.

    python scripts/recipe_summary.py runs/recipe/robust_s*/ --out results/recipe
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from explore_summary import first_walker  # noqa: E402

from marta.atomic import atomic_write_json  # noqa: E402
from marta.reporting.recipe import attempt_dirs  # noqa: E402
from marta.rundir import CONFIG, HISTORY, RunDir  # noqa: E402


def summarise(root: Path, dx_min: float) -> dict:
    """One recipe directory's figures."""
    doc = json.loads((root / "recipe.json").read_text())
    stages = []
    offset_ev, offset_wall = 0, 0.0
    walker = None
    for spec, rel in zip(doc["recipe"]["stages"], doc["stage_dirs"], strict=True):
        first = root / rel
        dirs = attempt_dirs(first)
        ev = 0
        wall = 0.0
        # A stage interrupted before its first generation has a config but no history yet.
        done = [d for d in dirs if (d / CONFIG).is_file() and (d / HISTORY).is_file()]
        for d in done:
            run = RunDir.read(d)
            n = int(run.n_evaluations or 0)
            w = float(run.history["wall_seconds"][-1]) if len(run.history["wall_seconds"]) else 0.0
            if walker is None:
                hit = first_walker(d, dx_min)["first_walker"]
                if hit:
                    walker = {"evaluations": offset_ev + ev + hit["evaluations"],
                              "wall_s": offset_wall + wall + hit["wall_s"],
                              "stage": spec["name"], "dx_m": hit["dx_m"]}  # fmt: skip
            # The re-test's, the scan's, the polish's and the gate's cost (the polish's
            # and the gate's trials walk one genome, not counted as evaluations, like the
            # bar's).
            for extra in ("selection.json", "scan.json", "polish.json", "gate.json"):
                if (d / extra).is_file():
                    doc_x = json.loads((d / extra).read_text())
                    n += int(doc_x.get("evaluations", 0))
                    w += float(doc_x["wall_seconds"])
            ev += n
            wall += w
        # The attempt that went on (recipes.ATTEMPTS): out of restarts, the nearest.
        went = done[-1] if done else None
        if done and (first / "attempts.json").is_file():
            went = done[json.loads((first / "attempts.json").read_text())["chosen"]]
        pick = None
        if went is not None and (went / "selection.json").is_file():
            rank = 0  # the gate may have chosen another candidate (Stage.gate_top)
            if (went / "gate.json").is_file():
                rank = json.loads((went / "gate.json").read_text()).get("candidate", 0)
            top = json.loads((went / "selection.json").read_text())["ranking"][rank]
            pick = {k: top[k] for k in ("trials_up", "trials", "mean_dx_m", "mean_time_s")}
        scan = None
        if went is not None and (went / "scan.json").is_file():
            scan = json.loads((went / "scan.json").read_text())
            scan = {"chosen": scan["chosen"], "candidates": scan["candidates"]}
        gate = None
        if went is not None and (went / "gate.json").is_file():
            g = json.loads((went / "gate.json").read_text())
            gate = {"items_passed": g["items_passed"], "items": len(g["items"]),
                    "passed": g["passed"]}  # fmt: skip
        polish = None
        if went is not None and (went / "polish.json").is_file():
            pd = json.loads((went / "polish.json").read_text())
            row = pd["combinations"][pd["chosen"]]
            polish = {**row["multipliers"], **row.get("set", {})}
        stages.append({"name": spec["name"], "attempts": len(done), "evaluations": ev,
                       "wall_s": wall, "pick_retest": pick,
                       **({"scan": scan} if scan else {}),
                       **({"polish": polish} if polish else {}),
                       **({"gate": gate} if gate else {})})  # fmt: skip
        offset_ev += ev
        offset_wall += wall
    bar_file = root / "bar" / "bar.json"
    bar = json.loads(bar_file.read_text()) if bar_file.is_file() else None
    status = json.loads((root / "status.json").read_text())
    return {
        "dir": str(root),
        "seed": doc["seed"],
        "state": status["state"],
        "stages": stages,
        "evaluations": offset_ev,
        "wall_s": offset_wall,
        "first_walker": walker,
        "bar": bar,
    }


def main() -> None:
    """Command-line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("recipes", nargs="+", type=Path)
    ap.add_argument("--dx", type=float, default=1.0, help="least mean dx of a walker [m]")
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    rows = [summarise(p, a.dx) for p in a.recipes]
    names = [s["name"] for s in rows[0]["stages"]]
    print("| seed | state | explore attempts | first walker: evaluations, wall | "
          + " | ".join(f"{n}: evaluations, wall" for n in names)
          + " | final pick re-test | bar items passed | flat 35 s |")  # fmt: skip
    print("|" + "---|" * (7 + len(names)))
    for r in rows:
        w = r["first_walker"]
        walker = f"{w['evaluations']}, {w['wall_s'] / 60:.1f} min" if w else "none"
        cells = [f"{s['evaluations']}, {s['wall_s'] / 60:.1f} min" for s in r["stages"]]
        last = r["stages"][-1]["pick_retest"]
        pick = (
            f"{last['trials_up']}/{last['trials']} up, {last['mean_dx_m']:.2f} m" if last else "-"
        )
        bar = r["bar"]
        items = f"{bar['items_passed']}/{len(bar['items'])}" if bar else "-"
        flat = bar["items"][-1] if bar else None
        flat_s = (f"{flat['trials_up']}/{flat['trials']} up, {flat['mean_dx_m']:.2f} m"
                  if flat else "-")  # fmt: skip
        print(f"| {r['seed']} | {r['state']} | {r['stages'][0]['attempts']} | {walker} | "
              + " | ".join(cells) + f" | {pick} | {items} | {flat_s} |")  # fmt: skip
    a.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(a.out / "summary.json", {"dx_min_m": a.dx, "recipes": rows})
    for r in rows:
        root = Path(r["dir"])
        dest = a.out / root.name
        dest.mkdir(exist_ok=True)
        for name in ("recipe.json", "best.json", "bar/bar.json", "figures/comparison.json"):
            if (root / name).is_file():
                shutil.copyfile(root / name, dest / Path(name).name)


if __name__ == "__main__":
    main()
