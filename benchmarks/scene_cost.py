"""What a bump layout costs per physics step, and where in MuJoCo's pipeline.

    .venv/bin/python benchmarks/scene_cost.py [--steps 2000] [--experiment ROBUST-U]

Builds the experiment's trial scenes as the training workers do (the flat floor, then its
bump layouts) and steps each from `home` with the home targets held, timing ``mj_step``
per physics step and reading MuJoCo's own per-stage timers (``MjData.timer``). A bump
layout is ~1,300 static box geoms; static geoms still have their world poses computed and
are swept by the broad phase on every step, which is where their cost shows. The ratio
of each scene to the flat floor is measured in this one run.
"""

from __future__ import annotations

import argparse
import math
import time

import mujoco

from marta.evaluation import EvalSpec
from marta.evaluation.base import worker_simulator
from marta.experiments import get_experiment

STAGES = ("POS_KINEMATICS", "COL_BROAD", "COL_NARROW", "CONSTRAINT")


def main() -> None:
    """Print per-step cost and its pipeline stages for each distinct scene."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--experiment", default="ROBUST-U")
    ap.add_argument("--rounds", type=int, default=5)
    a = ap.parse_args()
    exp = get_experiment(a.experiment)
    spec = EvalSpec.make(exp, "FF5", trials=4, seconds=20.0, run_seed=1)
    sims, labels = [], []
    for i in range(spec.trials):
        cond = exp.condition(i)
        label = (
            "flat floor" if cond is None or cond.scene is None else repr(cond.to_dict()["scene"])
        )
        if label not in labels:
            labels.append(label)
            sims.append(worker_simulator(spec, cond))
    # Interleaved rounds, the fastest of each kept: a busy machine only ever slows a round.
    best = [math.inf] * len(sims)
    stages = [[0.0] * len(STAGES) for _ in sims]
    for _ in range(a.rounds):
        for k, sim in enumerate(sims):
            m = sim.model
            d = mujoco.MjData(m)
            mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
            d.ctrl[:] = sim.home_targets
            t0 = time.perf_counter()
            for _ in range(a.steps):
                mujoco.mj_step(m, d)
            us = (time.perf_counter() - t0) / a.steps * 1e6
            if us < best[k]:
                best[k] = us
                for j, name in enumerate(STAGES):
                    t = d.timer[int(getattr(mujoco.mjtTimer, f"mjTIMER_{name}"))]
                    stages[k][j] = t.duration / max(t.number, 1) * 1e6
    print("| scene | geoms | µs per physics step | × flat | " + " | ".join(STAGES) + " |")
    print("|---" * (4 + len(STAGES)) + "|")
    for k, sim in enumerate(sims):
        parts = " | ".join(f"{v:.1f}" for v in stages[k])
        ratio = best[k] / best[0]
        print(f"| {labels[k]} | {sim.model.ngeom} | {best[k]:.1f} | {ratio:.2f} | {parts} |")


if __name__ == "__main__":
    main()
