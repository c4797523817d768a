#!/usr/bin/env bash
# make demo: the shipped gait walks (JSON + MP4), then a quick GA training and its report.
# Everything lands in runs/demo/ (git-ignored). About 2-4 minutes on 2 cores.
set -euo pipefail
M=.venv/bin/marta
OUT=runs/demo
mkdir -p "$OUT"
written=()
echo "== the robot"
$M info --json | .venv/bin/python -c "import json,sys; d=json.load(sys.stdin); print(f\"{d['dof']} DOF, {d['mass_kg']} kg, {d['height_m']} m, feet {d['foot']['length_m']} x {d['foot']['width_m']} m\")"
# The same check `marta walk --video` makes: can an offscreen OpenGL context be created?
video=(--video "$OUT/walk.mp4")
if ! gl_error=$(.venv/bin/python -c "from marta.reporting.video import require_gl; require_gl()" 2>&1); then
  echo "(skipping the videos: ${gl_error##*MartaInputError: })"
  video=()
fi
if [ ${#video[@]} -gt 0 ]; then
  echo "== the shipped gait: 3 randomised 35 s trials (video of the first: $OUT/walk.mp4)"
else
  echo "== the shipped gait: 3 randomised 35 s trials"
fi
rm -f "$OUT/walk.mp4"  # only this run's video may be listed below
$M walk --trials 3 --seconds 35 --seed 2027 "${video[@]}" --json > "$OUT/walk.json"
written+=("$OUT/walk.json")
if [ ${#video[@]} -gt 0 ] && [ -s "$OUT/walk.mp4" ]; then written+=("$OUT/walk.mp4"); fi
.venv/bin/python - "$OUT/walk.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))["mean"]
print(f"mean over trials: dx {m['dx_m']:.2f} m, |dy| {m['abs_dy_m']:.2f} m, "
      f"up {m['time_s']:.1f} s, {m['trials_up']}/3 trials stayed up")
PY
echo "== a quick training (steady-state GA, EXP-05, FF4) -> $OUT/train"
$M train --experiment EXP-05 --preset quick --seed 100 --out "$OUT/train" --force
written+=("$OUT/train/ (run files)")
echo "== the best genome it found, walking (the thesis's fitness functions reward a dive)"
$M walk --genome "$OUT/train/best.json" --trials 1 --seconds 10 --seed 1 --json > "$OUT/train_walk.json"
written+=("$OUT/train_walk.json")
echo "== its report"
rm -f "$OUT/train/best.mp4"  # a video left by an earlier demo would be listed as this one's
if [ ${#video[@]} -eq 0 ]; then $M report "$OUT/train" --no-video; else $M report "$OUT/train"; fi
written+=("$OUT/train/report.html")
if [ -s "$OUT/train/best.mp4" ]; then written+=("$OUT/train/best.mp4"); fi
echo "== files written"
printf '  %s\n' "${written[@]}"
echo "open $OUT/train/report.html"
