#!/usr/bin/env bash
# The demo: the shipped gait walking, then a quick training run.
set -euo pipefail
M=.venv/bin/marta
mkdir -p runs
$M info
$M stand --seconds 5 --json
$M train --experiment EXP-05 --preset quick --out runs/demo --force
