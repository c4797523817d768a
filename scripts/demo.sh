#!/usr/bin/env bash
# make demo: the shipped gait walks (JSON + MP4), then a quick GA training and its report.
# Everything lands in runs/demo/ (git-ignored). About 2-4 minutes on 2 cores.
set -euo pipefail
M=.venv/bin/marta
OUT=runs/demo
mkdir -p "$OUT"
echo "== the robot"
$M info --json | .venv/bin/python -c "import json,sys; d=json.load(sys.stdin); print(f\"{d['dof']} DOF, {d['mass_kg']} kg, {d['height_m']} m, feet {d['foot']['length_m']} x {d['foot']['width_m']} m\")"
echo "== the shipped gait: 3 randomised 35 s trials (video of the first: $OUT/walk.mp4)"
video=(--video "$OUT/walk.mp4")
if ! .venv/bin/python -c "from marta.report.video import ensure_gl; ensure_gl()" 2>/dev/null; then
  echo "(no offscreen OpenGL: skipping the video; apt-get install libegl1 libopengl0 libgl1-mesa-dri)"
  video=()
fi
$M walk --trials 3 --seconds 35 --seed 2027 "${video[@]}" --json > "$OUT/walk.json"
.venv/bin/python - "$OUT/walk.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))["mean"]
print(f"mean over trials: dx {m['dx_m']:.2f} m, |dy| {m['abs_dy_m']:.2f} m, "
      f"up {m['time_s']:.1f} s, {m['trials_up']}/3 trials stayed up")
PY
echo "== a quick training (steady-state GA, EXP-05, FF4) -> $OUT/train"
$M train --experiment EXP-05 --preset quick --seed 100 --out "$OUT/train" --force
echo "== the best genome it found, walking (the thesis's fitness functions reward a dive)"
$M walk --genome "$OUT/train/best.json" --trials 1 --seconds 10 --seed 1 --json > "$OUT/train_walk.json"
echo "== its report"
if [ ${#video[@]} -eq 0 ]; then $M report "$OUT/train" --no-video; else $M report "$OUT/train"; fi
echo "open $OUT/train/report.html and $OUT/walk.mp4"
