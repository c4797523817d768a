"""Static HTML report of one run, and comparison tables across runs.

``write_report(DIR)`` writes ``DIR/report.html`` with its figures in ``DIR/figures/``. The page
has no scripts, fonts or styles from outside: every link is relative, so the folder can be
zipped, mailed or opened from a USB stick and still shows everything. All text taken from the
run's files goes through :func:`html.escape`.
"""

from __future__ import annotations

import html
import json
import math
import os
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from marta.atomic import atomic_write_text
from marta.control.tfs import GENES
from marta.errors import MartaInputError
from marta.reporting import plots
from marta.rundir import BEST, CONFIG, EVALUATIONS, HISTORY, STATUS, RunDir

__all__ = [
    "COMPARE_COLUMNS",
    "compare_runs",
    "gene_bounds",
    "run_label",
    "write_comparison",
    "write_report",
]


#: Columns of the comparison table: (JSON key, markdown header).
COMPARE_COLUMNS: tuple[tuple[str, str], ...] = (
    ("experiment", "experiment"),
    ("optimizer", "optimizer"),
    ("seed", "seed"),
    ("evaluations", "evaluations"),
    ("best_fitness", "best fitness"),
    ("best_dx_m", "best dx [m]"),
    ("time_up_s", "time up [s]"),
)

_FIGURES = "figures"
_TRIAL_LOG = "best_trial.npz"
_LINKED_FILES = (CONFIG, HISTORY, EVALUATIONS, BEST, STATUS, _TRIAL_LOG)


def gene_bounds() -> list[tuple[str, float, float, str]]:
    """Return ``(name, lower, upper, unit)`` per gene, in genome order.

    Table 6's bounds come from ``marta.control.tfs.GENES``, the one place they are spelled.
    """
    return [(g.name, float(g.lower), float(g.upper), g.unit) for g in GENES]


# --------------------------------------------------------------------------- figures


def _finite(value: Any) -> float | None:
    """Return ``value`` as a finite float, else None."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


def _trial_means(best: Mapping[str, Any]) -> tuple[float | None, float | None]:
    """Mean forward distance [m] and time up [s] over the best genome's trials."""
    trials = best.get("trials") or []
    dx = [
        v for v in (_finite(t.get("dx_m")) for t in trials if isinstance(t, dict)) if v is not None
    ]
    up = [
        v
        for v in (_finite(t.get("time_s")) for t in trials if isinstance(t, dict))
        if v is not None
    ]
    return (float(np.mean(dx)) if dx else None, float(np.mean(up)) if up else None)


def _last(history: Mapping[str, np.ndarray], column: str) -> float | None:
    """Last finite value of a history column, or None."""
    values = history.get(column)
    if values is None or values.size == 0:
        return None
    return _finite(values[-1])


def _experiment_name(run: RunDir) -> str | None:
    """The experiment's name (config.json's resolved experiment, else best.json's)."""
    name = run.experiment_name
    if name is None and isinstance(run.config.get("experiment"), str):
        name = run.config["experiment"]
    return name


def run_label(run: RunDir) -> str:
    """Short label ``experiment / optimizer / seed N`` from a run's config."""
    cfg = run.config
    parts = [str(_experiment_name(run) or run.path.name)]
    if cfg.get("optimizer"):
        parts.append(str(cfg["optimizer"]))
    if cfg.get("seed") is not None:
        parts.append(f"seed {cfg['seed']}")
    return " / ".join(parts)


# --------------------------------------------------------------------------- HTML pieces

