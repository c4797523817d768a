#!/usr/bin/env bash
# Issue 15, the study: which search finds a walker from a uniformly random population?
# ROBUST-B (the recipe's controller), FF5, 2 trials x 20 s per genome, ~1000 evaluations,
# seeds 1-3, no --init-genome anywhere. Runs land in runs/explore/ (git-ignored); the summary
# (scripts/explore_summary.py) goes to results/explore/.
# Usage: scripts/explore_study.sh METHOD... [-- WORKERS]   (METHOD: ga, map-elites, cma, ga-sbx)
#   run two shells with one method list each to use two cores.
set -u
M=.venv/bin/marta
W=1
methods=()
while [ $# -gt 0 ]; do
  if [ "$1" = "--" ]; then W=$2; shift 2; continue; fi
  methods+=("$1"); shift
done
mkdir -p runs/explore
args() {
  case $1 in
    ga) echo "--optimizer ga --population 40 --generations 30" ;;
    map-elites) echo "--optimizer map-elites --population 40 --generations 24" ;;
    cma) echo "--optimizer cma --generations 99" ;;  # pycma's default popsize (10)
    ga-sbx) echo "--optimizer ga --population 40 --generations 30 --crossover sbx --mutation polynomial --p-mutation 0.111" ;;
  esac
}
for m in "${methods[@]}"; do
  for s in 1 2 3; do
    out=runs/explore/${m}_s$s
    [ -f "$out/status.json" ] && grep -q complete "$out/status.json" && continue
    if [ -f "$out/checkpoint.json" ]; then
      $M resume "$out" --quiet --workers "$W" > "$out.json" 2> "$out.log"
    else
      # shellcheck disable=SC2046
      $M train --experiment ROBUST-B $(args "$m") --trials 2 --seconds 20 --seed "$s" \
        --workers "$W" --quiet --out "$out" > "$out.json" 2> "$out.log"
    fi
    echo "$(date +%T) done $out ($?)" >&2
  done
done
