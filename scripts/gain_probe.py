"""What changing a gait's gains or genes does to 5 mm bumps, the flat floor and the gate.

Each variant changes the gait's balance gains, its waist pitch kp (``waist_pitch_kp``) or
its TFS genes (``kd_roll=x2``: twice its value; ``kd_roll=0.12``: that value; ``T=x0.9``: a
10 % shorter period; several, comma-separated). Every variant walks ``--trials`` 20 s
trials on each 5 mm bump layout of ``--layouts`` (none the bar's) and on the flat floor
(35 s), trial seed ``--seed``; with ``--slope DIR``, also ``--slope-trials`` trials on a
3 deg slope rising that way; with ``--latency-trials N``, N 20 s flat-floor trials with the
bar's 20 ms of actuator latency; with ``--gate SEED`` it also walks the gate of recipe seed
SEED (`marta.recipes.gate_settings`: the bar's items on the recipe's own trials). With
``--stage K``, GAIT is a recipe directory and the gait is the pick its stage K had
(`marta.recipes.pick_gait`, polish and gate included, as `scripts/recipe_bar_curve.py`
walks it); ``--trials 0`` walks no bump layout or flat floor (the gate only, say).

    python scripts/gain_probe.py runs/recipe10/robust_s2b/best.json base kd_roll=x2 \
        --layouts 620-639 --seed 5151 --out runs/probe/kd_roll_s2.json
"""

from __future__ import annotations

import argparse
import itertools
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import marta
from marta import scenes
from marta.atomic import atomic_write_json
from marta.control.tfs import GENE_NAMES
from marta.errors import MartaInputError
from marta.gait import Gait
from marta.robustness import off_bar_problem

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bump_layouts import parse_layouts  # noqa: E402


def _changed(old: float, value: str) -> float:
    """``xM``: `old` times M; otherwise the value itself."""
    return old * float(value[1:]) if value.startswith("x") else float(value)


def variant(g: Gait, tag: str) -> Gait:
    """`g` with the balance gains, waist gain and TFS genes `tag` names changed ("base": none)."""
    if tag == "base":
        return g
    c = g.experiment.controller
    b, kw, waist = c.balance, {}, {}
    genome = g.genome.copy()
    for part in tag.split(","):
        name, _, value = part.partition("=")
        if name in GENE_NAMES and value:  # a TFS gene (thesis Table 6), e.g. T=x0.9
            i = GENE_NAMES.index(name)
            genome[i] = _changed(genome[i], value)
        elif name == "waist_pitch_kp" and value:  # the learnable waist gain (kp only)
            waist[name] = _changed(c.waist.gain("waist_pitch")[0], value)
        elif hasattr(b, name) and value:
            kw[name] = _changed(getattr(b, name), value)
        else:
            raise SystemExit(
                f"variant {tag!r}: expected NAME=xM or NAME=VALUE (balance gains, "
                "waist_pitch_kp, TFS genes)"
            )
    exp = replace(g.experiment, controller=replace(c, balance=replace(b, **kw)))
    return replace(g, experiment=exp.with_learned(waist), genome=genome)


def _stage_gait(root: Path, stage: int, out: Path) -> Path:
    """Write the pick recipe `root`'s stage `stage` (1-based) had beside `out`; its path."""
    from marta.recipes import pick_gait, stage_outcomes

    recipe, seed, outcomes = stage_outcomes(root)
    if not 1 <= stage <= len(outcomes):
        raise ValueError(f"--stage = {stage}: {root} has finished stages 1-{len(outcomes)}")
    path = out.parent / f"{out.stem}_gait.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(path, pick_gait(recipe, seed, outcomes[:stage], root))
    return path


def _cell(task: tuple[str, str, int | str, int, int, str]) -> dict:
    """One (variant, floor) cell: a slope direction, a bump layout, or 0 for the flat floor."""
    path, tag, layout, trials, seed, folder = task
    g = variant(marta.load_gait(path), tag)
    latency = 0.0
    if layout == "latency":
        floor, scene, seconds, latency = "latency", None, 20.0, 20.0
    elif isinstance(layout, str):
        floor, scene, seconds = f"slope {layout}", Path(folder) / f"slope_{layout}.xml", 20.0
    elif layout:
        floor, scene, seconds = layout, Path(folder) / f"b{layout}.xml", 20.0
    else:
        floor, scene, seconds = "flat", None, 35.0
    r = marta.walk(g, trials=trials, seed=seed, seconds=seconds, scene=scene,
                   latency_ms=latency, say=None)  # fmt: skip
    return {"variant": tag, "floor": floor, "trials_up": sum(not t["fell"] for t in r.trials),
            "trials": trials, "mean_dx_m": float(r.mean["dx_m"]),
            "mean_abs_dy_m": float(r.mean["abs_dy_m"])}  # fmt: skip


