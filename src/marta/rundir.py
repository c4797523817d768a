"""The run-directory format, and the one reader of it.

A run directory (``marta train --out DIR``) holds, each file written atomically:

* ``config.json``: the fully resolved run configuration, versions and seed;
* ``history.csv``: one row per generation (`HISTORY_COLUMNS`);
* ``evaluations.csv``: every genome evaluated, its genes, per-trial figures and fitness
  (`evaluation_columns`);
* ``best.json``: the best genome so far, as a self-describing gait file (`marta.gait`);
* ``checkpoint.json``: the optimizer state (RNG included) and the counters needed to resume;
* ``status.json``: ``{"state", "generation", "pid"}``.

`marta.runs` writes these files; everything that reads them (report, compare, scripts, the
Python API) goes through `RunDir.read`, which knows which rows are committed and whether a
``running`` status is stale.
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from marta.control.tfs import GENE_NAMES
from marta.errors import MartaInputError

CONFIG = "config.json"
HISTORY = "history.csv"
EVALUATIONS = "evaluations.csv"
BEST = "best.json"
CHECKPOINT = "checkpoint.json"
STATUS = "status.json"
#: The files `marta train` writes into a run directory.
RUN_FILES: tuple[str, ...] = (CONFIG, HISTORY, EVALUATIONS, BEST, CHECKPOINT, STATUS)
#: What `marta report` adds to it.
REPORT_FILES: tuple[str, ...] = ("report.html", "figures", "best_trial.npz", "best.mp4")

CHECKPOINT_FORMAT = "marta-checkpoint/1"
HISTORY_COLUMNS: tuple[str, ...] = (
    "generation",
    "evaluations",
    "sim_seconds",
    "wall_seconds",
    "best",
    "mean",
    "std",
    "best_dx_m",
    "best_time_s",
)
#: Per-trial columns of evaluations.csv, each prefixed with ``t<i>_``.
TRIAL_COLUMNS: tuple[str, ...] = ("seed", "dx_m", "dy_m", "time_s", "fell", "fitness")


def evaluation_columns(trials: int, learn: Sequence[str] = ()) -> list[str]:
    """The header of evaluations.csv for `trials` trials per genome.

    Args:
        trials: Trials per genome.
        learn: Learned gains after the genes (`Experiment.learn`), one column each.
    """
    h = [
        "generation",
        "genome_id",
        *GENE_NAMES,
        *learn,
        "fitness",
        "status",
        "attempts",
        "error",
        "mean_dx_m",
        "mean_dy_m",
        "mean_time_s",
    ]
    for i in range(trials):
        h += [f"t{i}_{c}" for c in TRIAL_COLUMNS]
    return h


def read_json_object(path: Path, *, required: bool = True) -> dict[str, Any]:
    """Read a JSON object; an absent optional file gives ``{}``.

    Raises:
        MartaInputError: missing (when required), unreadable, not JSON, or not an object.
    """
    if not path.is_file():
        if required:
            raise MartaInputError(f"{path.parent} is not a run directory (missing {path.name})")
        return {}
    try:
        value = json.loads(path.read_text())
    except (OSError, ValueError, RecursionError) as exc:
        raise MartaInputError(f"cannot read {path}: {exc}") from None
    if not isinstance(value, dict):
        raise MartaInputError(f"{path} must hold a JSON object")
    return value


def _cell(text: str | None) -> float:
    if text is None or text.strip() == "":
        return math.nan
    try:
        return float(text)
    except ValueError:
        return math.nan


def _csv_rows(path: Path, limit: int | None) -> tuple[list[str], list[dict[str, str]]]:
    try:
        with path.open(newline="") as fh:
            reader = csv.DictReader(fh)
            names = list(reader.fieldnames or [])
            rows = list(reader)
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise MartaInputError(f"cannot read {path}: {exc}") from None
    return names, rows if limit is None else rows[:limit]


def read_history(path: Path, rows: int | None = None) -> dict[str, np.ndarray]:
    """history.csv as one float array per column (blank or bad cells are NaN).

    Args:
        path: The CSV file.
        rows: Keep only the first `rows` rows (the committed ones); None keeps all.

    Raises:
        MartaInputError: missing file, no header, or a required column missing.
    """
    if not path.is_file():
        raise MartaInputError(f"history: no such file {path}")
    names, data = _csv_rows(path, rows)
    if not names:
        raise MartaInputError(f"history: {path} is empty (expected a CSV header)")
    missing = [c for c in ("generation", "best", "mean", "std") if c not in names]
    if missing:
        raise MartaInputError(f"history: {path} lacks column(s) {', '.join(missing)}")
    return {n: np.asarray([_cell(r.get(n)) for r in data], dtype=float) for n in names}


def _pid_alive(pid: Any) -> bool:
    if not isinstance(pid, int) or isinstance(pid, bool) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@dataclass
class RunDir:
    """A run directory, parsed (read only).

    Attributes:
        path: The directory.
        config: config.json (empty when absent).
        history: history.csv columns, committed rows only.
        best: best.json (empty when absent and not required).
        status: status.json as written (empty when absent).
        state: "complete", "running" (its writer is alive), "stopped" (recorded as running,
            but its process is gone), "interrupted", "failed" or "unknown".
        checkpoint: The counters of checkpoint.json (without the optimizer state); empty
            when absent, e.g. in a run copied without it.
        status_counts: Evaluations per status value, committed rows only.
        n_evaluations: Committed rows of evaluations.csv (None when the file is absent).
    """

    path: Path
    config: dict[str, Any]
    history: dict[str, np.ndarray]
    best: dict[str, Any]
    status: dict[str, Any] = field(default_factory=dict)
    state: str = "unknown"
    checkpoint: dict[str, Any] = field(default_factory=dict)
    status_counts: dict[str, int] = field(default_factory=dict)
    n_evaluations: int | None = None

    @classmethod
    def read(cls, run_dir: str | os.PathLike[str], *, require_best: bool = True) -> RunDir:
        """Parse a run directory.

        Rows written after the last checkpoint (a generation that was interrupted) are left
        out: they are not part of the run until `marta resume` redoes them.

        Raises:
            MartaInputError: not a directory, or history.csv / best.json missing or bad.
        """
        path = Path(run_dir)
        if not path.is_dir():
            raise MartaInputError(f"{path} is not a run directory (no such directory)")
        if not (path / HISTORY).is_file():
            raise MartaInputError(f"{path} is not a run directory (missing {HISTORY})")
        ck = read_json_object(path / CHECKPOINT, required=False)
        ck = {k: v for k, v in ck.items() if k != "optimizer"}
        h_rows = _count(ck.get("history_rows"))
        e_rows = _count(ck.get("evaluation_rows"))
        status = read_json_object(path / STATUS, required=False)
        run = cls(
            path=path,
            config=read_json_object(path / CONFIG, required=False),
            history=read_history(path / HISTORY, h_rows),
            best=read_json_object(path / BEST, required=require_best),
            status=status,
            state=_state(status),
            checkpoint=ck,
        )
        evaluations = path / EVALUATIONS
        if evaluations.is_file():
            _, rows = _csv_rows(evaluations, e_rows)
            run.n_evaluations = len(rows)
            run.status_counts = dict(Counter((r.get("status") or "?") for r in rows))
        return run

    @property
    def experiment_name(self) -> str | None:
        """The experiment's registry name, from config.json (or best.json)."""
        exp = self.config.get("experiment")
        if isinstance(exp, dict) and isinstance(exp.get("name"), str):
            return exp["name"]
        name = self.best.get("experiment")
        if isinstance(name, dict):
            name = name.get("name")
        return name if isinstance(name, str) else None


def _count(v: Any) -> int | None:
    return v if isinstance(v, int) and not isinstance(v, bool) and v >= 0 else None


def _state(status: dict[str, Any]) -> str:
    s = status.get("state")
    if s == "running":
        return "running" if _pid_alive(status.get("pid")) else "stopped"
    return s if s in ("complete", "interrupted", "failed") else "unknown"
