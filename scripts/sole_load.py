"""Where a gait's soles carry their load: the lateral pad-load imbalance of each stance foot.

For every control step of ``--trials`` 20 s trials (``marta.walk``'s, seed ``--seed``) on
the flat floor and on the 5 mm bump layouts of ``--layouts``, each foot that carries more
than 20 N gives its imbalance (outer - inner pads) / (heel, mid and ball pads) [-1..1],
signed so that +1 is its outer edge; the script prints its percentiles and the fraction of
stance spent on one edge (|imbalance| > 0.8). The balance controller reads the pads anyway,
so this only records what the controller saw.

    python scripts/sole_load.py runs/recipe15/robust_s1/best.json --layouts 641 \
        --out runs/probe16/sole_load_s1.json
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import marta
from marta import scenes
from marta.atomic import atomic_write_json
from marta.control import decoupled

_IN, _OUT = (0, 2, 4), (1, 3, 5)  # robot.FOOT_PADS: heel, mid, ball, inner and outer


def main() -> None:
    """Walk each floor, record every stance foot's imbalance, summarise."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("gait")
    ap.add_argument("--layouts", nargs="*", type=int, default=[641])
    ap.add_argument("--trials", type=int, default=2)
    ap.add_argument("--seed", type=int, default=5252)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    seen: list[np.ndarray] = []
    act = decoupled.DecoupledController.act

    def recording(self, state, *args, **kwargs):  # type: ignore[no-untyped-def]
        seen.append(state.foot_force.copy())
        return act(self, state, *args, **kwargs)

    decoupled.DecoupledController.act = recording  # type: ignore[method-assign]
    out = Path(a.out)
    folder = out.with_suffix("")
    folder.mkdir(parents=True, exist_ok=True)
    floors: dict[str, dict] = {}
    for layout in [None, *a.layouts]:
        seen.clear()
        scene = None
        if layout is not None:
            scene = scenes.write_scene(scenes.bumps(5.0, layout), folder / f"b{layout}.xml")
        r = marta.walk(a.gait, trials=a.trials, seed=a.seed, seconds=20.0, scene=scene, say=None)
        f = np.array(seen)  # (steps, 2, 7)
        name = "flat" if layout is None else f"bumps {layout}"
        floors[name] = {"trials_up": r.trials_up, "trials": a.trials}
        for side, label in ((0, "left"), (1, "right")):
            pads = f[:, side, :]
            load = pads[:, :6].sum(axis=1)
            stance = load > 20.0
            e = pads[stance][:, _OUT].sum(axis=1) - pads[stance][:, _IN].sum(axis=1)
            e = e / load[stance]
            pct = np.percentile(e, [5, 25, 50, 75, 95]).round(2).tolist()
            edge = float((np.abs(e) > 0.8).mean())
            outer = float((e > 0.8).mean())
            floors[name][label] = {
                "stance_fraction": float(stance.mean()),
                "percentiles_5_25_50_75_95": pct,
                "one_edge_fraction": edge,
                "outer_edge_fraction": outer,
            }
            print(f"{name}, {label} foot: stance {stance.mean():.0%} of steps; imbalance "
                  f"(+1 outer) percentiles 5/25/50/75/95 {pct}; on one edge {edge:.0%} "
                  f"(outer {outer:.0%})")  # fmt: skip
    atomic_write_json(out, {"gait": a.gait, "seed": a.seed, "floors": floors})


if __name__ == "__main__":
    main()
