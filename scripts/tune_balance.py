"""Tune the walking-balance gains (`control.balance`) of a gait on a set of floor conditions.

CMA-ES (marta.optim) over the eight balance gains and the waist pitch kp, the gait's genome
fixed. Each candidate walks every training condition (slopes, bumps, chest pushes, latency)
for a few seeded trials; its score is the mean fraction of the trial it stayed up plus a
little forward distance. The training seeds and scenes are distinct from the robustness
suite's (`marta robustness`: trial seeds 7001+, bump layouts 1000+), so the suite judges
the result on conditions it never saw.

Usage:
    python scripts/tune_balance.py --out results/balance/tune --generations 12 --workers 2
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

import marta
from marta import scenes
from marta.atomic import atomic_write_json
from marta.control.balance import GAIN_BOUNDS, BalanceConfig
from marta.optim import make_optimizer

#: Training conditions: name -> (scene maker or None, push (dir, N) or None, latency [ms]).
#: The flat floor is walked for 35 s too, and weighs as much as all others together: the
#: feedback must not cost the gait it balances (a first search without it lost 6/10 there).
FLAT_35S_WEIGHT = 9.0
CONDITIONS: dict[str, tuple] = {
    "flat": (None, None, 0.0),
    "flat_35s": (None, None, 0.0),
    "slope_up_3": (lambda: scenes.slope(3, "up"), None, 0.0),
    "slope_down_3": (lambda: scenes.slope(3, "down"), None, 0.0),
    "slope_left_3": (lambda: scenes.slope(3, "left"), None, 0.0),
    "bumps_5mm": (lambda: scenes.bumps(5, 501), None, 0.0),
    "push_+x_10N": (None, ("+x", 10.0), 0.0),
    "push_-x_10N": (None, ("-x", 10.0), 0.0),
    "push_+y_10N": (None, ("+y", 10.0), 0.0),
    "push_-y_10N": (None, ("-y", 10.0), 0.0),
    "latency_20ms": (None, None, 20.0),
}
PARAMS = (*GAIN_BOUNDS, "waist_pitch_kp")
BOUNDS = {**GAIN_BOUNDS, "waist_pitch_kp": (0.3, 4.0)}
TRIAL_SEED = 4242


def experiment_with(gait: marta.Gait, x: np.ndarray) -> marta.Gait:
    """The gait with balance gains and waist pitch kp from the parameter vector `x`."""
    p = dict(zip(PARAMS, map(float, x), strict=True))
    kp = p.pop("waist_pitch_kp")
    exp = gait.experiment
    exp = replace(exp, controller=replace(exp.controller, balance=BalanceConfig(**p)))
    ki, kd = dict(exp.controller.waist.gains)["waist_pitch"][1:]
    return gait.with_experiment(exp.with_gains({"waist_pitch": (kp, ki, kd)}))


def score(args: tuple) -> tuple[float, dict]:
    """Mean up-fraction (+ 0.02 x dx) of one candidate over every condition."""
    x, scene_dir, trials, seconds = args
    g = experiment_with(marta.load_gait("robust"), np.asarray(x))
    per = {}
    for name, (maker, push, lat) in CONDITIONS.items():
        kw: dict = {"latency_ms": lat}
        if maker is not None:
            kw["scene"] = Path(scene_dir) / f"{name}.xml"
        if push is not None:
            kw["push"] = marta.Push(push[1], push[0], at_s=8.0)
        length = 35.0 if name == "flat_35s" else seconds
        r = marta.walk(g, trials=trials, seconds=length, seed=TRIAL_SEED, say=None, **kw)
        up = float(np.mean([t["time_s"] for t in r.trials])) / length
        per[name] = (up, r.mean["trials_up"], r.mean["dx_m"], r.mean["abs_dy_m"])
    weights = {n: FLAT_35S_WEIGHT if n == "flat_35s" else 1.0 for n in per}
    # up-fraction, a little forward distance, and no drifting sideways
    terms = {n: u + 0.02 * max(0.0, dx) - 0.1 * dy for n, (u, _, dx, dy) in per.items()}
    s = float(sum(weights[n] * terms[n] for n in per) / sum(weights.values()))
    return s, per


def write_gait(params: dict[str, float], path: Path, a: argparse.Namespace) -> None:
    """The shipped genome with the tuned gains, as a self-describing gait file."""
    g = experiment_with(marta.load_gait("robust"), np.array([params[p] for p in PARAMS]))
    meta = dict(g.meta)
    meta["provenance"] = {
        "summary": "the shipped genome with walking-balance gains and waist pitch kp tuned by "
        "scripts/tune_balance.py (CMA-ES) on its training conditions",
        "command": "python scripts/tune_balance.py " + " ".join(f"--{k} {v}" for k, v in
                                                                vars(a).items()),
        "parent": "src/marta/data/robust_gait.json",
    }  # fmt: skip
    meta.pop("validation", None)
    meta.pop("fitness", None)  # the parent's figures, not this gait's
    marta.save_gait(replace(g, meta=meta), path)


def main() -> None:
    """Run the search; tune.json (best, history) is rewritten after every generation."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--generations", type=int, default=12)
    ap.add_argument("--population", type=int, default=10)
    ap.add_argument("--trials", type=int, default=2)
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--x0", help="a tune.json to start from (its best parameters)")
    ap.add_argument("--sigma0", type=float, default=0.15)
    a = ap.parse_args()
    out = Path(a.out)
    scene_dir = out / "scenes"
    for name, (maker, _, _) in CONDITIONS.items():
        if maker is not None:
            scenes.write_scene(maker(), scene_dir / f"{name}.xml")
    lo = np.array([BOUNDS[p][0] for p in PARAMS])
    hi = np.array([BOUNDS[p][1] for p in PARAMS])
    # Start from no feedback, the gait's own waist kp.
    kp0 = dict(marta.load_gait("robust").experiment.controller.waist.gains)["waist_pitch"][0]
    x0 = [0.0] * len(GAIN_BOUNDS) + [kp0]
    if a.x0:
        start = json.loads(Path(a.x0).read_text())["best"]["params"]
        x0 = [start[p] for p in PARAMS]
    opt = make_optimizer("cma", lo, hi, seed=a.seed, population=a.population,
                         generations=a.generations, x0=x0, sigma0=a.sigma0)  # fmt: skip
    history = []
    best: dict = {"score": -1.0}
    t0 = time.time()
    with ProcessPoolExecutor(a.workers, mp_context=mp.get_context("spawn")) as ex:
        gen = 0
        while not opt.stop():
            xs = opt.ask()
            res = list(ex.map(score, [(x, str(scene_dir), a.trials, a.seconds) for x in xs]))
            f = np.array([s for s, _ in res])
            opt.tell(xs, f)
            k = int(np.argmax(f))
            if f[k] > best["score"]:
                params = dict(zip(PARAMS, map(float, xs[k]), strict=True))
                best = {"score": float(f[k]), "params": params, "per_condition": res[k][1]}
            history.append({"generation": gen, "best": float(f.max()), "mean": float(f.mean()),
                            "wall_s": round(time.time() - t0, 1)})  # fmt: skip
            print(f"gen {gen}: best {f.max():.3f} mean {f.mean():.3f} "
                  f"(best so far {best['score']:.3f}) {time.time() - t0:.0f} s",
                  file=sys.stderr, flush=True)  # fmt: skip
            atomic_write_json(out / "tune.json", {"args": vars(a), "best": best,
                                                  "history": history})  # fmt: skip
            write_gait(best["params"], out / "gait.json", a)
            gen += 1
    print(json.dumps(best, indent=2))


if __name__ == "__main__":
    main()
