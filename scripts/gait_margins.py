"""How far a gait's robustness reaches: one perturbation factor at a time, and the ramp.

Each row runs ``--trials`` seeded 35 s trials (``rollout.trial_seed(--seed, 0, i)``, as
`marta walk --seed` does) of every gait under the experiment's perturbations with one factor
pushed beyond its training range (servo stiffness, friction, joint noise), or with another
damping-ramp length. Every gait meets the same trials. ``--rows cells`` instead narrows the
friction and servo ranges to six cells of the training box (its corners and edges).

    python scripts/gait_margins.py src/marta/data/robust_gait.json other.json \
        --experiment ROBUST --seed 1000 --out results/robust/margins.json
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from marta.atomic import atomic_write_json
from marta.control.tfs import load_genome
from marta.experiments import Experiment, get_experiment
from marta.rollout import run_trial, trial_seed
from marta.sim import Simulator

#: (label, perturbation overrides, ramp cycles or None)
ROWS: tuple[tuple[str, dict, int | None], ...] = (
    ("as trained", {}, None),
    ("servo kp x0.6", {"servo_gain_range": (0.6, 0.6)}, None),
    ("servo kp x0.75", {"servo_gain_range": (0.75, 0.75)}, None),
    ("servo kp x1.3", {"servo_gain_range": (1.3, 1.3)}, None),
    ("servo kp x1.6", {"servo_gain_range": (1.6, 1.6)}, None),
    ("friction x0.5", {"friction_range": (0.5, 0.5)}, None),
    ("friction x1.5", {"friction_range": (1.5, 1.5)}, None),
    ("joint noise 0.04 rad", {"joint_noise_rad": 0.04}, None),
    ("ramp 4 cycles", {}, 4),
    ("ramp 12 cycles", {}, 12),
    ("ramp 16 cycles", {}, 16),
)

#: Cells of ROBUST's box: friction x servo stiffness ranges narrowed to one corner or edge.
CELLS: tuple[tuple[str, dict, int | None], ...] = tuple(
    (
        f"friction {f[0]}-{f[1]}, kp {g[0]}-{g[1]}",
        {"friction_range": f, "servo_gain_range": g},
        None,
    )
    for f in ((0.7, 0.75), (1.0, 1.0), (1.25, 1.3))
    for g in ((0.85, 0.9), (1.1, 1.15))
)
ROW_SETS = {"margins": ROWS, "cells": CELLS}


def variant(exp: Experiment, overrides: dict, ramp: int | None) -> Experiment:
    """The experiment with one factor changed."""
    out = replace(exp, perturbation=replace(exp.perturbation, **overrides))
    if ramp is not None:
        out = replace(out, controller=replace(out.controller, ramp_cycles=ramp))
    return out


def main() -> None:
    """Command-line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("gaits", nargs="+", type=Path)
    ap.add_argument("--experiment", default="ROBUST")
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--seconds", type=float, default=35.0)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--rows", choices=sorted(ROW_SETS), default="margins")
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    base = get_experiment(a.experiment)
    genomes = {str(p): load_genome(p) for p in a.gaits}
    table = []
    for label, overrides, ramp in ROW_SETS[a.rows]:
        exp = variant(base, overrides, ramp)
        sim = Simulator(exp.sim_config())
        row = {"row": label}
        for name, g in genomes.items():
            rs = [
                run_trial(exp, g, trial_seed(a.seed, 0, i), a.seconds, sim=sim)
                for i in range(a.trials)
            ]
            row[name] = {
                "trials_up": sum(not r.fell for r in rs),
                "mean_dx_m": float(np.mean([r.dx_m for r in rs])),
                "mean_time_s": float(np.mean([r.time_s for r in rs])),
            }
        table.append(row)
        cells = "  ".join(
            f"{row[n]['trials_up']:2d}/{a.trials} {row[n]['mean_dx_m']:5.2f} m" for n in genomes
        )
        print(f"{label:22s} {cells}", flush=True)
    atomic_write_json(
        a.out,
        {
            "command": " ".join(sys.argv),
            "experiment": a.experiment,
            "rows_set": a.rows,
            "gaits": list(genomes),
            "trials": a.trials,
            "seconds": a.seconds,
            "seed": a.seed,
            "rows": table,
        },
    )


if __name__ == "__main__":
    main()
