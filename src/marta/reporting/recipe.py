"""`marta report DIR` for a recipe directory: every stage on one page.

The page shows how the first population was drawn, one row per stage (method, trials,
evaluations, wall time, best fitness, the pick and its re-test), the best fitness against
the evaluations of all stages together, the first generation's best genome beside the
final gait and the shipped gait on the same held-out trials, the bar (when the recipe
checked it), the videos of the first generation's best and of the final gait, and a link
to each stage's own report.
"""

from __future__ import annotations

import csv
import sys
from collections.abc import Mapping, Sequence
from itertools import takewhile
from pathlib import Path
from typing import Any

import numpy as np

from marta.atomic import atomic_write_json, atomic_write_text
from marta.control.tfs import GENE_NAMES
from marta.errors import MartaInputError
from marta.experiments import experiment_from_dict
from marta.reporting.html import _CSS, _e, _figure, _table
from marta.rollout import run_trial, trial_seed
from marta.rundir import EVALUATIONS, RunDir, read_json_object

#: Held-out trials of the comparison (first generation, final gait, shipped gait).
COMPARE_SEED = 9001
COMPARE_TRIALS = 3
FIRST_VIDEO = "first.mp4"
BEST_VIDEO = "best.mp4"


def _say(message: str, quiet: bool) -> None:
    if not quiet:
        print(f"report: {message}", file=sys.stderr, flush=True)


def _learned_table(root: Path) -> str:
    """The gains the recipe learned beside the genome (best.json's ``learned``), if any."""
    best = root / "best.json"
    learned = read_json_object(best).get("learned") if best.is_file() else None
    if not learned:
        return ""
    rows = [[_e(k), f"{float(v):+.4f}"] for k, v in learned.items()]
    return (
        "<p>Gains learned with the genome (a genome extension; they are in best.json's "
        "experiment):</p>" + _table(["gain", "value"], rows)
    )


def attempt_dirs(first: Path) -> list[Path]:
    """A stage's directory and its restarts' (``NN-name-rK``, beside it), in order."""
    restarts = first.parent.glob(f"{first.name}-r*")
    return [first, *sorted(restarts, key=lambda p: int(p.name.rsplit("-r", 1)[1]))]


def first_generation_best(stage_dir: Path) -> dict[str, Any]:
    """The fittest genome of a run's generation 0 (the random population) and its figures."""
    with (stage_dir / EVALUATIONS).open(newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["generation"] == "0" and r["status"] == "ok"]
    if not rows:
        raise MartaInputError(f"{stage_dir}: no evaluated genome in generation 0")
    best = max(rows, key=lambda r: (float(r["fitness"]), -int(r["genome_id"])))
    return {
        "genome": [float(best[n]) for n in GENE_NAMES],
        "fitness": float(best["fitness"]),
        "mean_time_s": float(best["mean_time_s"]),
        "mean_dx_m": float(best["mean_dx_m"]),
    }


def _walk(
    exp: Any, genome: Sequence[float] | np.ndarray, seconds: float, log: bool = False
) -> dict[str, Any]:
    """`COMPARE_TRIALS` held-out trials (trial seeds as `marta walk --seed COMPARE_SEED`)."""
    g = np.asarray(genome, dtype=np.float64)
    rows, first_log = [], None
    for i in range(COMPARE_TRIALS):
        r = run_trial(exp, g, trial_seed(COMPARE_SEED, 0, i), seconds, log=log and i == 0)
        if i == 0 and log:
            first_log = r.require_log()
        rows.append({"dx_m": r.dx_m, "dy_m": r.dy_m, "time_s": r.time_s, "fell": r.fell})
    return {
        "trials_up": sum(not t["fell"] for t in rows),
        "trials": len(rows),
        "mean_dx_m": float(np.mean([t["dx_m"] for t in rows])),
        "mean_time_s": float(np.mean([t["time_s"] for t in rows])),
        "log": first_log,
    }