_CSS = """
:root { --fg:#1d2330; --muted:#5c6577; --line:#dde2ea; --bg:#f5f7fa; --accent:#1f77b4; }
* { box-sizing: border-box; }
body { margin:0; font:15px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;
       color:var(--fg); background:var(--bg); }
main { max-width:1180px; margin:0 auto; padding:24px 28px 48px; }
header h1 { margin:0 0 4px; font-size:26px; }
header p { margin:0; color:var(--muted); }
section { background:#fff; border:1px solid var(--line); border-radius:10px;
          padding:16px 20px; margin:18px 0; }
h2 { margin:0 0 12px; font-size:19px; }
h3 { margin:16px 0 8px; font-size:16px; color:var(--muted); }
.cards { display:grid; grid-template-columns:repeat(auto-fit,minmax(150px,1fr)); gap:12px;
         background:none; border:none; padding:0; }
.card { background:#fff; border:1px solid var(--line); border-radius:10px; padding:12px 14px; }
.card .k { color:var(--muted); font-size:13px; }
.card .v { font-size:22px; font-weight:600; font-variant-numeric:tabular-nums; }
table { border-collapse:collapse; width:100%; font-variant-numeric:tabular-nums; }
th, td { text-align:left; padding:5px 10px; border-bottom:1px solid var(--line);
         vertical-align:middle; }
th { background:#eef1f6; font-weight:600; }
tbody tr:nth-child(even) { background:#fafbfd; }
td.num, th.num { text-align:right; }
.scroll { overflow-x:auto; }
.narrow table { width:auto; min-width:280px; }
#trials th, #trials td { padding:5px 7px; font-size:14px; }
code { background:#eef1f6; padding:1px 5px; border-radius:4px; }
img.fig { display:block; max-width:100%; height:auto; margin:8px auto; }
video { display:block; max-width:100%; margin:8px auto; background:#000; border-radius:6px; }
.note { color:var(--muted); font-style:italic; }
.bar { position:relative; width:220px; height:12px; background:#e6eaf0; border-radius:6px; }
.bar .mark { position:absolute; top:-2px; width:4px; height:16px; margin-left:-2px;
             background:var(--accent); border-radius:2px; }
.bar.out .mark { background:#d62728; }
.badge { display:inline-block; padding:1px 8px; border-radius:10px; font-size:13px;
         background:#e6f4ea; color:#1e6b34; }
.badge.running { background:#fff4e0; color:#8a5300; }
.two { display:grid; grid-template-columns:1fr 1fr; gap:20px; }
@media (max-width:900px) { .two { grid-template-columns:1fr; } }
footer { color:var(--muted); font-size:13px; }
footer a { color:var(--accent); margin-right:14px; }
"""


def _e(value: Any) -> str:
    """Escape any value for HTML text or attribute content."""
    return html.escape(str(value), quote=True)


def _fmt(value: Any, digits: int = 3) -> str:
    """Format a number compactly (NaN/None as an en dash); other values as text."""
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        if not math.isfinite(value):
            return "–"
        x = float(value)
        if x != 0 and (abs(x) >= 1e5 or abs(x) < 10.0 ** (-digits)):
            return f"{value:.{digits}g}"
        return f"{value:.{digits}f}"
    if isinstance(value, dict | list):
        return json.dumps(value, sort_keys=True)
    return str(value)


def _is_num(value: Any) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)


