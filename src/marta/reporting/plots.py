"""Static figures of a run: fitness history, foot trajectories, waist and joint tracking.

Every figure is built on a bare :class:`matplotlib.figure.Figure` and saved through the Agg
canvas, so nothing here touches pyplot's global state or the importer's backend: a caller with
an interactive backend (``marta view``) keeps it, and a headless CI run needs no display.

Each ``plot_*`` function takes its data explicitly (arrays or mappings of arrays: a run's
history from `marta.rundir.RunDir` / `marta.rundir.read_history`, a trial log from
:func:`load_trial_log`) plus an output path, writes one PNG and returns the path.
"""

from __future__ import annotations

import io
import math
import os
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from marta import robot
from marta.atomic import atomic_write_bytes
from marta.control.decoupled import TFS_JOINTS
from marta.errors import MartaInputError

__all__ = [
    "DRIVEN_JOINTS",
    "load_trial_log",
    "plot_fitness_history",
    "plot_foot_trajectories",
    "plot_joint_tracking",
    "plot_run_comparison",
    "plot_waist_angles",
]

#: Joints the decoupled controller actually drives (the rest hold their home pose); these are
#: the ones worth a tracking panel.
DRIVEN_JOINTS: tuple[str, ...] = robot.WAIST_JOINTS + tuple(
    j
    for left in robot.LEG_JOINTS["left"] + robot.ARM_JOINTS["left"]
    if left in TFS_JOINTS
    for j in (left, "right_" + left.removeprefix("left_"))
)

_WAIST_LABELS = ("yaw", "roll", "pitch")
# One colour per foot everywhere, so the foot plots and the video legend agree at a glance.
_FOOT_COLOURS = {"left": "#1f77b4", "right": "#d62728"}
_DPI = 100


def _new_figure(width_in: float, height_in: float, *, constrained: bool = True) -> Figure:
    """Return a figure attached to its own Agg canvas (constrained layout by default)."""
    fig = Figure(figsize=(width_in, height_in), dpi=_DPI,
                 layout="constrained" if constrained else None)  # fmt: skip
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, out_path: str | os.PathLike[str]) -> Path:
    """Save ``fig`` as PNG at exactly its nominal pixel size and return the path."""
    path = Path(out_path)
    # A fixed dpi and no bbox_inches="tight" keep the PNG at figsize * dpi pixels, which the
    # HTML report relies on for a stable layout.
    buf = io.BytesIO()
    fig.savefig(buf, dpi=_DPI, format="png")
    # Line plots need few colours: a 256-colour palette PNG is ~3x smaller and looks the
    # same, which keeps committed run reports small.
    from PIL import Image

    buf.seek(0)
    png = io.BytesIO()
    with Image.open(buf) as im:
        im.convert("RGB").quantize(colors=256, dither=Image.Dither.NONE).save(
            png, format="png", optimize=True
        )
    # Through the one writer: a reader never sees half a PNG, a link at the name is replaced.
    return atomic_write_bytes(path, png.getvalue())


