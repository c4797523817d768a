"""Which closed loop breaks under actuator latency: a gait at 20 ms with its gains changed.

Walks one gait 10 x 20 s with 20 ms of latency (trial seed 4242, not the bar's 7001) with
its walking-balance gains as they are, halved, off, with the D gains off, and with the
waist pitch kp at 2 rad/rad.

Usage:
    python scripts/latency_gains.py GAIT [GAIT ...]
"""

from __future__ import annotations

import sys
from dataclasses import fields, replace

from marta import api
from marta.gait import load_gait

SEED = 4242
SKIP = ("limit_rad", "integral_limit")


def _scaled(balance, scale: float, only_d: bool = False):
    return replace(balance, **{
        f.name: getattr(balance, f.name) * (scale if not only_d or f.name.startswith("kd") else 1)
        for f in fields(balance) if f.name not in SKIP
    })  # fmt: skip


def main() -> None:
    """Print trials up and mean distance per variant and gait."""
    for src in sys.argv[1:]:
        g = load_gait(src)
        e, b = g.experiment, g.experiment.controller.balance
        _, ki, kd = e.controller.waist.gain("waist_pitch")
        variants = {
            "as learned": e,
            "balance x0.5": replace(e, controller=replace(e.controller, balance=_scaled(b, 0.5))),
            "balance off": replace(e, controller=replace(e.controller, balance=_scaled(b, 0.0))),
            "D gains off": replace(
                e, controller=replace(e.controller, balance=_scaled(b, 0.0, True))
            ),
            "waist kp 2": e.with_gains({"waist_pitch": (2.0, ki, kd)}),
        }
        for name, exp in variants.items():
            r = api.walk(g.with_experiment(exp), trials=10, seconds=20, seed=SEED,
                         latency_ms=20.0, say=None)  # fmt: skip
            up = sum(not t["fell"] for t in r.trials)
            print(f"{src}: {name}: {up}/10 up, dx {r.mean['dx_m']:.2f} m", flush=True)


if __name__ == "__main__":
    main()