def main() -> None:
    """Walk every (variant, floor) cell, then the gates; print a table and write JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("gait", help="a gait file, or with --stage a recipe directory")
    ap.add_argument("--stage", type=int, default=None,
                    help="probe the pick stage K (1: the first) of recipe GAIT had")  # fmt: skip
    ap.add_argument("variants", nargs="+", help="base, GAIN=xM, GAIN=VALUE[,...]")
    ap.add_argument("--layouts", nargs="+", default=["620-639"], help="seeds or ranges a-b")
    ap.add_argument("--trials", type=int, default=4, help="per layout (and on the flat floor)")
    ap.add_argument("--seed", type=int, default=5151)
    ap.add_argument("--gate", type=int, default=None, help="also walk this recipe seed's gate")
    ap.add_argument(
        "--slope",
        choices=("up", "down", "left", "right"),
        default=None,
        help="also walk 3 deg slopes rising this way, --slope-trials trials",
    )
    ap.add_argument("--slope-trials", type=int, default=20)
    ap.add_argument("--latency-trials", type=int, default=0,
                    help="also walk this many 20 s trials with 20 ms of latency")  # fmt: skip
    ap.add_argument("--training", type=int, nargs="*", default=[],
                    help="also score each variant on its experiment's training trials "
                    "(36, FF5) for each of these trial seeds")  # fmt: skip
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    if a.trials < 0:
        ap.error(f"--trials = {a.trials} must be >= 0")
    if a.stage is not None:
        try:
            a.gait = str(_stage_gait(Path(a.gait), a.stage, a.out))
        except (ValueError, MartaInputError) as e:
            ap.error(str(e))
    layouts = parse_layouts(a.layouts)
    if problem := off_bar_problem(a.seed, layouts):
        ap.error(problem)
    for t in a.variants:
        variant(marta.load_gait(a.gait), t)  # bad input fails here, before any trial
    folder = a.out.parent / "gain_probe_scenes"
    folder.mkdir(parents=True, exist_ok=True)
    for lay in layouts:
        scenes.write_scene(scenes.bumps(5.0, lay), folder / f"b{lay}.xml")
    tasks: list[tuple[str, str, int | str, int, int, str]] = [
        (a.gait, t, lay, a.trials, a.seed, str(folder))
        for t, lay in itertools.product(a.variants, [*layouts, 0])
        if a.trials
    ]
    if a.slope:
        scenes.write_scene(scenes.slope(3.0, a.slope), folder / f"slope_{a.slope}.xml")
        tasks += [(a.gait, t, a.slope, a.slope_trials, a.seed, str(folder)) for t in a.variants]
    if a.latency_trials:
        tasks += [(a.gait, t, "latency", a.latency_trials, a.seed, str(folder))
                  for t in a.variants]  # fmt: skip
    with ProcessPoolExecutor(a.workers) as ex:
        rows = list(ex.map(_cell, tasks))
    gates = {}
    if a.gate is not None:
        from marta.recipes import gate_settings
        from marta.robustness import check_bar

        gseed, glayouts = gate_settings(a.gate)
        for t in a.variants:
            res = check_bar(variant(marta.load_gait(a.gait), t), out_dir=a.out.parent /
                            f"gain_probe_gate/{t}", seed=gseed, workers=a.workers,
                            progress=False, bump_layouts=glayouts)  # fmt: skip
            gates[t] = res.to_dict()
    training = []
    if a.training:
        import numpy as np

        from marta.evaluation import EvalSpec, make_evaluator

        for t in a.variants:
            g = variant(marta.load_gait(a.gait), t)
            exp = replace(g.experiment, learn=())  # the gains are in the experiment already
            n = len(exp.conditions) * 2
            for tseed in a.training:
                spec = EvalSpec.make(exp, "FF5", n, 20.0, tseed)
                with make_evaluator(spec, "process", a.workers, None) as ev:
                    res = ev.evaluate([0], np.array([g.genome]))[0]
                fell = [k % len(exp.conditions) for k, tr in enumerate(res.trials) if tr["fell"]]
                training.append({"variant": t, "seed": tseed, "trials": n,
                                 "trials_up": n - len(fell), "fitness": float(res.fitness),
                                 "fell_conditions": fell})  # fmt: skip
                print(f"training trials, {t}, seed {tseed}: {n - len(fell)}/{n} up, FF5 "
                      f"{res.fitness:.1f}, fell in conditions {fell}")  # fmt: skip
    atomic_write_json(a.out, {"gait": a.gait, "seed": a.seed, "trials": a.trials,
                              "layouts": layouts, "rows": rows, "gates": gates,
                              "training": training})  # fmt: skip
    print(
        "| variant | bumps (all layouts) | flat 35 s | slope | latency 20 ms | gate items |\n"
        "|---|---|---|---|---|---|"
    )
    for t in a.variants:
        bumps = [r for r in rows if r["variant"] == t and isinstance(r["floor"], int)]
        sl = [r for r in rows if r["variant"] == t and str(r["floor"]).startswith("slope")]
        slope = f"{sl[0]['trials_up']}/{sl[0]['trials']}" if sl else ""
        la = [r for r in rows if r["variant"] == t and r["floor"] == "latency"]
        lat = f"{la[0]['trials_up']}/{la[0]['trials']}" if la else ""
        flat = next((r for r in rows if r["variant"] == t and r["floor"] == "flat"), None)
        up, n = sum(r["trials_up"] for r in bumps), sum(r["trials"] for r in bumps)
        gate = ""
        if t in gates:
            items = gates[t]["items"]
            gate = f"{gates[t]['items_passed']}/{len(items)} (" + ", ".join(
                f"{it['item'].split()[0]} {it.get('survival', it.get('mean_dx_m')):.2f}"
                for it in items) + ")"  # fmt: skip
        bump_cell = f"{up}/{n} ({up / n:.0%})" if n else ""
        flat_cell = "" if flat is None else (
            f"{flat['trials_up']}/{flat['trials']}, {flat['mean_dx_m']:.2f} m, "
            f"|dy| {flat['mean_abs_dy_m']:.2f} m")  # fmt: skip
        print(f"| {t} | {bump_cell} | {flat_cell} | {slope} | {lat} | {gate} |")


if __name__ == "__main__":
    main()
