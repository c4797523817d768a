#!/usr/bin/env bash
# Run the robustness suite on several gaits and print their survival side by side.
#
#   scripts/robustness_compare.sh OUT GAIT... [-- marta robustness flags]
#   scripts/robustness_compare.sh results/robustness/cmp src/marta/data/robust_gait.json \
#       runs/new/best.json -- --quick --workers 2
#
# Each gait's suite goes to OUT/<n>_<file stem>/ (robustness.json, PNGs, HTML, scenes); a
# folder that already holds a robustness.json is reused, not re-run (delete it to re-run).
# All gaits walk the same seeded trials (the same --seed), so the table compares like with
# like: one row per cell (pushes: phases pooled), one column per gait, trials up / trials.
set -euo pipefail

if [[ $# -lt 2 ]]; then
    sed -n '2,11p' "$0" >&2
    exit 2
fi
out=$1
shift
gaits=()
while [[ $# -gt 0 && $1 != "--" ]]; do
    gaits+=("$1")
    shift
done
[[ ${1:-} == "--" ]] && shift
marta=${MARTA:-marta}
command -v "$marta" >/dev/null || marta=.venv/bin/marta

dirs=()
i=0
for g in "${gaits[@]}"; do
    i=$((i + 1))
    stem=$(basename "${g%/}")
    d="$out/${i}_${stem%.json}"
    dirs+=("$d")
    if [[ -f $d/robustness.json ]]; then
        echo "reusing $d/robustness.json" >&2
    else
        "$marta" robustness "$g" --out "$d" "$@" >&2
    fi
done

"${PYTHON:-python3}" - "${dirs[@]}" <<'EOF'
import json
import sys

runs = [(d, json.load(open(f"{d}/robustness.json"))) for d in sys.argv[1:]]
names = [d.rstrip("/").rsplit("/", 1)[-1] for d, _ in runs]
rows: dict[tuple[str, str, str], list[str]] = {}
for k, (_, data) in enumerate(runs):
    for fname, f in data["factors"].items():
        for c in f["cells"]:
            m = c["magnitude"]
            m = m if isinstance(m, str) else f"{m:g} {f['unit']}".strip()
            cell = rows.setdefault((fname, c["variant"], m), [[0, 0] for _ in runs])[k]
            cell[0] += c["trials_up"]
            cell[1] += c["trials"]
print("| factor | variant | magnitude | " + " | ".join(names) + " |")
print("|---|---|---|" + "---|" * len(names))
for (fname, v, m), cells in rows.items():
    cols = " | ".join(f"{u}/{n}" if n else "–" for u, n in cells)
    print(f"| {fname} | {v} | {m} | {cols} |")
for (d, data), name in zip(runs, names):
    bis = data["factors"].get("push", {}).get("bisection", {})
    if bis:
        imp = ", ".join(
            f"{k} {'>=' if b['bound'] == 'lower' else ''}{b['impulse_ns']:.2f}"
            for k, b in bis.items()
        )
        print(f"{name}: largest impulse survived [N s]: {imp}")
EOF
