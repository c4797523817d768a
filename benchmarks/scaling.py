"""Evaluations/s of the process pool and of Ray for 1..N workers, and scaling efficiency.

    .venv/bin/python benchmarks/scaling.py [--workers N] [--backends process,ray] [--quick]

One fixed batch (the bench genome under different genome ids, one trial each, so every
genome costs the same and none falls) is timed on every backend and worker count, after a
warm-up that starts every worker. Efficiency = evals/s at N / (N x evals/s at 1). Wall-clock
based by nature: run it on an otherwise idle machine (the load average is printed).
"""

import argparse
import os

from marta.bench import machine, scaling


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--backends", default="process,ray")
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    before = machine()["loadavg_1_5_15"]
    res = scaling([b for b in a.backends.split(",") if b], a.workers, a.quick)
    print(f"load average before {before}, after {machine()['loadavg_1_5_15']}")
    for b, r in res.items():
        if "skipped" in r:
            print(f"{b}: skipped ({r['skipped']})")
            continue
        print(f"{b} (batch {r['batch']} genomes):")
        cpu = r.get("cpu_efficiency", {})
        for n, v in r["evals_per_s"].items():
            c = f"  per-CPU-second efficiency {cpu[n]:.3f}" if n in cpu else ""
            e = r["scaling_efficiency"][n]
            print(f"  {n} worker(s): {v:7.2f} evals/s  efficiency {e:.3f}{c}")


if __name__ == "__main__":
    main()
