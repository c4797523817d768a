"""Start a recipe directory that reuses the finished stages of an earlier one.

When a recipe gains a stage at its end, its earlier stages are unchanged: same stage
definitions, seeds and starts, hence bit-identical runs (DESIGN.md §5). This script makes
``NEW`` as ``marta train --recipe NAME --seed S --out NEW`` would, then copies the stage
directories of ``OLD`` (restarts included) for as long as each one's stage definition and
resolved ``config.json`` match the current recipe's exactly (the config hash that
``marta resume`` checks), and stops at the first that does not. ``marta resume NEW`` then
runs only what is left. Stage wall times stay as recorded, so the recipe's wall time is the
sum over its stages either way.

``--stages N`` reuses at most the first N stages: for a code change that alters what the
later stages compute while their definitions stay the same (RESULTS §17).

Usage:
    python scripts/recipe_reuse.py runs/recipe/robust_s1 runs/recipe2/robust_s1 [--stages N]
    marta resume runs/recipe2/robust_s1 --workers 2
"""

from __future__ import annotations

import argparse
import shutil
import sys
from dataclasses import replace
from pathlib import Path

from marta.atomic import atomic_write_json
from marta.config import TrainConfig
from marta.errors import MartaInputError
from marta.recipes import (
    GATE,
    GATE_DIR,
    POLISH,
    POLISH_DIR,
    RECIPE,
    SCAN,
    Stage,
    _outcome,
    _stage_done,
    get_recipe,
    recipe_doc,
    stage_config,
    stage_dir,
    stage_seed,
)
from marta.rundir import CONFIG, read_json_object


def main(old: Path, new: Path, most: int | None = None) -> int:
    """Make `new` from `old`'s reusable stages (at most `most`); returns the exit code."""
    doc = read_json_object(old / RECIPE)
    recipe = get_recipe(doc["recipe"]["name"])
    seed = int(doc["seed"])
    old_stages = doc["recipe"]["stages"]
    if new.exists():
        raise MartaInputError(f"{new} exists; choose a new directory")
    new.mkdir(parents=True)
    atomic_write_json(new / RECIPE, recipe_doc(recipe, seed, new))
    pick, carried = None, {}
    for i, st in enumerate(recipe.stages):
        if i >= len(old_stages) or (most is not None and i >= most):
            break
        # The polish and the gate walk after the stage's training and leave it as it was:
        # a stage that only gained (or lost) them is reused, and resume walks them. The
        # restart tests decide only which attempts run: each one's config is checked below.
        after = {"gate": st.gate, "gate_top": st.gate_top, "polish": st.polish,
                 "polish_values": st.polish_values, "polish_trials": st.polish_trials,
                 "max_restarts": st.max_restarts, "restart_min_up": st.restart_min_up,
                 "restart_min_dx_m": st.restart_min_dx_m, "restart_from": st.restart_from,
                 "restart_min_period_s": st.restart_min_period_s,
                 "restart_genes": st.restart_genes}  # fmt: skip
        if replace(Stage.from_dict(old_stages[i]), **after) != st:
            print(f"stage {i + 1} ({st.name}): definition changed; not reused")
            break
        outcome = None
        for attempt in range(st.max_restarts + 1):
            if attempt and i and st.restart_from == "first":
                # Its restart starts from a fresh first stage's pick, whose attempts this
                # script does not follow: resume trains them and this stage's rest.
                print(f"stage {i + 1} ({st.name}) restarts from a fresh stage 1; its "
                      f"attempts from {attempt + 1} on are not reused")  # fmt: skip
                break
            src, dst = stage_dir(old, i, st, attempt), stage_dir(new, i, st, attempt)
            if not _stage_done(st, src):
                break
            start = carried
            if st.scan and (src / SCAN).is_file():  # the scan chose the learned gains' start
                start = {**carried, **read_json_object(src / SCAN)["chosen"]}
            want = stage_config(st, stage_seed(seed, i, 0, attempt), pick, start)
            have = TrainConfig.from_dict(read_json_object(src / CONFIG))
            if want.result_hash() != have.result_hash():
                print(f"{src}: its config differs from the current stage's; not reused")
                break
            # Not the old directory's gate or polish: walked again under the current recipe.
            shutil.copytree(
                src, dst, ignore=shutil.ignore_patterns(GATE, GATE_DIR, POLISH, POLISH_DIR)
            )
            print(f"reused {src} -> {dst}")
            outcome = _outcome(i, st, dst, carried)
            if st.accepts(outcome):
                break
        if outcome is None:
            break
        if not st.accepts(outcome):
            # Refused under the current tests: resume restarts it (from "first": a fresh
            # explore stage), so no later stage's start is known here.
            print(f"stage {i + 1} ({st.name}): its last reused attempt is refused; the "
                  "stages after it are not reused")  # fmt: skip
            break
        pick, carried = outcome.pick, outcome.learned
        if st.polishes or st.gate_top > 1:
            # Its pick is the polish's or the gate's, known only once resume walks them.
            print(f"stage {i + 1} ({st.name}) polishes or gates several candidates; the "
                  "stages after it are not reused")  # fmt: skip
            break
    print(f"now: marta resume {new}")
    return 0


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path, help="the earlier recipe directory")
    ap.add_argument("new", type=Path, help="the recipe directory to make")
    ap.add_argument("--stages", type=int, default=None, help="reuse at most this many stages")
    a = ap.parse_args()
    if a.stages is not None and a.stages < 0:
        ap.error(f"--stages = {a.stages} must be >= 0")
    try:
        raise SystemExit(main(a.old, a.new, a.stages))
    except MartaInputError as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None
