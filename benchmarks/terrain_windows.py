"""Bump layouts stepped whole against in terrain windows: the same trials, and their cost.

    .venv/bin/python benchmarks/terrain_windows.py GAIT.json [--experiment ROBUST-O]
        [--trials 3] [--rounds 3] [--seconds 20]

Walks `GAIT.json`'s genome (a gait file, or a run's ``best.json``; its learned gains are
not used) on every bump layout of the experiment, `--trials` seeded trials each, once in a
`Simulator` that steps the whole scene (``windows=False``) and once in one that steps
terrain windows (`marta.sim.windows`), in interleaved rounds; the first round compiles the
windows and is not timed. Checks that every trial's logged time series and figures are
identical both ways, and prints the fastest round's wall time per layout and the ratio,
measured in this one run.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from marta.control.tfs import GENE_NAMES
from marta.experiments import get_experiment
from marta.rollout import run_trial, trial_seed, trial_stratum
from marta.scenes import write_scene
from marta.sim import Simulator


def main() -> None:
    """Print whole-scene and windowed wall time per bump layout; fail on any difference."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("gait")
    ap.add_argument("--experiment", default="ROBUST-O")
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=20.0)
    a = ap.parse_args()
    genome = json.loads(Path(a.gait).read_text())["genome"]
    genes = np.array([float(genome[k]) for k in GENE_NAMES])
    exp = get_experiment(a.experiment)
    tmp = Path(tempfile.mkdtemp(prefix="marta-windows-"))
    rows = []
    for i in range(exp.trials):
        cond = exp.condition(i)
        if cond is None or cond.scene is None or dict(cond.scene).get("kind") != "bumps":
            continue
        path = write_scene(cond.scene_text() or "", tmp / f"trial{i}.xml")
        cfg = exp.sim_config(cond.latency_ms / 1000.0)
        sims = (Simulator(cfg, path, windows=False), Simulator(cfg, path))
        push = cond.push_tuple()
        best = [math.inf, math.inf]
        dx = []
        for rnd in range(a.rounds + 1):
            for k, sim in enumerate(sims):
                t0 = time.perf_counter()
                out = []
                for g in range(a.trials):
                    seed = trial_seed(1, g, i)
                    st = trial_stratum(1, g, i, exp.trials)
                    out.append(run_trial(exp, genes, seed, a.seconds, sim=sim, stratum=st,
                                         log=rnd == 0, push=push))  # fmt: skip
                wall = time.perf_counter() - t0
                if rnd == 0:
                    dx.append(out)
                else:
                    best[k] = min(best[k], wall)
        for r0, r1 in zip(dx[0], dx[1], strict=True):
            assert r0.log is not None and r1.log is not None
            same = r0.to_dict() == r1.to_dict() and all(
                np.array_equal(r0.log[n], r1.log[n]) for n in r0.log
            )
            if not same:
                raise SystemExit(f"trial {i}: windows changed a trial (seed {r0.seed})")
        win = sims[1]._windows
        kept = "" if win is None else f"{np.mean([w.model.ngeom for w in win._cache.values()]):.0f}"
        label = f"bumps seed {dict(cond.scene)['seed']}" + (
            f", latency {cond.latency_ms:g} ms" if cond.latency_ms else ""
        )
        mean_dx = np.mean([r.dx_m for r in dx[0]])
        rows.append((label, sims[0].model.ngeom, kept, mean_dx, best[0], best[1]))
    print(f"{a.trials} trials x {a.seconds:g} s per layout, fastest of {a.rounds} rounds; "
          "every trial identical both ways")  # fmt: skip
    print("| layout | geoms, whole | geoms per window (mean) | mean dx [m] | whole [s] | "
          "windows [s] | × |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for label, n, kept, mdx, w0, w1 in rows:
        print(f"| {label} | {n} | {kept} | {mdx:.2f} | {w0:.2f} | {w1:.2f} | {w0 / w1:.2f} |")
    t0, t1 = sum(r[4] for r in rows), sum(r[5] for r in rows)
    print(f"| all | | | | {t0:.2f} | {t1:.2f} | {t0 / t1:.2f} |")


if __name__ == "__main__":
    main()
