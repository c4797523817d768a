"""A gait at the bar's neighbouring sizes and at the issue's stretch sizes.

The bar (`marta robustness GAIT --bar`) checks one size per condition. A gait tuned on one
trial per condition may pass it with no room on either side, so this walks the sizes around
it (trial seed 7101, bump layouts 1001-1003) and the stretch goals (seed 7001: 5 deg slopes,
10 mm bumps, 2 N·s pushes, 30 ms of latency), 10 trials of 20 s each, and the flat floor for
35 s. Every row is what ``marta walk --genome GAIT --trials 10 --seconds 20 --seed S`` with
``--scene`` (written by `marta.scenes`), ``--push-n F --push-dir D --push-at 8`` or
``--latency-ms L`` prints.

    python scripts/around_bar.py robust-n results/robust_n/around_bar.json
"""

from __future__ import annotations

import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from marta import api, scenes
from marta.atomic import atomic_write_json

TRIALS, SECONDS = 10, 20.0
NEAR, STRETCH = 7101, 7001


def _rows() -> list[tuple[str, str, int, dict[str, Any]]]:
    """(condition, size, seed, walk arguments); scenes are named by their arguments."""
    rows: list[tuple[str, str, int, dict[str, Any]]] = []
    for d, label in (("up", "slope uphill"), ("down", "slope downhill")):
        for deg in (2.0, 4.0):
            rows.append((label, f"{deg:g} deg", NEAR, {"scene": ("slope", deg, d)}))
        rows.append((label, "5 deg", STRETCH, {"scene": ("slope", 5.0, d)}))
    for d in ("left", "right"):
        rows.append((f"slope sideways {d}", "4 deg", NEAR, {"scene": ("slope", 4.0, d)}))
        rows.append((f"slope sideways {d}", "5 deg", STRETCH, {"scene": ("slope", 5.0, d)}))
    for h in (4.0, 6.0):
        for layout in (1001, 1002, 1003):
            rows.append(("bumps", f"{h:g} mm (layout {layout})", NEAR,
                         {"scene": ("bumps", h, layout)}))  # fmt: skip
    rows.append(("bumps", "10 mm (layout 1001)", STRETCH, {"scene": ("bumps", 10.0, 1001)}))
    for d in ("+x", "-x", "+y", "-y"):
        rows.append((f"chest push {d}", "12 N", NEAR, {"push": (12.0, d)}))
        rows.append((f"chest push {d}", "20 N (2 N·s)", STRETCH, {"push": (20.0, d)}))
    rows.append(("latency", "24 ms", NEAR, {"latency_ms": 24.0}))
    rows.append(("latency", "30 ms", STRETCH, {"latency_ms": 30.0}))
    rows.append(("flat floor, 35 s", "flat", NEAR, {"seconds": 35.0}))
    return rows


def _scene_file(spec: tuple[Any, ...], folder: Path) -> str:
    kind, size, arg = spec
    if kind == "slope":
        path = folder / f"slope_{arg}_{size:g}.xml"
        text = scenes.slope(size, arg)
    else:
        path = folder / f"bumps_{size:g}mm_{arg}.xml"
        text = scenes.bumps(size, arg)
    if not path.exists():
        scenes.write_scene(text, path)
    return str(path)


def _walk(task: tuple[str, int, dict[str, Any], str]) -> dict[str, Any]:
    gait, seed, kw, folder = task
    args: dict[str, Any] = {"trials": TRIALS, "seconds": kw.get("seconds", SECONDS)}
    if "scene" in kw:
        args["scene"] = _scene_file(kw["scene"], Path(folder))
    if "push" in kw:
        args["push"] = api.Push(kw["push"][0], kw["push"][1], 8.0, 0.1)
    if "latency_ms" in kw:
        args["latency_ms"] = kw["latency_ms"]
    r = api.walk(gait, seed=seed, say=None, **args)
    up = sum(not t["fell"] for t in r.trials)
    return {"trials_up": up, "trials": TRIALS, "mean_dx_m": r.mean["dx_m"]}


def main(gait: str, out: str) -> None:
    """Walk every row and write JSON (and print a markdown table) to `out`."""
    folder = Path(out).parent / "scenes"
    folder.mkdir(parents=True, exist_ok=True)
    rows = _rows()
    for _, _, _, kw in rows:  # scenes written once, before the workers read them
        if "scene" in kw:
            _scene_file(kw["scene"], folder)
    with ProcessPoolExecutor(2) as ex:
        res = list(ex.map(_walk, [(gait, s, kw, str(folder)) for _, _, s, kw in rows]))
    doc = {
        "gait": gait,
        "rows": [
            {"condition": c, "size": z, "seed": s, **r}
            for (c, z, s, _), r in zip(rows, res, strict=True)
        ],
    }
    atomic_write_json(out, doc)
    print("| condition | size | seed | trials up |")
    print("|---|---|---|---|")
    for row in doc["rows"]:
        extra = f", {row['mean_dx_m']:.2f} m" if row["size"] == "flat" else ""
        print(
            f"| {row['condition']} | {row['size']} | {row['seed']} | "
            f"{row['trials_up']}/{row['trials']}{extra} |"
        )


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
