"""Largest 0.1 s chest push the standing robot survives, fixed vs PID waist (issue 3).

Bisection on the push force [N] per direction; the robot must stay up 6 s after the push.

Usage: python scripts/push_test.py [--gains FILE] [--out results/push.json]
"""

from __future__ import annotations

import argparse
import json
import sys

from marta.experiments import get_experiment, load_gains_file
from marta.rollout import run_trial


def survives(exp, force: float, axis: int, sign: float) -> bool:
    """Whether the robot stays up after a push of `force` N along `axis`."""
    vec = [0.0, 0.0, 0.0]
    vec[axis] = sign * force
    return not run_trial(exp, None, 0, 8.0, push=(2.0, tuple(vec), 0.1)).fell


def largest_push(exp, axis: int, sign: float, hi: float = 200.0, tol: float = 0.5) -> float:
    """Bisection for the largest survivable push [N]."""
    lo = 0.0
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if survives(exp, mid, axis, sign) else (lo, mid)
    return round(lo, 1)


def main() -> int:
    """Print (and optionally save) the table of largest pushes."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--gains", default=None)
    p.add_argument("--out", default=None)
    a = p.parse_args()
    arms = {"fixed": get_experiment("EXP-01"), "pid (Table 7)": get_experiment("EXP-05")}
    if a.gains:
        arms["pid (tuned)"] = get_experiment("EXP-05").with_gains(load_gains_file(a.gains))
    res = {}
    for name, exp in arms.items():
        res[name] = {
            d: largest_push(exp, ax, s)
            for d, ax, s in (
                ("forward (+x)", 0, 1.0),
                ("backward (-x)", 0, -1.0),
                ("left (+y)", 1, 1.0),
            )
        }
        print(name, res[name], file=sys.stderr)
    print(json.dumps(res, indent=2))
    if a.out:
        with open(a.out, "w") as f:
            json.dump({"command": " ".join(sys.argv), "largest_push_n": res}, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
