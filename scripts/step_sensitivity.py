"""How far CMA-ES may step from a pick: the fitness of Gaussian samples around it.

Scores a gait's genome (optionally extended by learned gains, `Experiment.learn`) under an
experiment's trials, then ten samples at each normalised step size sigma (a fraction of
every coordinate's range, as CMA-ES's ``sigma0``). All candidates meet the same trials
(genome id 0), so the spread is the landscape's, not the trials'.

Usage:
    python scripts/step_sensitivity.py GAIT EXPERIMENT LEARN SIGMAS
    python scripts/step_sensitivity.py runs/recipe/robust_s1/best.json ROBUST-D all 0.005,0.01,0.02
    python scripts/step_sensitivity.py runs/recipe/robust_s1/best.json ROBUST-D "" 0.01,0.02
"""

from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np

from marta.evaluation import EvalSpec, make_evaluator
from marta.experiments import get_experiment, parse_learn
from marta.gait import load_gait

SAMPLES = 10
TRIAL_SEED = 77
SAMPLE_SEED = 0


def main() -> None:
    """Print the pick's fitness and the samples' mean, median and best per sigma."""
    if len(sys.argv) != 5:
        raise SystemExit(__doc__)
    gait = load_gait(sys.argv[1])
    exp = replace(get_experiment(sys.argv[2]), learn=parse_learn(sys.argv[3] or None))
    x0 = exp.extend(gait.genome)
    lo, hi = exp.search_bounds()
    rng = np.random.default_rng(SAMPLE_SEED)
    spec = EvalSpec.make(exp, "FF5", exp.trials, exp.seconds, TRIAL_SEED)
    with make_evaluator(spec, "process", 2) as ev:
        r0 = ev.evaluate([0], x0[None])[0]
        up = sum(not t["fell"] for t in r0.trials)
        print(f"pick: fitness {r0.fitness:.1f}, {up}/{exp.trials} up ({len(x0)}-D)", flush=True)
        for sigma in map(float, sys.argv[4].split(",")):
            x = x0 + sigma * (hi - lo) * rng.standard_normal((SAMPLES, len(x0)))
            f = [r.fitness for r in ev.evaluate([0] * SAMPLES, np.clip(x, lo, hi))]
            print(f"sigma {sigma:g}: mean {np.mean(f):.1f}, median {np.median(f):.1f}, "
                  f"best {max(f):.1f}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
