"""The thesis GA, the GA with Deb's real-valued operators and CMA-ES on 9-D test functions.

    .venv/bin/python benchmarks/ga_operators.py [--seeds 10] [--budget 2000] [--out FILE]

Each method maximises the negated sphere, Rastrigin and Rosenbrock functions in
[-5.12, 5.12]^9 (the box has the TFS genome's 9 genes; the optimizers see only bounds),
stopping before a batch would exceed the evaluation budget, over seeds 0..N-1:

* ga-thesis: one-point crossover 0.9, uniform per-gene mutation 0.3, population 100,
  sigma truncation, pReplacement 0.8 (the thesis's GA, §6.4.1);
* ga-sbx-pm: the same GA with SBX crossover (eta_c 15) and polynomial mutation (eta_m 20)
  at p_mutation 1/9;
* cma-pop100: CMA-ES with the GA's population (what `marta train --optimizer cma` used
  before it defaulted to pycma's);
* cma-default: CMA-ES with pycma's default population, 4 + floor(3 ln 9) = 10.

It prints, per function and method, the median and range (min..max over seeds) of the final
best function value (lower is better; every minimum is 0) and writes everything, per-seed
values included, as JSON with --out. Deterministic: the seeds fix every result.
"""

import argparse
import json
import platform
import time
from pathlib import Path
from typing import Any

import cma
import numpy as np

from marta.optim import make_optimizer, run_optimizer
from marta.optim.cmaes import default_population

DIM = 9
LOWER = np.full(DIM, -5.12)
UPPER = np.full(DIM, 5.12)


def sphere(x: np.ndarray) -> np.ndarray:
    return np.sum(x**2, axis=1)


def rastrigin(x: np.ndarray) -> np.ndarray:
    return 10.0 * x.shape[1] + np.sum(x**2 - 10.0 * np.cos(2.0 * np.pi * x), axis=1)


def rosenbrock(x: np.ndarray) -> np.ndarray:
    return np.sum(100.0 * (x[:, 1:] - x[:, :-1] ** 2) ** 2 + (1.0 - x[:, :-1]) ** 2, axis=1)


FUNCTIONS = {"sphere": sphere, "rastrigin": rastrigin, "rosenbrock": rosenbrock}

GA_THESIS = {"population": 100, "p_mutation": 0.3}
METHODS: dict[str, tuple[str, dict[str, object]]] = {
    "ga-thesis": ("ga", GA_THESIS | {"crossover": "one_point", "mutation": "per_gene"}),
    "ga-sbx-pm": (
        "ga",
        GA_THESIS | {"crossover": "sbx", "mutation": "polynomial", "p_mutation": 1 / DIM},
    ),
    "cma-pop100": ("cma", {"population": 100}),
    "cma-default": ("cma", {"population": default_population(DIM)}),
}


def run(method: str, function: str, seed: int, budget: int) -> tuple[float, int]:
    """Final best function value and evaluations used, for one method, function and seed."""
    name, options = METHODS[method]
    f = FUNCTIONS[function]
    opt = make_optimizer(name, LOWER, UPPER, seed, generations=10 * budget, **options)
    result = run_optimizer(opt, lambda g: -f(g), max_evaluations=budget)
    return -result.best_fitness, result.evaluations


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10, help="seeds 0..N-1 per method")
    ap.add_argument("--budget", type=int, default=2000, help="evaluations per run")
    ap.add_argument("--out", type=Path, default=None, help="write the results as JSON here")
    a = ap.parse_args()
    t0 = time.perf_counter()
    results: dict[str, dict[str, dict[str, Any]]] = {}
    for function in FUNCTIONS:
        results[function] = {}
        for method in METHODS:
            runs = [run(method, function, seed, a.budget) for seed in range(a.seeds)]
            best = [r[0] for r in runs]
            results[function][method] = {
                "median": float(np.median(best)),
                "min": float(np.min(best)),
                "max": float(np.max(best)),
                "evaluations": sorted({r[1] for r in runs}),
                "best_per_seed": best,
            }
    wall = time.perf_counter() - t0

    print(f"final best f (lower is better; minimum 0), {a.seeds} seeds, budget {a.budget}")
    print(f"{'function':11s} {'method':12s} {'evals':>6s} {'median':>11s}  range")
    for function, by_method in results.items():
        for method, r in by_method.items():
            evals = "/".join(str(e) for e in r["evaluations"])
            print(
                f"{function:11s} {method:12s} {evals:>6s} {r['median']:11.4g}  "
                f"{r['min']:.4g} .. {r['max']:.4g}"
            )
    print(f"{wall:.1f} s")
    if a.out is not None:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        doc = {
            "benchmark": "benchmarks/ga_operators.py",
            "dim": DIM,
            "bounds": [float(LOWER[0]), float(UPPER[0])],
            "budget": a.budget,
            "seeds": list(range(a.seeds)),
            "value": "final best function value, minimised (the optimizers maximise -f)",
            "methods": {m: {"optimizer": n, "options": o} for m, (n, o) in METHODS.items()},
            "results": results,
            "versions": {
                "numpy": np.__version__,
                "cma": cma.__version__,
                "python": platform.python_version(),
            },
            "wall_seconds": round(wall, 1),
        }
        text = json.dumps(doc, indent=1, allow_nan=False)
        a.out.write_text(text + "\n")
        print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
