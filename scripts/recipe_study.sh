#!/usr/bin/env bash
# Issue 15, the recipe study: `marta train --recipe robust` from random, seeds given, into
# runs/recipe/robust_s<seed>/ (git-ignored), resumed where a run was interrupted; then
# `marta report` for each. Usage: scripts/recipe_study.sh [WORKERS] SEED...
set -u
M=.venv/bin/marta
W=${1:-2}; shift
mkdir -p runs/recipe
for s in "$@"; do
  out=runs/recipe/robust_s$s
  if [ -f "$out/status.json" ] && grep -q '"complete"' "$out/status.json"; then :
  elif [ -f "$out/recipe.json" ]; then
    $M resume "$out" --workers "$W" --quiet --json > "$out.json" 2> "$out.log"
  else
    $M train --recipe robust --seed "$s" --workers "$W" --quiet --json --out "$out" > "$out.json" 2> "$out.log"
  fi
  echo "$(date +%T) done $out ($?)" >&2
done