def _style(ax, *, xlabel: str, ylabel: str, title: str | None = None) -> None:
    """Apply the common axis labels and a light grid."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(True, alpha=0.3)


# --------------------------------------------------------------------------- loaders


def load_trial_log(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Load and validate a trial log written with ``np.savez`` (``best_trial.npz``).

    The file is opened with ``allow_pickle=False``: a log never needs Python objects, and
    refusing them means a hostile file cannot run code.

    Args:
        path: The ``.npz`` file.

    Returns:
        Key -> array, with ``t`` (n,) [s], ``qpos`` (n, nq), ``foot_pos`` (n, 2, 3) [m],
        ``ref_xy`` (n, 2) [m], ``trunk_rpy`` (n, 3) [rad], ``tilt_deg`` (n,) [deg],
        ``waist_q`` and ``waist_target`` (n, 3) [rad], ``q`` and ``targets`` (n, J) [rad],
        ``joint_names`` (J,) str (the keys of `marta.rollout.TRIAL_LOG_KEYS`), plus any
        extra arrays the file holds.

    Raises:
        MartaInputError: Missing file, unreadable archive, missing key or inconsistent shapes.
    """
    path = Path(path)
    if not path.is_file():
        raise MartaInputError(f"trial log: no such file {path}")
    try:
        with np.load(path, allow_pickle=False) as npz:
            log = {key: npz[key] for key in npz.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise MartaInputError(f"trial log: cannot read {path}: {exc}") from exc
    from marta.rollout import TRIAL_LOG_KEYS

    missing = [key for key in TRIAL_LOG_KEYS if key not in log]
    if missing:
        raise MartaInputError(f"trial log: {path} lacks array(s) {', '.join(missing)}")

    t = np.asarray(log["t"], dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise MartaInputError(f"trial log: 't' must be a non-empty 1-D array, got {t.shape}")
    if t.size > 1 and np.any(np.diff(t) < 0):
        raise MartaInputError("trial log: 't' must be non-decreasing")
    n = t.size
    n_joints = len(log["joint_names"])
    expected = {
        "qpos": (n, None),
        "foot_pos": (n, 2, 3),
        "ref_xy": (n, 2),
        "trunk_rpy": (n, 3),
        "tilt_deg": (n,),
        "waist_q": (n, 3),
        "waist_target": (n, 3),
        "q": (n, n_joints),
        "targets": (n, n_joints),
    }
    for key, shape in expected.items():
        got = log[key].shape
        if len(got) != len(shape) or any(
            e is not None and e != g for e, g in zip(shape, got, strict=True)
        ):
            want = "(" + ", ".join("*" if e is None else str(e) for e in shape) + ")"
            raise MartaInputError(f"trial log: '{key}' has shape {got}, expected {want}")
    if log["joint_names"].dtype.kind not in "US":
        raise MartaInputError("trial log: 'joint_names' must be an array of strings")
    log["t"] = t
    log["joint_names"] = log["joint_names"].astype(str)
    return log


# --------------------------------------------------------------------------- plots


def plot_fitness_history(
    history: Mapping[str, np.ndarray],
    out_path: str | os.PathLike[str],
    *,
    title: str = "Fitness per generation",
) -> Path:
    """Plot best and mean ± std fitness per generation (thesis Fig. 32/34).

    Args:
        history: Columns ``generation``, ``best``, ``mean``, ``std`` (`RunDir.history`).
        out_path: Where to write the PNG (900 × 450 px).
        title: Figure title.

    Returns:
        ``out_path`` as a :class:`~pathlib.Path`.
    """
    gen = np.asarray(history["generation"], dtype=float)
    best = np.asarray(history["best"], dtype=float)
    mean = np.asarray(history["mean"], dtype=float)
    std = np.nan_to_num(np.asarray(history["std"], dtype=float))

    fig = _new_figure(9.0, 4.5)
    ax = fig.add_subplot()
    ax.fill_between(gen, mean - std, mean + std, color="#1f77b4", alpha=0.2, label="mean ± std")
    ax.plot(gen, mean, color="#1f77b4", lw=1.8, label="mean")
    ax.plot(
        gen,
        best,
        color="#2ca02c",
        lw=1.8,
        marker="o" if gen.size < 30 else None,
        ms=3,
        label="best",
    )
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # generations are whole numbers
    _style(ax, xlabel="generation", ylabel="fitness", title=title)
    if gen.size == 1:
        # A single point would otherwise collapse the x axis to zero width.
        ax.set_xlim(gen[0] - 1, gen[0] + 1)
    ax.legend(loc="best")
    return _save(fig, out_path)


def plot_foot_trajectories(
    log: Mapping[str, np.ndarray],
    out_path: str | os.PathLike[str],
    *,
    title: str = "Foot trajectories of the best individual",
) -> Path:
    """Plot both feet in the sagittal (x–z) and ground (x–y) planes (thesis Fig. 31/33).

    Args:
        log: Trial log with ``foot_pos`` (n, 2, 3) [m] (left, right) and optionally ``ref_xy``
            (n, 2) [m], the mid-ankle reference drawn dashed in the ground plane.
        out_path: Where to write the PNG (1000 × 700 px).
        title: Figure title.

    Returns:
        ``out_path`` as a :class:`~pathlib.Path`.
    """
    feet = np.asarray(log["foot_pos"], dtype=float)
    fig = _new_figure(10.0, 7.0)
    ax_xz, ax_xy = fig.subplots(2, 1, sharex=True)
    for i, side in enumerate(("left", "right")):
        colour = _FOOT_COLOURS[side]
        ax_xz.plot(feet[:, i, 0], feet[:, i, 2], color=colour, lw=1.2, label=f"{side} foot")
        ax_xy.plot(feet[:, i, 0], feet[:, i, 1], color=colour, lw=1.2, label=f"{side} foot")
        # Mark where each foot started so the direction of travel is obvious.
        ax_xy.plot(feet[0, i, 0], feet[0, i, 1], "o", color=colour, ms=5)
    if "ref_xy" in log:
        ref = np.asarray(log["ref_xy"], dtype=float)
        ax_xy.plot(ref[:, 0], ref[:, 1], "--", color="0.3", lw=1.0, label="mid-ankle reference")
    _style(ax_xz, xlabel="forward x [m]", ylabel="height z [m]", title="side view (x–z)")
    _style(ax_xy, xlabel="forward x [m]", ylabel="lateral y [m]", title="top view (x–y)")
    # sharex hides the upper tick labels by default; each panel should read on its own.
    ax_xz.tick_params(labelbottom=True)
    # One legend for both panels, outside the axes: inside it would hide a foot's path.
    handles, labels = ax_xy.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=len(labels))
    fig.suptitle(title, fontsize="large")
    return _save(fig, out_path)


def plot_waist_angles(
    log: Mapping[str, np.ndarray],
    out_path: str | os.PathLike[str],
    *,
    title: str = "Waist joint angles (PID tracking)",
) -> Path:
    """Plot the waist yaw/roll/pitch angles, actual vs target, in degrees (thesis Fig. 30).

    Args:
        log: Trial log with ``t`` (n,) [s], ``waist_q`` and ``waist_target`` (n, 3) [rad].
        out_path: Where to write the PNG (1000 × 700 px).
        title: Figure title.

    Returns:
        ``out_path`` as a :class:`~pathlib.Path`.
    """
    t = np.asarray(log["t"], dtype=float)
    actual = np.degrees(np.asarray(log["waist_q"], dtype=float))
    target = np.degrees(np.asarray(log["waist_target"], dtype=float))
    fig = _new_figure(10.0, 7.0)
    axes = fig.subplots(3, 1, sharex=True)
    for k, ax in enumerate(axes):
        ax.plot(t, actual[:, k], color="#1f77b4", lw=1.2, label="actual")
        ax.plot(t, target[:, k], "--", color="#ff7f0e", lw=1.2, label="target")
        _style(ax, xlabel="", ylabel=f"{_WAIST_LABELS[k]} [deg]")
    axes[-1].set_xlabel("time [s]")
    axes[0].legend(loc="upper right", ncols=2)
    fig.suptitle(title, fontsize="large")
    return _save(fig, out_path)


def plot_joint_tracking(
    log: Mapping[str, np.ndarray],
    out_path: str | os.PathLike[str],
    *,
    joints: Sequence[str] = DRIVEN_JOINTS,
    ncols: int = 3,
    title: str = "Driven joints: target vs actual",
) -> Path:
    """Plot target and actual angle of each driven joint in a grid of small panels.

    Args:
        log: Trial log with ``t`` (n,) [s], ``q`` and ``targets`` (n, J) [rad] and
            ``joint_names`` (J,).
        out_path: Where to write the PNG (1200 px wide, 210 px per row of panels).
        joints: Joint names to show, in panel order; names absent from the log are skipped.
        ncols: Panels per row.
        title: Figure title.

    Returns:
        ``out_path`` as a :class:`~pathlib.Path`.

    Raises:
        MartaInputError: None of ``joints`` is in the log.
    """
    names = [str(n) for n in np.asarray(log["joint_names"]).tolist()]
    index = {name: i for i, name in enumerate(names)}
    shown = [j for j in joints if j in index]
    if not shown:
        raise MartaInputError(f"joint tracking: none of {list(joints)} is in the log's joints")
    t = np.asarray(log["t"], dtype=float)
    q = np.degrees(np.asarray(log["q"], dtype=float))
    target = np.degrees(np.asarray(log["targets"], dtype=float))

    nrows = math.ceil(len(shown) / ncols)
    height = 0.6 + 2.1 * nrows
    # Fixed margins, not constrained layout: a grid of equal panels needs no solver, and
    # the solver's text measuring was about 40 % of this plot's time (3.4 -> 1.9 s).
    fig = _new_figure(12.0, height, constrained=False)
    fig.subplots_adjust(left=0.06, right=0.99, bottom=0.45 / height, top=1.0 - 0.75 / height,
                        wspace=0.22, hspace=0.32)  # fmt: skip
    axes = np.atleast_1d(fig.subplots(nrows, ncols, sharex=True, squeeze=False)).ravel()
    for ax, name in zip(axes, shown, strict=False):
        j = index[name]
        ax.plot(t, q[:, j], color="#1f77b4", lw=1.0, label="actual")
        ax.plot(t, target[:, j], "--", color="#ff7f0e", lw=1.0, label="target")
        ax.set_title(name, fontsize="medium")
        ax.set_ylabel("[deg]")
        ax.grid(True, alpha=0.3)
    for ax in axes[len(shown) :]:
        ax.set_visible(False)
    # Only the bottom visible panel in each column needs a time label.
    for col in range(ncols):
        column = [axes[r * ncols + col] for r in range(nrows) if r * ncols + col < len(shown)]
        if column:
            column[-1].set_xlabel("time [s]")
            column[-1].tick_params(labelbottom=True)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper right", ncols=2)
    fig.suptitle(title, fontsize="large")
    return _save(fig, out_path)


def plot_run_comparison(
    runs: Sequence[tuple[str, Mapping[str, np.ndarray]]],
    out_path: str | os.PathLike[str],
    *,
    title: str = "Mean (solid) and best (dashed) fitness per generation",
) -> Path:
    """Plot mean (solid) and best (dashed) fitness per generation of several runs (Fig. 34).

    Args:
        runs: ``(label, history)`` pairs; each history has ``generation``, ``mean``, ``best``.
        out_path: Where to write the PNG (1000 × 550 px).
        title: Figure title.

    Returns:
        ``out_path`` as a :class:`~pathlib.Path`.

    Raises:
        MartaInputError: ``runs`` is empty.
    """
    if not runs:
        raise MartaInputError("comparison: need at least one run")
    fig = _new_figure(10.0, 5.5)
    ax = fig.add_subplot()
    colours = [f"C{i % 10}" for i in range(len(runs))]
    for (label, history), colour in zip(runs, colours, strict=True):
        gen = np.asarray(history["generation"], dtype=float)
        ax.plot(gen, np.asarray(history["mean"], dtype=float), color=colour, lw=1.8, label=label)
        ax.plot(gen, np.asarray(history["best"], dtype=float), "--", color=colour, lw=1.2)
    _style(ax, xlabel="generation", ylabel="fitness", title=title)
    runs_legend = ax.legend(loc="upper left", fontsize="small", title="run")
    ax.add_artist(runs_legend)
    # A second, colourless legend explains the line styles once for all runs.
    styles = [Line2D([], [], color="0.2", lw=1.8), Line2D([], [], color="0.2", lw=1.2, ls="--")]
    ax.legend(styles, ["mean", "best"], loc="lower right", fontsize="small")
    return _save(fig, out_path)
