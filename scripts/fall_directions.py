"""Which way a gait falls on 5 mm bumps: the trunk's roll and pitch as it falls.

Walks ``--trials`` 20 s trials on each bump layout of ``--layouts``
(``marta.walk(gait, trials=N, seed=S, scene=..., log="all")``) and, for each
fall, records the chest IMU's roll and pitch at the fall [deg] and the feet's mean forward
speed over the last second [m/s]; a fall is "back" or "forward" when |pitch| > |roll|,
else "roll+" or "roll-".

    python scripts/fall_directions.py runs/recipe15/robust_s1/best.json --layouts 640-649 \
        --seed 5252 --out runs/probe16/falls_s1.json
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

import numpy as np

import marta
from marta import scenes
from marta.atomic import atomic_write_json

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bump_layouts import parse_layouts  # noqa: E402


def main() -> None:
    """Walk every layout's trials with logs and classify the falls."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("gait")
    ap.add_argument("--layouts", nargs="+", default=["640-649"], help="seeds or ranges a-b")
    ap.add_argument("--trials", type=int, default=4, help="per layout")
    ap.add_argument("--seed", type=int, default=5252)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    g = marta.load_gait(a.gait)
    out = Path(a.out)
    folder = out.with_suffix("")
    folder.mkdir(parents=True, exist_ok=True)
    rows = []
    for layout in parse_layouts(a.layouts):
        scene = folder / f"b{layout}.xml"
        scenes.write_scene(scenes.bumps(5.0, layout), scene)
        res = marta.walk(g, trials=a.trials, seconds=20.0, seed=a.seed, scene=scene, log="all",
                         say=None)  # fmt: skip
        assert res.logs is not None
        for i, (r, log) in enumerate(zip(res.trials, res.logs, strict=True)):
            if not r["fell"]:
                continue
            t, rpy, feet = log["t"], log["trunk_rpy"], log["foot_pos"]
            k = int(np.searchsorted(t, t[-1] - 1.0))
            vx = float((feet[-1, :, 0].mean() - feet[k, :, 0].mean()) / max(t[-1] - t[k], 1e-9))
            roll, pitch = float(np.degrees(rpy[-1, 0])), float(np.degrees(rpy[-1, 1]))
            if abs(pitch) > abs(roll):
                kind = "back" if pitch < 0 else "forward"
            else:
                kind = "roll+" if roll > 0 else "roll-"
            rows.append({"layout": layout, "trial": i, "time_s": r["time_s"], "dx_m": r["dx_m"],
                         "dy_m": r["dy_m"], "roll_deg": roll, "pitch_deg": pitch,
                         "feet_vx_last_1s": vx, "kind": kind})  # fmt: skip
            print(f"layout {layout} trial {i}: fell at {r['time_s']:.1f} s, {kind} "
                  f"(roll {roll:+.0f}, pitch {pitch:+.0f} deg; feet {vx:+.2f} m/s)")  # fmt: skip
    n = len(parse_layouts(a.layouts)) * a.trials
    kinds = Counter(r["kind"] for r in rows)
    print(f"{len(rows)}/{n} fell: " + ", ".join(f"{k} {v}" for k, v in sorted(kinds.items())))
    atomic_write_json(out, {"gait": a.gait, "seed": a.seed, "trials": n, "falls": rows,
                            "kinds": dict(kinds)})  # fmt: skip


if __name__ == "__main__":
    main()
