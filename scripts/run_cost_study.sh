#!/usr/bin/env bash
# Optimization cost and GA vs CMA-ES at equal budgets (issue 8, items 3-4): EXP-05 with FF5,
# uniformly random start (no hand-picked genome), 3 seeds each, ~1000 evaluations per run
# (GA: 40 + 30 x 32 = 1000; CMA-ES: 16 x 63 = 1008), 3 trials x 35 s.
# Usage: scripts/run_cost_study.sh [ga|cma|all] [WORKERS]
#   (run "ga" and "cma" in two shells to use two cores; then "summary")
set -u
WHICH=${1:-all}
W=${2:-1}
M=.venv/bin/marta
mkdir -p results/cost
opts() { if [ "$1" = ga ]; then echo "--population 40 --generations 30"; else echo "--population 16 --generations 63"; fi; }
gens() { if [ "$1" = ga ]; then echo 30; else echo 63; fi; }
for opt in ga cma; do
  [ "$WHICH" = all ] || [ "$WHICH" = "$opt" ] || continue
  for s in 1 2 3; do
    out=results/cost/${opt}_s$s
    [ -f "$out/status.json" ] && grep -q complete "$out/status.json" && continue
    if [ -f "$out/checkpoint.json" ]; then
      $M resume "$out" --generations "$(gens $opt)" --quiet --workers "$W" > "$out.json" 2> "$out.log"
    else
      # shellcheck disable=SC2046
      $M train --experiment EXP-05 --fitness FF5 --optimizer $opt $(opts $opt) --trials 3 \
        --seconds 35 --seed $s --workers "$W" --quiet --out "$out" > "$out.json" 2> "$out.log"
    fi
    echo "$(date +%T) done $out" >&2
  done
done
if [ "$WHICH" = all ] || [ "$WHICH" = summary ]; then
  .venv/bin/python scripts/optimization_cost.py results/cost/ga_s*/ results/cost/cma_s*/ --out results/cost
fi