def plot_progress(stages: Sequence[Mapping[str, Any]], out_path: Path) -> Path:
    """Best fitness, and the best genome's time up, against evaluations of all stages."""
    from marta.reporting.plots import _new_figure, _save, _style

    fig = _new_figure(9.0, 5.5)
    ax1 = fig.add_subplot(2, 1, 1)
    ax2 = fig.add_subplot(2, 1, 2, sharex=ax1)
    offset = 0.0
    for st in stages:
        h = st["history"]
        ev = offset + np.asarray(h["evaluations"], dtype=float)
        label = st["name"]
        ax1.plot(ev, np.asarray(h["best"], dtype=float), lw=1.8, label=label)
        ax2.plot(ev, np.asarray(h["best_time_s"], dtype=float), lw=1.8, label=label)
        offset = float(ev[-1]) if ev.size else offset
        if st.get("selection"):  # its re-test's evaluations come before the next stage's
            offset += float(st["selection"]["evaluations"])
        ax1.axvline(offset, color="#999", lw=0.8, ls=":")
        ax2.axvline(offset, color="#999", lw=0.8, ls=":")
    _style(ax1, xlabel="", ylabel="best fitness (its stage's trials)",
           title="Best fitness and its time up, over every stage's evaluations")  # fmt: skip
    _style(ax2, xlabel="evaluations (all stages)", ylabel="best genome's time up [s]")
    ax1.legend(loc="best")
    return _save(fig, out_path)


