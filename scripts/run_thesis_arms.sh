#!/usr/bin/env bash
# The thesis's arms (issue 8, item 1) with the thesis's GA settings (population 100,
# pReplacement 0.8, pCrossover 0.9, pMutation 0.3, roulette on sigma-truncated fitness,
# 3 trials x 35 s) and a reduced budget of GENERATIONS generations (thesis: 80).
# Compared arms share seeds; EXP-01 and EXP-05 run 3 seeds each.
# Usage: scripts/run_thesis_arms.sh [GENERATIONS] [WORKERS]
set -u
G=${1:-30}
W=${2:-1}
M=.venv/bin/marta
mkdir -p results/thesis
run() {  # name experiment seed [extra args]
  local name=$1 exp=$2 seed=$3; shift 3
  local out=results/thesis/$name
  # done when complete with G generations after the initial population (G + 1 history rows)
  if [ -f "$out/status.json" ] && grep -q complete "$out/status.json" \
     && [ "$(($(wc -l < "$out/history.csv") - 2))" -ge "$G" ]; then return; fi
  if [ -f "$out/checkpoint.json" ]; then
    $M resume "$out" --generations "$G" --quiet --workers "$W" > "$out.json" 2> "$out.log"
  else
    $M train --experiment "$exp" --population 100 --generations "$G" --trials 3 \
      --seconds 35 --seed "$seed" --workers "$W" --quiet --out "$out" "$@" > "$out.json" 2> "$out.log"
  fi
  echo "$(date +%T) done $name" >&2
}
run EXP-05_s100 EXP-05 100 --fitness FF4
run EXP-01_s100 EXP-01 100 --fitness FF4
run EXP-02_s100 EXP-02 100 --fitness FF4
run EXP-03_s100 EXP-03 100 --fitness FF4
run EXP-04_s100 EXP-04 100 --fitness FF4
run EXP-05_s101 EXP-05 101 --fitness FF4
run EXP-01_s101 EXP-01 101 --fitness FF4
run EXP-05_s102 EXP-05 102 --fitness FF4
run EXP-01_s102 EXP-01 102 --fitness FF4
run FF1_s100 EXP-05 100 --fitness FF1
run FF2_s100 EXP-05 100 --fitness FF2
run FF3_s100 EXP-05 100 --fitness FF3
run ANK-02_s100 ANK-02 100 --fitness FF4
run ANK-03_s100 ANK-03 100 --fitness FF4
run FINAL_s100 FINAL 100 --fitness FF4