def _table(headers: Sequence[str], rows: Iterable[Sequence[Any]], *, digits: int = 3) -> str:
    """An HTML table; numeric cells are right-aligned. Cells are escaped here."""
    rows = [list(r) for r in rows]
    numeric = [
        bool(rows) and all(_is_num(r[i]) or r[i] is None for r in rows) for i in range(len(headers))
    ]
    head = "".join(
        f'<th class="num">{_e(h)}</th>' if numeric[i] else f"<th>{_e(h)}</th>"
        for i, h in enumerate(headers)
    )
    body = []
    for row in rows:
        cells = "".join(
            f'<td class="num">{_e(_fmt(v, digits))}</td>'
            if numeric[i]
            else f"<td>{_e(_fmt(v, digits))}</td>"
            for i, v in enumerate(row)
        )
        body.append(f"<tr>{cells}</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _flatten(mapping: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """Nested dicts as ``(dotted.key, value)`` pairs, in insertion order."""
    items: list[tuple[str, Any]] = []
    for key, value in mapping.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            items.extend(_flatten(value, f"{name}."))
        else:
            items.append((name, value))
    return items


def _figure(src: str, alt: str) -> str:
    return f'<img class="fig" src="{_e(src)}" alt="{_e(alt)}">'


def _cards(run: RunDir) -> str:
    dx, up = _trial_means(run.best)
    if dx is None:
        dx = _last(run.history, "best_dx_m")
    if up is None:
        up = _last(run.history, "best_time_s")
    gens = run.history.get("generation", np.empty(0))
    cards = [
        ("best fitness", _fmt(_finite(run.best.get("fitness")))),
        ("best dx [m]", _fmt(dx, 2)),
        ("time up [s]", _fmt(up, 1)),
        ("generations", str(gens.size)),
        ("evaluations", _fmt(_last(run.history, "evaluations"), 0)),
        ("simulated [h]", _fmt((_last(run.history, "sim_seconds") or math.nan) / 3600, 2)),
        ("wall time [min]", _fmt((_last(run.history, "wall_seconds") or math.nan) / 60, 1)),
    ]
    body = "".join(
        f'<div class="card"><div class="k">{_e(k)}</div><div class="v">{_e(v)}</div></div>'
        for k, v in cards
    )
    return f'<section class="cards">{body}</section>'


def _genome_section(best: Mapping[str, Any]) -> str:
    genome = best.get("genome")
    if not isinstance(genome, dict) or not genome:
        return '<section><h2>Best genome</h2><p class="note">best.json has no genome.</p></section>'
    bounds = {name: (lo, hi, unit) for name, lo, hi, unit in gene_bounds()}
    order = [n for n in bounds if n in genome] + [n for n in genome if n not in bounds]
    rows = []
    for name in order:
        value = _finite(genome[name])
        lo, hi, unit = bounds.get(name, (None, None, ""))
        if value is not None and lo is not None and hi is not None and hi > lo:
            frac = (value - lo) / (hi - lo)
            out = " out" if not 0.0 <= frac <= 1.0 else ""
            pct = min(max(frac, 0.0), 1.0) * 100.0
            bar = (
                f'<div class="bar{out}" title="{_e(f"{frac * 100:.0f} % of the range")}">'
                f'<div class="mark" style="left:{pct:.1f}%"></div></div>'
            )
        else:
            bar = ""
        rows.append(
            "<tr>"
            f"<td><code>{_e(name)}</code></td>"
            f'<td class="num">{_e(_fmt(value, 4))}</td>'
            f"<td>{_e(unit)}</td>"
            f'<td class="num">{_e(_fmt(lo))}</td>'
            f'<td class="num">{_e(_fmt(hi))}</td>'
            f"<td>{bar}</td>"
            "</tr>"
        )
    head = (
        '<tr><th>gene</th><th class="num">value</th><th>unit</th><th class="num">lower</th>'
        '<th class="num">upper</th><th>position in [lower, upper]</th></tr>'
    )
    fitness = _fmt(_finite(best.get("fitness")), 4)
    exp = best.get("experiment", "?")
    name = exp.get("name", "?") if isinstance(exp, dict) else exp  # a gait file, or format 1
    return (
        '<section id="genome"><h2>Best genome</h2>'
        f"<p>Fitness <b>{_e(fitness)}</b> (mean over trials) in experiment "
        f"<b>{_e(name)}</b> (its full configuration is in the Configuration section).</p>"
        f"<table><thead>{head}</thead><tbody>{''.join(rows)}</tbody></table></section>"
    )


def _trials_section(best: Mapping[str, Any]) -> str:
    trials = [t for t in (best.get("trials") or []) if isinstance(t, dict)]
    if not trials:
        return (
            '<section id="trials"><h2>Trials of the best genome</h2>'
            '<p class="note">best.json lists no trials.</p></section>'
        )
    flat = [dict(_flatten(t)) for t in trials]
    # Fixed leading columns in a readable order, then whatever else the producer wrote.
    lead = ["seed", "dx_m", "dy_m", "time_s", "fell"]
    columns = [c for c in lead if any(c in f for f in flat)]
    for f in flat:
        columns += [c for c in f if c not in columns]
    headers = [_pretty_header(c) for c in columns]
    rows = [[f.get(c) for c in columns] for f in flat]
    mean = best.get("mean")
    if isinstance(mean, dict):
        fm = dict(_flatten(mean))
        rows.append(["mean"] + [fm.get(c) for c in columns[1:]])
    return (
        '<section id="trials"><h2>Trials of the best genome</h2>'
        "<p>Each trial runs with its own seeded perturbation (initial joint noise, IMU noise, "
        "friction and servo gain scale); FF1–FF4 are the four fitness functions.</p>"
        f'<div class="scroll">{_table(headers, rows)}</div></section>'
    )


_UNIT_SUFFIXES = (
    ("_m", " [m]"),
    ("_s", " [s]"),
    ("_rad", " [rad]"),
    ("_deg", " [deg]"),
    ("_scale", " ×"),
)


def _pretty_header(key: str) -> str:
    """``perturbation.friction_scale`` -> ``friction ×``; ``dx_m`` -> ``dx [m]``."""
    name = key.rsplit(".", 1)[-1]
    if name == "time_s":
        return "time up [s]"
    for suffix, unit in _UNIT_SUFFIXES:
        if name.endswith(suffix) and len(name) > len(suffix):
            name = name[: -len(suffix)] + unit
            break
    return name.replace("_", " ").replace("imu", "IMU")


def _config_section(config: Mapping[str, Any]) -> str:
    if not config:
        return (
            '<section id="config"><h2>Configuration</h2>'
            '<p class="note">config.json is missing.</p></section>'
        )
    versions = config.get("versions")
    rest = {k: v for k, v in config.items() if k != "versions"}
    parts = ['<section id="config"><h2>Configuration</h2><div class="two"><div>']
    # Settings are shown as written (35 s, not 35.000 s): they are inputs, not measurements.
    settings = [(k, f"{v:g}" if isinstance(v, float) else _fmt(v)) for k, v in _flatten(rest)]
    parts.append(_table(["setting", "value"], settings))
    parts.append('</div><div><h3 style="margin-top:0">Versions</h3>')
    if isinstance(versions, dict) and versions:
        parts.append(_table(["package", "version"], _flatten(versions)))
    else:
        parts.append('<p class="note">No versions recorded.</p>')
    parts.append("</div></div></section>")
    return "".join(parts)


def _evaluations_section(run: RunDir) -> str:
    if run.n_evaluations is None:
        return ""
    rows = sorted(run.status_counts.items(), key=lambda kv: -kv[1])
    return (
        '<section id="evaluations"><h2>Evaluations</h2>'
        f"<p>{run.n_evaluations} genomes evaluated "
        '(every one, with genes and per-trial figures, in <a href="evaluations.csv">'
        "evaluations.csv</a>).</p>"
        f'<div class="narrow">{_table(["status", "count"], rows)}</div></section>'
    )


# --------------------------------------------------------------------------- public


def write_report(run_dir: str | os.PathLike[str], *, video_name: str = "best.mp4") -> Path:
    """Write ``DIR/report.html`` and its figures in ``DIR/figures/``.

    The page shows summary figures, the fitness history, the best genome against its bounds,
    the best genome's trials, its foot trajectories, waist and joint tracking (when
    ``best_trial.npz`` exists), the replay video (when ``DIR/<video_name>`` exists), the
    resolved configuration and versions, and the evaluation status counts.

    Args:
        run_dir: The run directory.
        video_name: File name of the replay video inside the run directory (made by
            `marta.reporting.build.build_report`; the page notes its absence).

    Returns:
        Path of ``report.html``.

    Raises:
        MartaInputError: ``run_dir`` is not a run directory, or a file in it is malformed.
    """
    run = RunDir.read(run_dir)
    root = run.path
    figures = root / _FIGURES
    figures.mkdir(exist_ok=True)
    label = run_label(run)

    plots.plot_fitness_history(
        run.history, figures / "history.png", title=f"Fitness per generation — {label}"
    )

    log_path = root / _TRIAL_LOG
    log = plots.load_trial_log(log_path) if log_path.is_file() else None
    video_path = root / video_name
    video_note = (
        "No video yet: <code>marta report DIR</code> renders one when offscreen OpenGL works."
    )

    sections = [
        "<header>"
        f"<h1>Marta run report — {_e(label)}</h1>"
        f"<p>{_e(root.resolve().name)} · fitness {_e(run.config.get('fitness', '?'))} · "
        f"population {_e(run.config.get('population', '?'))} · "
        f"{_e(run.config.get('trials', '?'))} trials × {_e(run.config.get('seconds', '?'))} s"
        f"{_status_badge(run)}</p></header>",
        _cards(run),
        '<section id="history"><h2>Fitness per generation</h2>'
        "<p>Best (green) and mean ± one standard deviation (blue band) of the population.</p>"
        f"{_figure(f'{_FIGURES}/history.png', 'fitness per generation')}</section>",
        _genome_section(run.best),
        _trials_section(run.best),
    ]

    if log is not None:
        plots.plot_foot_trajectories(log, figures / "feet.png")
        plots.plot_waist_angles(log, figures / "waist.png")
        plots.plot_joint_tracking(log, figures / "joints.png")
        duration = float(log["t"][-1] - log["t"][0]) if log["t"].size else 0.0
        sections.append(
            '<section id="gait"><h2>Gait of the best individual</h2>'
            f"<p>Logged trial: {log['t'].size} control steps, {duration:.2f} s "
            '(<a href="best_trial.npz">best_trial.npz</a>).</p>'
            "<h3>Foot trajectories</h3>"
            f"{_figure(f'{_FIGURES}/feet.png', 'foot trajectories')}"
            "<h3>Waist joints (PID)</h3>"
            f"{_figure(f'{_FIGURES}/waist.png', 'waist angles')}"
            "<h3>Joint tracking</h3>"
            f"{_figure(f'{_FIGURES}/joints.png', 'joint targets and angles')}</section>"
        )
    else:
        sections.append(
            '<section id="gait"><h2>Gait of the best individual</h2>'
            '<p class="note">No trial log (best_trial.npz) in this run.</p></section>'
        )

    if video_path.is_file():
        src = _e(video_path.relative_to(root).as_posix())
        sections.append(
            '<section id="video"><h2>Video</h2>'
            f'<video controls preload="metadata" width="640" src="{src}"></video>'
            f'<p><a href="{src}">{_e(video_name)}</a></p></section>'
        )
    else:
        sections.append(
            f'<section id="video"><h2>Video</h2><p class="note">{video_note}</p></section>'
        )

    sections.append(_config_section(run.config))
    sections.append(_evaluations_section(run))
    links = "".join(
        f'<a href="{_e(name)}">{_e(name)}</a>' for name in _LINKED_FILES if (root / name).is_file()
    )
    sections.append(f"<footer>Files: {links}</footer>")

    page = (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{_e(f'Marta report: {label}')}</title><style>{_CSS}</style></head>"
        f"<body><main>{''.join(sections)}</main></body></html>\n"
    )
    out = root / "report.html"
    atomic_write_text(out, page)
    return out


def _status_badge(run: RunDir) -> str:
    """The run's state as `RunDir` reads it: a dead "running" writer shows "stopped"."""
    if not run.status.get("state"):
        return ""
    state = run.state
    cls = "badge running" if state != "complete" else "badge"
    gen = run.status.get("generation")
    text = f"{state}" + (f" (generation {gen})" if gen is not None else "")
    return f' · <span class="{cls}">{_e(text)}</span>'