def write_recipe_report(root: str | Path, *, video: bool = True, quiet: bool = False) -> Path:
    """Write ``DIR/report.html`` for a recipe directory (see the module docstring).

    Args:
        root: The recipe directory.
        video: Render the two videos (skipped with a warning when there is no OpenGL).
        quiet: No progress lines.

    Returns:
        The page's path.

    Raises:
        MartaInputError: not a recipe directory, or no stage has run yet.
    """
    from marta.gait import gait_from_dict, load_gait
    from marta.reporting.build import build_report

    root = Path(root)
    # recipe.json (written by `marta.recipes`) names each stage's directory, so this layer
    # needs no import of the recipes module above it.
    doc = read_json_object(root / "recipe.json")
    recipe = doc["recipe"]
    if len(doc.get("stage_dirs", [])) != len(recipe["stages"]):
        raise MartaInputError(
            f"{root / 'recipe.json'}: stage_dirs has {len(doc.get('stage_dirs', []))} entries "
            f"for {len(recipe['stages'])} stages; an edited recipe.json must change both"
        )
    stages = []
    for idx, (spec, rel) in enumerate(zip(recipe["stages"], doc["stage_dirs"], strict=True)):
        started = list(takewhile(lambda p: (p / "config.json").is_file(), attempt_dirs(root / rel)))
        # A restarted stage's verdicts (recipes.ATTEMPTS); without it, every attempt but the
        # last was refused and the last went on.
        verdicts = read_json_object(root / rel / "attempts.json", required=False) or None
        attempts = verdicts["attempts"] if verdicts is not None else []
        went_on_k = int(verdicts["chosen"]) if verdicts is not None else None
        for k, path in enumerate(started):
            run = RunDir.read(path)
            sel = read_json_object(path / "selection.json", required=False) or None
            scan = read_json_object(path / "scan.json", required=False) or None
            gate = read_json_object(path / "gate.json", required=False) or None
            polish = read_json_object(path / "polish.json", required=False) or None
            verdict = attempts[k] if k < len(attempts) else None
            name = f"{idx + 1}. {spec['name']}"
            # Where the attempt started: 1, the previous stage's pick; more, another of its
            # re-tested candidates (Stage.restart_from "next").
            rank = int(verdict.get("start_rank", 1)) if verdict is not None else 1
            if k:
                if rank > 1:
                    name += f" (restart {k}, from the previous stage's candidate {rank})"
                elif verdict is not None and verdict.get("start_dir"):
                    # Restarted "from first": the first stage's attempt it started from.
                    name += f" (restart {k}, from {verdict['start_dir']})"
                else:
                    name += f" (restart {k})"
            if verdict is not None:
                refused, went_on = not verdict["accepted"], k == went_on_k
            else:  # a later attempt exists: this one's pick was refused (`Stage.accepts`)
                refused, went_on = k < len(started) - 1, k == len(started) - 1
            stages.append({"stage": spec, "name": name, "path": path, "run": run,
                           "history": run.history, "selection": sel, "scan": scan,
                           "gate": gate, "polish": polish, "refused": refused,
                           "went_on": went_on,
                           "restarted": k < len(started) - 1})  # fmt: skip
            if run.best:
                build_report(path, video=False, quiet=True)
    if not stages:
        raise MartaInputError(f"{root}: no stage has started yet")
    figures = root / "figures"
    figures.mkdir(exist_ok=True)
    plot_progress(stages, figures / "progress.png")

    # The comparison: generation 0's best, the final gait and the shipped gait, same trials.
    best_doc = read_json_object(root / "best.json", required=False)
    first = first_generation_best(stages[0]["path"])
    seconds = float(recipe["stages"][-1]["seconds"])
    _say(f"walking generation 0's best, the final and the shipped gait ({seconds:g} s) ...", quiet)
    compare: list[tuple[str, dict[str, Any]]] = []
    first_exp = experiment_from_dict(stages[0]["run"].config["experiment"])
    compare.append(
        ("generation 0's best (random)", _walk(first_exp, first["genome"], seconds, video))
    )
    final = None
    if best_doc:
        final = gait_from_dict(best_doc, str(root / "best.json"))
        compare.append(
            ("the recipe's gait (best.json)", _walk(final.experiment, final.genome, seconds, video))
        )
    shipped = load_gait()
    compare.append(("the shipped gait", _walk(shipped.experiment, shipped.genome, seconds)))

    if video:
        from marta.reporting.video import RenderUnavailable, render_trial_video, require_gl

        try:
            require_gl()
            for (name, res), out in zip(compare[:2], (FIRST_VIDEO, BEST_VIDEO), strict=False):
                _say(f"rendering {out} ({name}) ...", quiet)
                render_trial_video(res["log"], root / out, label=name)
        except (MartaInputError, RenderUnavailable) as e:
            print(f"warning: no video: {e}", file=sys.stderr)

    total_ev = 0
    rows = []
    for s in stages:
        st, run, sel, scan = s["stage"], s["run"], s["selection"], s["scan"]
        gate = s["gate"]
        extra = [d for d in (sel, scan) if d]  # the re-test's and the scan's cost
        ev = int(run.n_evaluations or 0) + sum(int(d["evaluations"]) for d in extra)
        walls = run.history.get("wall_seconds")
        wall = (float(walls[-1]) if walls is not None and len(walls) else 0.0) + sum(
            float(d["wall_seconds"]) for d in extra
        )
        what = st["description"]
        if st.get("gains"):  # Stage.gains: set in its experiment, not learned
            what += " (with " + ", ".join(f"{k} {v:g}" for k, v in st["gains"].items()) + ")"
        if scan:
            chosen = ", ".join(f"{k} {v:g}" for k, v in scan["chosen"].items())
            what += f" (scanned {len(scan['candidates'])} starts; started from {chosen})"
        if s["polish"]:
            pol = s["polish"]
            # The gate may have kept another combination (Stage.gate_top on a polish).
            kept = int((gate or {}).get("polish_choice", pol["chosen"]))
            row = pol["combinations"][kept]
            mult = ", ".join([*(f"{k} ×{v:g}" for k, v in row["multipliers"].items()),
                              *(f"{k} {v:g}" for k, v in row.get("set", {}).items())])  # fmt: skip
            n, mins = len(pol["combinations"]), pol["wall_seconds"] / 60
            pruned = sum(bool(c.get("pruned")) for c in pol["combinations"])
            cut = f", {pruned} stopped once an item fell below the best's weakest" if pruned else ""
            what += f" (polished: {n} combinations on the bar's items{cut}, {mins:.1f} min; "
            what += f"kept {mult}"
            if kept != pol["chosen"]:
                what += "; the polish's first choice failed its gate"
            what += ")"
        total_ev += ev
        # The gate may have chosen another of the re-test's candidates (Stage.gate_top).
        top = sel["ranking"][int((gate or {}).get("candidate", 0))] if sel else None
        retest = (
            f"{top['trials_up']}/{top['trials']} up, dx {top['mean_dx_m']:.2f} m" if top else "-"
        )
        if s["refused"]:  # the period and genes are reasons too (Stage.restart_min_period_s)
            period = f", T {top['genome']['T']:.2f} s" if top else ""
            for n in st.get("restart_genes") or {}:  # Stage.restart_genes
                period += f", {n} {top['genome'][n]:.2f}" if top else ""
            retest += f"{period}; refused, " + (
                "restarted" if s["restarted"] else "out of restarts"
            )
            retest += ", the nearest: went on" if s["went_on"] else ""
        elif not s["went_on"]:
            # Accepted, but the next stage's attempt from it did not go on (restart_from
            # "first": that stage's pick was refused, or another came nearer).
            retest += "; accepted, not kept: the next stage's attempt from it did not go on"
        rows.append([
            s["name"], what, st["experiment"], st["optimizer"],
            f"{st['trials']} × {st['seconds']:g} s", ev, f"{wall / 60:.1f} min",
            run.best.get("fitness"), retest,
            f"{gate['items_passed']}/{len(gate['items'])}" + (" passed" if gate["passed"] else "")
            + (f", candidate {gate['candidate'] + 1} of {len(gate['candidates'])} walked"
               if len(gate.get("candidates", ())) > 1 else "")
            + f" ({gate['wall_seconds'] / 60:.1f} min)" if gate else "-",
            run.state,
        ])  # fmt: skip
    stage_table = _table(
        ["stage", "what", "experiment", "optimizer", "trials", "evaluations", "wall",
         "best fitness", "pick re-tested", "gate (bar items)", "state"], rows,
    )  # fmt: skip
    chosen = (best_doc or {}).get("provenance", {}).get("chosen")
    if any(s["gate"] for s in stages):
        stage_table += (
            "<p>The gate walks a stage's pick (or its best re-tested candidates in turn, "
            "keeping the one nearest to passing) through the bar's items on trials of the "
            "recipe's own (another seed, other bump layouts); the first pick that passes "
            "ends the recipe, and without one the gait is the pick that passed the most "
            f"items. The recipe's gait: <b>{_e(chosen or '-')}</b>'s pick.</p>"
        )
    links = " · ".join(
        f'<a href="{_e((s["path"] / "report.html").relative_to(root).as_posix())}">'
        f"{_e(s['name'])}</a>"
        for s in stages
        if (s["path"] / "report.html").is_file()
    )
    if links:
        stage_table += f"<p>Each stage's own report: {links}.</p>"
    cmp_rows = [
        [name, f"{r['trials_up']}/{r['trials']}", r["mean_time_s"], r["mean_dx_m"]]
        for name, r in compare
    ]
    start = doc.get("start", {})
    sections = [
        f"<header><h1>Marta recipe report — {_e(recipe['name'])}, seed {_e(doc.get('seed'))}"
        f"</h1><p>{_e(recipe['description'])}</p></header>",
        '<section id="start"><h2>Start</h2>'
        f"<p>First population: <b>{_e(start.get('kind', '?'))}</b> ({_e(start.get('note', ''))}; "
        f"optimizer {_e(start.get('optimizer', '?'))}, seed {_e(start.get('seed', '?'))}). "
        "Every later stage starts from the previous stage's pick.</p></section>",
        f'<section id="stages"><h2>Stages</h2><p>{total_ev} evaluations in all.</p>'
        f"{stage_table}</section>",
        '<section id="progress"><h2>Progress</h2>'
        "<p>Each stage's best fitness is measured on its own trials, so the levels of two "
        "stages do not compare; the time up does.</p>"
        f"{_figure('figures/progress.png', 'best fitness over evaluations')}</section>",
        '<section id="learning"><h2>What was learned</h2>'
        f"<p>{COMPARE_TRIALS} held-out trials of {seconds:g} s (seed {COMPARE_SEED}, "
        "each gait under its own experiment's randomisation).</p>"
        + _table(["gait", "trials up", "mean time up [s]", "mean dx [m]"], cmp_rows)
        + _learned_table(root)
        + "</section>",
    ]
    bar_file = root / "bar" / "bar.json"
    if bar_file.is_file():
        bar = read_json_object(bar_file)
        bar_rows = [
            [i["item"], "pass" if i["passed"] else "FAIL",
             f"{i['survival']:.0%}" if i.get("survival") is not None
             else f"{i.get('trials_up')}/{i.get('trials')} up, dx {i.get('mean_dx_m', 0):.2f} m"]
            for i in bar["items"]
        ]  # fmt: skip
        sections.append(
            f'<section id="bar"><h2>The bar: {bar["items_passed"]}/{len(bar["items"])} items'
            f"</h2>{_table(['item', 'verdict', 'survival'], bar_rows)}</section>"
        )
    vids = []
    for name, f in (("generation 0's best", FIRST_VIDEO), ("the recipe's gait", BEST_VIDEO)):
        if (root / f).is_file():
            vids.append(
                f'<figure><video controls preload="metadata" width="480" src="{f}"></video>'
                f'<figcaption>{_e(name)} (<a href="{f}">{f}</a>)</figcaption></figure>'
            )
    sections.append(
        '<section id="video"><h2>Videos</h2>'
        + ("".join(vids) or '<p class="note">No video (no offscreen OpenGL).</p>')
        + "</section>"
    )
    page = (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{_e('Marta recipe: ' + recipe['name'])}</title><style>{_CSS}</style></head>"
        f"<body><main>{''.join(sections)}</main></body></html>\n"
    )
    atomic_write_json(
        figures / "comparison.json",
        {name: {k: v for k, v in r.items() if k != "log"} for name, r in compare},
    )
    return atomic_write_text(root / "report.html", page)
