"""CMA-ES from a learned gait under ROBUST-M's 15 trial conditions, the swing clearance on.

``tune`` starts from GAIT with its balance gains, ``swing_lift`` set to LIFT [rad] and the
floor feed-forward off, and learns the genome with the balance gains, the waist pitch kp and
the swing clearance (``all,swing``) for 20 generations of 15 trials (sigma0 0.008): what
recipe robust's tune stage does, from a chosen gait instead of a recipe's pick.
``harden`` starts from a run's best genome and learned gains and goes on for 8 generations
of 30 trials (every condition twice; sigma0 0.005), learning the floor feed-forward too: the
recipe's harden stage.

    python scripts/swing_train.py tune from-scratch 0.07 runs/swing/fs1 --seed 41
    python scripts/swing_train.py harden runs/swing/fs1 runs/swing/fs1h --seed 43
"""

from __future__ import annotations

import argparse
from dataclasses import replace

from marta import api
from marta.experiments import MIXED_CONDITIONS


def main() -> None:
    """Train one run directory."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="mode", required=True)
    t = sub.add_parser("tune")
    t.add_argument("gait")
    t.add_argument("lift", type=float)
    t.add_argument("out")
    h = sub.add_parser("harden")
    h.add_argument("gait")
    h.add_argument("out")
    for p in (t, h):
        p.add_argument("--seed", type=int, required=True)
        p.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    g = api._as_gait(a.gait)
    e = g.experiment
    if a.mode == "tune":
        bal = replace(e.controller.balance, swing_lift=a.lift, floor_pitch=0.0, floor_tau_s=0.3)
        e = replace(e, controller=replace(e.controller, balance=bal))
        gens, trials, sigma0, learn = 20, 15, 0.008, ("all", "swing")
    else:
        gens, trials, sigma0, learn = 8, 30, 0.005, ("all", "swing", "floor")
    e = replace(
        e,
        name="ROBUST-M",
        description="ROBUST-M's trials with the swing clearance (scripts/swing_train.py)",
        conditions=MIXED_CONDITIONS,
        trials=len(MIXED_CONDITIONS),
        seconds=20.0,
        fitness="FF5",
    )
    r = api.train(
        e, a.out, optimizer="cma", fitness="FF5", generations=gens, trials=trials,
        seconds=20.0, seed=a.seed, init_genome=list(g.genome), sigma0=sigma0, learn=learn,
        workers=a.workers,
    )  # fmt: skip
    print(r.summary())


if __name__ == "__main__":
    main()