def _json_safe(value: Any) -> Any:
    """NaN/Inf become None (JSON has no NaN); numpy scalars become Python numbers."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _summary_row(run: RunDir) -> dict[str, Any]:
    dx, up = _trial_means(run.best)
    evaluations = _last(run.history, "evaluations")
    row = {
        "run_dir": str(run.path),
        "label": run_label(run),
        "experiment": _experiment_name(run),
        "optimizer": run.config.get("optimizer"),
        "seed": run.config.get("seed"),
        "fitness_function": run.config.get("fitness"),
        "generations": int(run.history["generation"].size),
        "evaluations": int(evaluations) if evaluations is not None else run.n_evaluations,
        "best_fitness": _finite(run.best.get("fitness")),
        "best_dx_m": dx if dx is not None else _last(run.history, "best_dx_m"),
        "time_up_s": up if up is not None else _last(run.history, "best_time_s"),
    }
    return {k: _json_safe(v) for k, v in row.items()}


def compare_runs(dirs: Sequence[str | os.PathLike[str]]) -> tuple[str, list[dict[str, Any]]]:
    """Summarise several runs side by side.

    Args:
        dirs: Run directories.

    Returns:
        A markdown table with the columns of :data:`COMPARE_COLUMNS` (one row per run, in the
        given order) and the same figures as JSON-able dicts (with ``run_dir``, ``label``,
        ``fitness_function`` and ``generations`` besides).

    Raises:
        MartaInputError: ``dirs`` is empty or one of them is not a run directory.
    """
    if not dirs:
        raise MartaInputError("compare: give at least one run directory")
    return _comparison([RunDir.read(d) for d in dirs])


def _comparison(runs: Sequence[RunDir]) -> tuple[str, list[dict[str, Any]]]:
    """The markdown table and JSON rows of `compare_runs` for runs already read."""
    rows = [_summary_row(run) for run in runs]
    digits = {"best_fitness": 4, "best_dx_m": 2, "time_up_s": 1}
    lines = [
        "| " + " | ".join(h for _, h in COMPARE_COLUMNS) + " |",
        "|"
        + "|".join(
            "---:" if k in digits or k in ("seed", "evaluations") else "---"
            for k, _ in COMPARE_COLUMNS
        )
        + "|",
    ]
    for row in rows:
        cells = []
        for key, _ in COMPARE_COLUMNS:
            value = row[key]
            text = _fmt(value, digits[key]) if key in digits else _fmt(value)
            # A pipe inside a cell would split it in markdown.
            cells.append(text.replace("|", "\\|"))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n", rows


def write_comparison(
    dirs: Sequence[str | os.PathLike[str]], out_dir: str | os.PathLike[str]
) -> dict[str, Path]:
    """Write ``compare.md``, ``compare.json`` and ``compare.png`` for several runs.

    Args:
        dirs: Run directories.
        out_dir: Folder for the three files (created if needed).

    Returns:
        ``{"md": ..., "json": ..., "png": ...}`` paths.

    Raises:
        MartaInputError: ``dirs`` is empty or one of them is not a run directory.
    """
    if not dirs:
        raise MartaInputError("compare: give at least one run directory")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    runs = [RunDir.read(d) for d in dirs]
    table, rows = _comparison(runs)
    labels = [run_label(r) for r in runs]
    # Identical labels (same experiment, optimizer and seed) would make the legend useless.
    counts = Counter(labels)
    labels = [
        f"{lab} ({r.path.name})" if counts[lab] > 1 else lab
        for lab, r in zip(labels, runs, strict=True)
    ]
    paths = {"md": out / "compare.md", "json": out / "compare.json", "png": out / "compare.png"}
    atomic_write_text(paths["md"], table)
    atomic_write_text(paths["json"], json.dumps(rows, indent=2) + "\n")
    plots.plot_run_comparison(
        list(zip(labels, (r.history for r in runs), strict=True)), paths["png"]
    )
    return paths
