#!/usr/bin/env bash
# make demo: the shipped gait walks (JSON + MP4), then a gait learned from a random population
# (marta train --recipe quick) and its report.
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
echo "== learning from scratch: marta train --recipe quick (a random population, MAP-Elites, then CMA-ES) -> $OUT/learn"
# The seed is one of ours; any seed runs the same recipe (RESULTS §12 lists how seeds fare).
$M train --recipe quick --seed "${DEMO_SEED:-2}" --out "$OUT/learn" --force
written+=("$OUT/learn/ (recipe: stages, best.json)")
echo "== its report: generation 0's best, the learned gait and the shipped gait on the same trials"
rm -f "$OUT/learn/best.mp4" "$OUT/learn/first.mp4"  # only this run's videos may be listed
if [ ${#video[@]} -eq 0 ]; then $M report "$OUT/learn" --no-video; else $M report "$OUT/learn"; fi
written+=("$OUT/learn/report.html")
for v in first.mp4 best.mp4; do
  if [ -s "$OUT/learn/$v" ]; then written+=("$OUT/learn/$v"); fi
done
.venv/bin/python - "$OUT/learn/figures/comparison.json" <<'PY'
import json, sys
for name, r in json.load(open(sys.argv[1])).items():
    print(f"  {name:32s} {r['trials_up']}/{r['trials']} up, {r['mean_time_s']:5.1f} s up, "
          f"dx {r['mean_dx_m']:5.2f} m")
PY
echo "== files written"
printf '  %s\n' "${written[@]}"
echo "open $OUT/learn/report.html"
