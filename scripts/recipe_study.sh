#!/usr/bin/env bash
# Issue 15, the recipe study: `marta train --recipe RECIPE` from random, seeds given, into
# runs/recipe/<RECIPE>_s<seed>/ (git-ignored), resumed where a run was interrupted.
# Usage: scripts/recipe_study.sh RECIPE WORKERS SEED...
set -u
M=.venv/bin/marta
R=$1; W=$2; shift 2
mkdir -p runs/recipe
for s in "$@"; do
  out=runs/recipe/${R}_s$s
  if [ -f "$out/status.json" ] && grep -q '"complete"' "$out/status.json"; then :
  elif [ -f "$out/recipe.json" ]; then
    $M resume "$out" --workers "$W" --quiet --json > "$out.json" 2> "$out.log"
  else
    $M train --recipe "$R" --seed "$s" --workers "$W" --quiet --json --out "$out" > "$out.json" 2> "$out.log"
  fi
  echo "$(date +%T) done $out ($?)" >&2
done
