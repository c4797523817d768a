"""`marta report DIR`: replay the best genome with logging, render it, write the page.

The run directory holds numbers only; the time series and the video of the best individual
are made here by re-running its first trial (same seed, so the same trial the run scored).
Each stage prints a progress line on stderr.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from marta.control.tfs import genome_from_dict
from marta.errors import MartaInputError
from marta.experiments import experiment_from_dict
from marta.progress import ProgressBar, progress
from marta.reporting.html import write_report
from marta.rollout import run_trial, save_log
from marta.rundir import RunDir

#: The logged replay of the best genome, beside the run's own files.
TRIAL_LOG = "best_trial.npz"
#: The replay video.
VIDEO = "best.mp4"


def _say(message: str, quiet: bool) -> None:
    if not quiet:
        print(f"report: {message}", file=sys.stderr, flush=True)


def replay_best(
    run_dir: str | Path, seconds: float | None = None, *, quiet: bool = False
) -> dict[str, np.ndarray]:
    """Re-run trial 0 of the run's best genome with logging; write ``best_trial.npz``.

    Args:
        run_dir: The run directory.
        seconds: Trial length [s]; default the run's own (config.json).
        quiet: Print no progress line.

    Returns:
        The trial log (`marta.rollout.TRIAL_LOG_KEYS`).

    Raises:
        MartaInputError: Not a run directory, or config.json / best.json unusable.
    """
    run = RunDir.read(run_dir)
    if not isinstance(run.config.get("experiment"), dict):
        raise MartaInputError(f"{run.path}: config.json lacks the resolved experiment")
    genome_doc = run.best.get("genome")
    if not isinstance(genome_doc, dict):
        raise MartaInputError(f"{run.path}: best.json has no genome")
    exp = experiment_from_dict(run.config["experiment"])
    genome = genome_from_dict(genome_doc)
    trials = run.best.get("trials")
    seed = trials[0]["seed"] if isinstance(trials, list) and trials else 0
    length = seconds or run.config.get("seconds", exp.seconds)
    _say(f"replaying the best genome ({exp.name}, seed {seed}, {length:g} s) ...", quiet)
    t0 = time.perf_counter()
    log = run_trial(exp, genome, seed, length, log=True).require_log()
    save_log(log, run.path / TRIAL_LOG)
    _say(
        f"replay done in {time.perf_counter() - t0:.1f} s ({log['t'].size} control steps) "
        f"-> {run.path / TRIAL_LOG}",
        quiet,
    )
    return log


def _frame_progress(quiet: bool) -> tuple[Callable[[int, int], None], Callable[[], None]]:
    """A `render_video` progress callback drawing a frame bar, and its closer."""
    bar: ProgressBar | None = None

    def on_frame(done: int, total: int) -> None:
        nonlocal bar
        if bar is None:
            bar = progress(total, desc="report: video", unit="frame", quiet=quiet)
        bar.update(1)

    def close() -> None:
        if bar is not None:
            bar.close()

    return on_frame, close


def build_report(
    run_dir: str | Path, video: bool = True, seconds: float | None = None, *, quiet: bool = False
) -> Path:
    """Write DIR/report.html, its figures, best_trial.npz and (if GL works) best.mp4.

    OpenGL is checked before the replay: without it the report is written without a video
    and a warning says what to install.

    Args:
        run_dir: The run directory.
        video: Render the replay video.
        seconds: Replay length [s]; default the run's.
        quiet: Print no progress lines (warnings still go to stderr).

    Returns:
        Path of report.html.

    Raises:
        MartaInputError: Not a run directory, or one of its files is malformed.
    """
    run_dir = Path(run_dir)
    if video:
        from marta.reporting.video import require_gl

        try:
            require_gl()
        except MartaInputError as e:
            print(f"warning: no video: {e}", file=sys.stderr)
            video = False
    log = replay_best(run_dir, seconds, quiet=quiet)
    if video:
        from marta.reporting.video import RenderUnavailable, render_trial_video

        _say(f"rendering {VIDEO} ...", quiet)
        on_frame, close = _frame_progress(quiet)
        try:
            render_trial_video(log, run_dir / VIDEO, label=run_dir.name, progress=on_frame)
        except RenderUnavailable as e:
            print(f"warning: no video: {e}", file=sys.stderr)
        finally:
            close()
    _say("writing the figures and report.html ...", quiet)
    t0 = time.perf_counter()
    page = write_report(run_dir, video_name=VIDEO)
    _say(f"done in {time.perf_counter() - t0:.1f} s -> {page}", quiet)
    return page
