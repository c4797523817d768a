"""Test the thesis's hypothesis: the waist DOFs make more TFS waveforms stable (issue 8, item 2).

1. Draw N genomes uniformly within Table 6's bounds (fixed seed). For each of EXP-01..05,
   the fraction that stay up >= 15 s (one seeded trial each, the arm's perturbations), with
   Wilson 95 % confidence intervals.
2. Around a good gait: M neighbours, each gene multiplied by a uniform factor in
   [0.9, 1.1] (±10 % of its value; ``--perturb range`` uses ±10 % of its Table 6 range
   instead), clipped to the bounds; the same fraction per arm.

Usage:
    python scripts/hypothesis_test.py --out results/hypothesis [--n 1000] [--neighbours 300]
        [--gait src/marta/data/robust_gait.json] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from marta.config import resolve
from marta.control.tfs import LOWER, UPPER, load_genome
from marta.evaluation import make_evaluator

ARMS = ("EXP-01", "EXP-02", "EXP-03", "EXP-04", "EXP-05")


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


def survival(
    arm: str, genomes: np.ndarray, seconds: float, seed: int, workers: int, label: str
) -> dict:
    """Fraction of `genomes` that stay up `seconds` in one seeded trial of `arm`."""
    spec = resolve(arm, fitness="FF5", trials=1, seconds=seconds, seed=seed).spec()
    bar = tqdm(total=len(genomes), desc=f"{label} {arm}", file=sys.stderr, mininterval=1)
    with make_evaluator(spec, "process", workers, progress=bar.update) as ev:
        res = ev.evaluate(list(range(len(genomes))), genomes)
    bar.close()
    up = [r.trials[0]["time_s"] >= seconds and not r.trials[0]["fell"] for r in res]
    k, n = int(sum(up)), len(up)
    lo, hi = wilson(k, n)
    return {
        "arm": arm,
        "up": k,
        "n": n,
        "fraction": k / n,
        "ci95": [lo, hi],
        "mean_time_s": float(np.mean([r.trials[0]["time_s"] for r in res])),
    }


def main() -> int:
    """Run both parts of the test and write hypothesis.json/.md."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True)
    p.add_argument("--n", type=int, default=1000)
    p.add_argument("--neighbours", type=int, default=300)
    p.add_argument("--gait", default=None, help="genome JSON of the good gait")
    p.add_argument("--seconds", type=float, default=15.0)
    p.add_argument("--seed", type=int, default=2026)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--perturb", choices=("value", "range"), default="value")
    a = p.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(a.seed)
    uniform = rng.uniform(LOWER, UPPER, (a.n, len(LOWER)))
    t0 = time.time()
    result = {
        "command": " ".join(sys.argv),
        "seed": a.seed,
        "seconds": a.seconds,
        "uniform": [survival(arm, uniform, a.seconds, a.seed, a.workers, "uniform") for arm in ARMS]
        if a.n
        else [],
    }
    if a.gait:
        g = load_genome(a.gait)
        u = rng.uniform(-0.1, 0.1, (a.neighbours, len(g)))
        step = u * (UPPER - LOWER) if a.perturb == "range" else u * np.abs(g)
        nb = np.clip(g + step, LOWER, UPPER)
        result["gait"] = a.gait
        result["perturb"] = a.perturb
        result["neighbours"] = [
            survival(arm, nb, a.seconds, a.seed + 1, a.workers, "±10%") for arm in ARMS
        ]
    result["wall_s"] = round(time.time() - t0, 1)
    (out / "hypothesis.json").write_text(json.dumps(result, indent=2) + "\n")

    def cell(s: dict) -> str:
        lo, hi = s["ci95"]
        return (
            f" {s['up']}/{s['n']} ({100 * s['fraction']:.1f} %) | {100 * lo:.1f}–{100 * hi:.1f} % |"
        )

    parts = [
        (k, t)
        for k, t in (("uniform", "uniform: up ≥ 15 s"), ("neighbours", "±10 % neighbours"))
        if result.get(k)
    ]
    lines = [
        "| arm |" + "".join(f" {t} | 95 % CI |" for _, t in parts),
        "|---|" + "---|---|" * len(parts),
    ]
    for i, arm in enumerate(ARMS):
        lines.append(f"| {arm} |" + "".join(cell(result[k][i]) for k, _ in parts))
    (out / "hypothesis.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
