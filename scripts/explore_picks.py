"""The explore stage of recipe ``robust`` alone, per seed: what posture does its pick walk on?

Each seed's explore stage is run as the recipe runs it (the same stage seeds and restarts,
so the same picks as a full ``marta train --recipe robust --seed S``), into
``OUT/sS/``, and every attempt's pick is printed with the genes that set the posture
(hip pitch offset ``O_plvP``, knee offset ``O_knP`` [rad]) and the step (period ``T`` [s],
hip pitch amplitude ``A_plvP`` [rad]), its re-test and whether the stage accepted it.
The stage is today's (its ``restart_genes`` included, which can add attempts); a seed
whose ``OUT/sS/`` already holds a recipe is read, not run again, and ``--read DIR ...``
reads finished recipe directories instead (any recipe whose first stage is an explore
stage). Writes ``OUT/picks.json``.

``--bounds JSON`` narrows the explore stage's search box (the optimizer option ``bounds``,
`marta.config.TrainConfig.search_bounds`), e.g. ``'{"T": [0.4, 0.7]}'``: its random first
population is drawn inside it; ``--stages 2`` runs the walk stage after it as well (its
slow-basin restarts go back to fresh explore attempts, as in the recipe).

    python scripts/explore_picks.py --seeds 1 2 3 4 --out runs/explore --workers 2
    python scripts/explore_picks.py --read runs/recipe/robust_s4 --out runs/explore
    python scripts/explore_picks.py --seeds 1 2 --bounds '{"T": [0.4, 0.7]}' --out runs/eb
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

from marta.atomic import atomic_write_json
from marta.recipes import get_recipe, train_recipe
from marta.reporting.recipe import attempt_dirs

GENES = ("T", "A_plvP", "O_plvP", "O_knP")


def picks(root: Path) -> list[dict]:
    """Every explore attempt's pick in a recipe directory, with its verdict."""
    first = root / "stages" / "01-explore"
    verdicts = (
        json.loads((first / "attempts.json").read_text())
        if (first / "attempts.json").is_file()
        else None
    )
    out = []
    dirs = [p for p in attempt_dirs(first) if (p / "selection.json").is_file()]
    for k, path in enumerate(dirs):
        top = json.loads((path / "selection.json").read_text())["ranking"][0]
        accepted = verdicts["attempts"][k]["accepted"] if verdicts else k == len(dirs) - 1
        out.append({
            "dir": path.name, "accepted": accepted,
            "trials_up": top["trials_up"], "trials": top["trials"],
            "mean_dx_m": top["mean_dx_m"], "genome": top["genome"],
        })  # fmt: skip
    return out


def main(argv: list[str] | None = None) -> int:
    """Run or read each seed's explore stage; print the table, write picks.json."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="*", default=[])
    ap.add_argument("--read", type=Path, nargs="*", default=[], help="recipe directories")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--bounds", type=json.loads, default=None, help="JSON: gene -> [lo, hi]")
    ap.add_argument("--stages", type=int, choices=(1, 2), default=1)
    args = ap.parse_args(argv)
    robust = get_recipe("robust")
    first = robust.stages[0]
    if args.bounds is not None:
        first = replace(first, options={**first.options, "bounds": args.bounds})
    stages = (first, *robust.stages[1 : args.stages])
    explore_only = replace(robust, stages=stages, bar=False)
    roots = {}
    for seed in args.seeds:
        root = args.out / f"s{seed}"
        if not (root / "recipe.json").is_file():
            train_recipe(explore_only, root, seed=seed, workers=args.workers, progress=False,
                         report=False, say=lambda m: print(m, file=sys.stderr))  # fmt: skip
        roots[f"seed {seed}"] = root
    roots |= {str(d): d for d in args.read}
    doc = {}
    print("| recipe | attempt | accepted | re-test | " + " | ".join(GENES) + " |")
    print("|---|---|---|---|" + "---|" * len(GENES))
    for name, root in roots.items():
        doc[name] = picks(root)
        for p in doc[name]:
            g = p["genome"]
            print(f"| {name} | {p['dir']} | {'yes' if p['accepted'] else 'no'} | "
                  f"{p['trials_up']}/{p['trials']} up, {p['mean_dx_m']:.2f} m | "
                  + " | ".join(f"{g[n]:.3f}" for n in GENES) + " |")  # fmt: skip
    atomic_write_json(args.out / "picks.json", doc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
