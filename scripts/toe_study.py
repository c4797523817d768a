"""The toe joint (thesis future work): one gait's bar with its toes driven, compliant or free.

For each mode of `marta.sim.TOE_MODES` the gait walks the bar of `marta robustness --bar`
(10 held-out trials per item, seed 7001) with only its toe servos changed: "driven" holds
the toe at its target (what every gait was trained with), "compliant" scales the toe
servos' stiffness by `TOE_COMPLIANT_SCALE`, "free" sets it to 0. Writes OUT/toe_study.json
and each mode's bar.json under OUT/<mode>/.

Usage:
    python scripts/toe_study.py GAIT OUT [--workers 2]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from marta.atomic import atomic_write_json
from marta.gait import load_gait
from marta.robustness import DEFAULT_SEED, check_bar
from marta.sim import TOE_MODES


def main() -> None:
    """Walk the bar once per toe mode."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("gait")
    ap.add_argument("out")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    gait = load_gait(args.gait)
    out = Path(args.out)
    rows = []
    for mode in TOE_MODES:
        g = gait.with_experiment(replace(gait.experiment, toe=mode))
        res = check_bar(g, out_dir=out / mode, trials=10, seed=DEFAULT_SEED,
                        workers=args.workers, progress=False)  # fmt: skip
        d = res.to_dict()
        rows.append(
            {
                "toe": mode,
                "items_passed": d["items_passed"],
                "items": {i["item"]: i.get("survival", i.get("passed")) for i in d["items"]},
                "flat": next(i for i in d["items"] if i["item"].startswith("flat")),
            }
        )
        print(f"toe {mode}: {res.summary()}", flush=True)
    atomic_write_json(out / "toe_study.json", {"gait": args.gait, "seed": DEFAULT_SEED,
                                               "modes": rows})  # fmt: skip
    print(json.dumps([(r["toe"], r["items_passed"]) for r in rows]))


if __name__ == "__main__":
    main()
