"""The floor feed-forward (`BalanceConfig.floor_pitch`), chosen off the bar, judged on it.

``choose``: walks a gait 10 x 20 s (trial seed 4242) on 2.5 and 3.5 deg slopes uphill, 3.5
deg downhill, the flat floor and the training bump layout 501, for each floor_pitch in
{0, -0.3, -0.6, -1.0} (filter time constant `TAU_S`). ``bar``: the bar of ``marta
robustness --bar`` (seed 7001, 3 deg slopes, bump layout 1000) without and with the chosen
gain, for each gait given. Writes OUT/floor.json (and OUT/<gait><gain>/bar.json).

Usage:
    python scripts/floor_feedforward.py choose GAIT
    python scripts/floor_feedforward.py bar OUT GAIT [GAIT ...]
"""

from __future__ import annotations

import sys
import tempfile
from dataclasses import replace
from pathlib import Path

from marta import api, scenes
from marta.atomic import atomic_write_json
from marta.gait import Gait, load_gait
from marta.robustness import DEFAULT_SEED, check_bar

TAU_S = 2.0
CHOSEN = -0.6
CHOOSE_SEED = 4242
GAINS = (0.0, -0.3, -0.6, -1.0)


def with_floor(gait: Gait, gain: float) -> Gait:
    """The gait with the floor feed-forward gain `gain` on its ankles' pitch."""
    e = gait.experiment
    b = replace(e.controller.balance, floor_pitch=gain, floor_tau_s=TAU_S)
    return gait.with_experiment(replace(e, controller=replace(e.controller, balance=b)))


def choose(src: str) -> None:
    """Print trials up per gain and training condition."""
    gait = load_gait(src)
    d = Path(tempfile.mkdtemp(prefix="marta-floor-"))
    conds = {
        "up 2.5": scenes.write_scene(scenes.slope(2.5, "up"), d / "u25.xml"),
        "up 3.5": scenes.write_scene(scenes.slope(3.5, "up"), d / "u35.xml"),
        "down 3.5": scenes.write_scene(scenes.slope(3.5, "down"), d / "d35.xml"),
        "flat": None,
        "bumps 501": scenes.write_scene(scenes.bumps(5.0, 501), d / "b501.xml"),
    }
    for gain in GAINS:
        for name, scene in conds.items():
            r = api.walk(with_floor(gait, gain), trials=10, seconds=20, seed=CHOOSE_SEED,
                         scene=scene, say=None)  # fmt: skip
            up = sum(not t["fell"] for t in r.trials)
            print(f"floor_pitch {gain:+.1f}, {name}: {up}/10 up, dx {r.mean['dx_m']:.2f} m",
                  flush=True)  # fmt: skip


def _label(src: str) -> str:
    """A directory name for a gait: its run directory's name, or the file's stem."""
    p = Path(src)
    return p.parent.name if p.name == "best.json" else p.stem


def bar(out: Path, srcs: list[str]) -> None:
    """The bar without and with `CHOSEN`, per gait."""
    rows = []
    for src in srcs:
        gait = load_gait(src)
        for gain in (0.0, CHOSEN):
            res = check_bar(with_floor(gait, gain), out_dir=out / f"{_label(src)}{gain:+.1f}",
                            trials=10, seed=DEFAULT_SEED, workers=2, progress=False)  # fmt: skip
            rows.append({"gait": src, "floor_pitch": gain, "bar": res.to_dict()})
            print(f"{src}, floor_pitch {gain:+.1f}: {res.summary()}", flush=True)
    atomic_write_json(out / "floor.json", {"tau_s": TAU_S, "rows": rows})


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "choose":
        choose(sys.argv[2])
    elif len(sys.argv) >= 4 and sys.argv[1] == "bar":
        bar(Path(sys.argv[2]), sys.argv[3:])
    else:
        raise SystemExit(__doc__)
