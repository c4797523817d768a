"""Ablation of the walking-balance feedback on the acceptance conditions (held-out seeds).

Each variant of the balance gait (data/balance_gait.json) walks the conditions of the
"Balance while walking" bar: 3 deg slopes in four directions, 5 mm bumps, 10 N x 0.1 s
chest pushes at t = 8 s in four directions, 20 ms latency, the elliptic cone with impratio
10, and the flat floor; N trials x S s each, with the robustness suite's trial seed and bump
layout (never used in tuning). Prints a markdown table and writes JSON.

With ``--gait G`` it ablates that gait's own feedback instead: as learned, then without each
part (ankle feedback, stepping, the floor feed-forward, the swing clearance), with none of
it, and with the waist fixed.

Usage:
    python scripts/balance_ablation.py --out results/balance/ablation.json
    python scripts/balance_ablation.py --gait robust-n --out results/robust_n/ablation.json
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import marta
from marta import scenes
from marta.atomic import atomic_write_json
from marta.robustness import BUMP_LAYOUT_SEED

CONDITIONS: dict[str, dict] = {
    "flat": {},
    "slope up 3°": {"scene": ("slope_up_3", lambda: scenes.slope(3, "up"))},
    "slope down 3°": {"scene": ("slope_down_3", lambda: scenes.slope(3, "down"))},
    "slope left 3°": {"scene": ("slope_left_3", lambda: scenes.slope(3, "left"))},
    "slope right 3°": {"scene": ("slope_right_3", lambda: scenes.slope(3, "right"))},
    "bumps 5 mm": {"scene": ("bumps_5", lambda: scenes.bumps(5, BUMP_LAYOUT_SEED))},
    "push +x 10 N": {"push": ("+x", 10.0)},
    "push -x 10 N": {"push": ("-x", 10.0)},
    "push +y 10 N": {"push": ("+y", 10.0)},
    "push -y 10 N": {"push": ("-y", 10.0)},
    "latency 20 ms": {"latency": 20.0},
    "elliptic, impratio 10": {"scene": ("elliptic", lambda: scenes.contact("elliptic", 10.0))},
}
ANKLE = ("kp_pitch", "kd_pitch", "ki_pitch", "kp_roll", "kd_roll", "ki_roll")
STEP = ("step_pitch", "step_roll")


def variants() -> dict[str, marta.Gait]:
    """The balance gait with parts of its feedback switched off."""
    b = marta.load_gait("balance")
    bal = b.experiment.controller.balance
    shipped = marta.load_gait("robust")

    def with_balance(**zero: float) -> marta.Gait:
        c = replace(b.experiment.controller, balance=replace(bal, **zero))
        return b.with_experiment(replace(b.experiment, controller=c))

    kp0 = shipped.experiment.controller.waist.gain("waist_pitch")
    fixed_waist = replace(
        b.experiment.controller.waist,
        modes=tuple((j, "fixed") for j, _ in b.experiment.controller.waist.modes),
    )
    return {
        "open-loop legs (the shipped gait)": shipped,
        "ankle feedback only": with_balance(**{k: 0.0 for k in STEP}),
        "stepping feedback only": with_balance(**{k: 0.0 for k in ANKLE}),
        "all feedback, shipped waist kp": b.with_experiment(
            b.experiment.with_gains({"waist_pitch": kp0})
        ),
        "all feedback (ROBUST-B)": b,
        "all feedback, waist fixed": b.with_experiment(
            replace(b.experiment, controller=replace(b.experiment.controller, waist=fixed_waist))
        ),
        "waist tuning alone (no feedback)": shipped.with_experiment(
            shipped.experiment.with_gains(
                {"waist_pitch": b.experiment.controller.waist.gain("waist_pitch")}
            )
        ),
    }


FLOOR = ("floor_pitch", "floor_roll")
SWING = ("swing_lift", "swing_toe")


def variants_of(gait: marta.Gait) -> dict[str, marta.Gait]:
    """`gait` with each part of its feedback switched off, and with its waist fixed."""
    bal = gait.experiment.controller.balance

    def without(*names: str) -> marta.Gait:
        c = replace(gait.experiment.controller, balance=replace(bal, **dict.fromkeys(names, 0.0)))
        return gait.with_experiment(replace(gait.experiment, controller=c))

    waist = gait.experiment.controller.waist
    fixed = replace(waist, modes=tuple((j, "fixed") for j, _ in waist.modes))
    return {
        "as learned (all feedback)": gait,
        "no ankle feedback": without(*ANKLE),
        "no stepping feedback": without(*STEP),
        "no floor feed-forward": without(*FLOOR),
        "no swing clearance": without(*SWING),
        "open-loop legs (no feedback at all)": without(*ANKLE, *STEP, *FLOOR, *SWING),
        "waist fixed": gait.with_experiment(
            replace(gait.experiment, controller=replace(gait.experiment.controller, waist=fixed))
        ),
    }


def cell(args: tuple) -> tuple[str, str, int, float]:
    """Trials up and mean dx of one variant in one condition."""
    vname, cname, gait_dict, scene_dir, trials, seconds, seed = args
    from marta.gait import gait_from_dict

    g = gait_from_dict(gait_dict)
    c = CONDITIONS[cname]
    kw: dict = {}
    if "scene" in c:
        kw["scene"] = Path(scene_dir) / f"{c['scene'][0]}.xml"
    if "push" in c:
        kw["push"] = marta.Push(c["push"][1], c["push"][0], at_s=8.0)
    if "latency" in c:
        kw["latency_ms"] = c["latency"]
    r = marta.walk(g, trials=trials, seconds=seconds, seed=seed, say=None, **kw)
    return vname, cname, int(r.mean["trials_up"]), float(r.mean["dx_m"])


def main() -> None:
    """Run every variant in every condition; print the table, write the JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--seed", type=int, default=7001)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--gait", default=None, help="ablate this gait's feedback (name or file)")
    a = ap.parse_args()
    out = Path(a.out)
    scene_dir = out.parent / "ablation_scenes"
    for c in CONDITIONS.values():
        if "scene" in c:
            scenes.write_scene(c["scene"][1](), scene_dir / f"{c['scene'][0]}.xml")
    vs = variants() if a.gait is None else variants_of(marta.load_gait(a.gait))
    jobs = [(v, c, g.to_dict(), str(scene_dir), a.trials, a.seconds, a.seed)
            for v, g in vs.items() for c in CONDITIONS]  # fmt: skip
    with ProcessPoolExecutor(a.workers, mp_context=mp.get_context("spawn")) as ex:
        res = list(ex.map(cell, jobs))
    table = {v: {} for v in vs}
    for v, c, up, dx in res:
        table[v][c] = {"trials_up": up, "mean_dx_m": dx}
    atomic_write_json(out, {"args": vars(a), "table": table})
    names = list(CONDITIONS)
    print("| variant | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(names))
    for v, row in table.items():
        cells = [f"{row[c]['trials_up']}/{a.trials}" for c in names]
        print(f"| {v} | " + " | ".join(cells) + " |")
    print(f"({a.trials} trials x {a.seconds:g} s, seed {a.seed})", file=sys.stderr)


if __name__ == "__main__":
    main()
