r"""The bar against evaluations: walk every stage's pick of recipe runs through the bar.

A recipe checks the bar only on its final pick. This script walks the pick each stage had
(`marta.recipes.stage_outcomes`, `pick_gait`) through the same bar (`check_bar`, seed
7001, the recipe's trials per item) and records, per seed and stage, the evaluations and
wall time spent up to that pick, the items passed and whether the whole bar passed. The
final stage's bar is the recipe's own ``bar/bar.json`` when it is there (the same gait, the
same trials). Nothing here feeds back into training: the bar stays held out.

It writes ``--out/curve.json`` (every row), ``--out/curve.png`` (items passed against
evaluations per seed, and the fraction of seeds whose pick passes the bar against
evaluations) and prints a markdown table. Bar scenes and per-stage bar files go to
``--work`` (git-ignored by default), each with the gait it walked (``gait.json``): a cached
bar is reused only for that same gait.

    python scripts/recipe_bar_curve.py runs/recipe5/robust_s1 runs/recipe5/robust_s2 \
        runs/recipe5/robust_s3 --out results/recipe/robust-ff7
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from marta.atomic import atomic_write_json
from marta.errors import MartaInputError
from marta.gait import gait_from_dict
from marta.recipes import BAR_DIR, POLISH, pick_gait, stage_outcomes
from marta.robustness import DEFAULT_SEED as BAR_SEED
from marta.robustness import check_bar
from marta.rundir import read_json_object


def _walks(doc: dict) -> dict:
    """What of a gait file decides how it walks, as it reads back from JSON.

    All but its provenance and re-test figures: a recipe's gate adds to its provenance.
    """
    return json.loads(
        json.dumps({k: v for k, v in doc.items() if k not in ("provenance", "retest")})
    )


def _fail(item: dict) -> str:
    """A failed bar item in a few words: its survival, or the flat floor's figures."""
    if "survival" in item:
        name = item["item"].split(" (")[0]
        per = item.get("per_variant") or {}
        if len(per) > 1:
            worst = min(per, key=per.__getitem__)
            return f"{name} {item['survival']:.0%} ({worst})"
        return f"{name} {item['survival']:.0%}"
    return f"flat {item['trials_up']}/{item['trials']} up, {item['mean_dx_m']:.2f} m"


def curve(root: Path, work: Path, workers: int | None) -> list[dict]:
    """One recipe directory's rows: one per finished stage."""
    recipe, seed, outcomes = stage_outcomes(root)
    rows, evals, wall = [], 0, 0.0
    for k, o in enumerate(outcomes):
        evals += o.evaluations
        wall += o.wall_seconds + (float(o.gate["wall_seconds"]) if o.gate else 0.0)
        if (o.path / POLISH).is_file():  # the polish's walks, like the gate's, are in its file
            wall += float(read_json_object(o.path / POLISH)["wall_seconds"])
        gait = pick_gait(recipe, seed, outcomes[: k + 1], root)
        own = root / BAR_DIR / "bar.json"
        if own.is_file() and _walks(read_json_object(root / "best.json")) == _walks(gait):
            bar, source = read_json_object(own), str(own)
        else:
            out = work / root.name / f"{k + 1:02d}-{o.name}"
            cached, walked = out / "bar.json", out / "gait.json"
            # A cached bar counts only for the gait it walked: directories of different
            # runs share a name (runs/recipe9/robust_s1, runs/recipe10/robust_s1).
            if (
                cached.is_file()
                and walked.is_file()
                and _walks(read_json_object(walked)) == _walks(gait)
            ):
                bar = read_json_object(cached)
            else:
                print(f"{root.name}: the bar on stage {k + 1} ({o.name})'s pick", file=sys.stderr)
                bar = check_bar(
                    gait_from_dict(gait, f"{root}:{o.name}"),
                    out_dir=out,
                    trials=recipe.bar_trials,
                    seed=BAR_SEED,
                    workers=workers,
                    progress=False,
                ).to_dict()
                atomic_write_json(walked, gait)
            source = str(cached)
        rows.append(
            {
                "dir": str(root),
                "seed": seed,
                "stage": k + 1,
                "name": o.name,
                "evaluations": evals,
                "wall_s": wall,
                "items_passed": bar["items_passed"],
                "items": len(bar["items"]),
                "passed": bool(bar["passed"]),
                "fails": [_fail(it) for it in bar["items"] if not it["passed"]],
                "gate": None
                if o.gate is None
                else {
                    "items_passed": o.gate["items_passed"],
                    "passed": o.gate["passed"],
                    "fails": [_fail(it) for it in o.gate["items"] if not it["passed"]],
                },  # fmt: skip
                "bar": source,
            }
        )
    return rows


def plot(rows: list[dict], path: Path) -> None:
    """Items passed per seed, and the fraction of seeds passing, against evaluations."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    seeds = sorted({r["seed"] for r in rows})
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6))
    # Each seed's line a little above the last: stages of a fixed budget give seeds the same
    # evaluation counts, and two seeds with the same items would hide one another.
    shift = 0.12 if len(seeds) > 1 else 0.0
    for j, s in enumerate(seeds):
        rs = [r for r in rows if r["seed"] == s]
        dy = shift * (j - (len(seeds) - 1) / 2)
        a.step([0] + [r["evaluations"] for r in rs], [dy] + [r["items_passed"] + dy for r in rs],
               where="post", marker="os^Dv<>"[j % 7], label=f"seed {s}")  # fmt: skip
    a.axhline(6, color="k", lw=0.8, ls="--")
    offset = " (seeds offset slightly)" if shift else ""
    a.set(xlabel="evaluations (all stages)", ylabel=f"bar items passed (of 6){offset}",
          title="each stage's pick on the bar")  # fmt: skip
    a.legend()
    first = []  # evaluations at which each seed's pick first passes the bar
    for s in seeds:
        hit = [r["evaluations"] for r in rows if r["seed"] == s and r["passed"]]
        first.append(min(hit) if hit else None)
    xmax = max(r["evaluations"] for r in rows)
    xs = sorted({0, xmax, *(f for f in first if f is not None)})
    frac = [sum(1 for f in first if f is not None and f <= x) / len(seeds) for x in xs]
    b.step(xs, frac, where="post")
    b.set(xlabel="evaluations (all stages)", ylabel="fraction of seeds passing the bar",
          ylim=(-0.05, 1.05), title=f"{len(seeds)} seeds from random")  # fmt: skip
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Command line; returns the exit code (2: bad input)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dirs", nargs="+", type=Path, help="recipe directories")
    ap.add_argument("--out", type=Path, required=True, help="where curve.json/png go")
    ap.add_argument("--work", type=Path, default=Path("runs/bar_curve"),
                    help="per-stage bar files and scenes")  # fmt: skip
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args(argv)
    try:
        rows = [r for d in args.dirs for r in curve(d, args.work, args.workers)]
    except MartaInputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(args.out / "curve.json", {"rows": rows, "bar_seed": BAR_SEED})
    plot(rows, args.out / "curve.png")
    print("| seed | stage | evaluations | wall [min] | gate items | bar items | fails |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        fails = "; ".join(r["fails"]) or "none"
        gate = "-" if r["gate"] is None else f"{r['gate']['items_passed']}/{r['items']}"
        print(f"| {r['seed']} | {r['stage']} {r['name']} | {r['evaluations']} | "
              f"{r['wall_s'] / 60:.1f} | {gate} | {r['items_passed']}/{r['items']} | "
              f"{fails} |")  # fmt: skip
    print(json.dumps({"out": str(args.out)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
