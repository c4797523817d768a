"""`marta report DIR`: replay the best genome with logging, render it, write the page.

The run directory holds numbers only; the time series and the video of the best individual
are made here by re-running its first trial (same seed, so the same trial the run scored).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from marta.control.tfs import genome_from_dict
from marta.errors import MartaInputError
from marta.experiments import experiment_from_dict
from marta.report.html import write_report
from marta.rollout import run_trial, save_log


def replay_best(run_dir: Path, seconds: float | None = None) -> dict:
    """Re-run trial 0 of the run's best genome with logging; write best_trial.npz.

    Returns:
        The trial log (arrays).
    """
    try:
        best = json.loads((run_dir / "best.json").read_text())
        config = json.loads((run_dir / "config.json").read_text())
    except FileNotFoundError as e:
        raise MartaInputError(f"{run_dir} is not a run directory (missing {e.filename})") from None
    except json.JSONDecodeError as e:
        raise MartaInputError(f"{run_dir}: corrupted JSON ({e})") from None
    exp = experiment_from_dict(config["experiment"])
    genome = genome_from_dict(best["genome"])
    seed = best["trials"][0]["seed"] if best.get("trials") else 0
    r = run_trial(exp, genome, seed, seconds or config.get("seconds", exp.seconds), log=True)
    save_log(r.log, run_dir / "best_trial.npz")
    return r.log


def build_report(run_dir: Path, video: bool = True, seconds: float | None = None) -> Path:
    """Write DIR/report.html, its figures, best_trial.npz and (if GL works) best.mp4."""
    run_dir = Path(run_dir)
    log = replay_best(run_dir, seconds)
    if video:
        from marta.report.video import RenderUnavailable, render_trial_video

        try:
            render_trial_video(log, run_dir / "best.mp4", label=run_dir.name)
        except RenderUnavailable as e:
            print(f"warning: no video: {e}", file=sys.stderr)
    return write_report(run_dir)
