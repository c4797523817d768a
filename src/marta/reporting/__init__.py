"""Run reports: figures, MP4 replays, static HTML, and `marta report DIR` itself.

``plots`` draws, ``video`` renders, ``html`` writes the page and comparisons, ``build``
replays the best genome and runs the three. Run directories are read through
`marta.rundir.RunDir` only.

Names are resolved lazily so that ``import marta.reporting`` stays cheap and, in particular, does
not import matplotlib or mujoco: the video render worker imports ``marta.reporting.video`` in a
fresh interpreter and must get there quickly.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS: dict[str, str] = {
    "load_trial_log": "plots",
    "plot_fitness_history": "plots",
    "plot_foot_trajectories": "plots",
    "plot_joint_tracking": "plots",
    "plot_run_comparison": "plots",
    "plot_waist_angles": "plots",
    "DRIVEN_JOINTS": "plots",
    "RenderUnavailable": "video",
    "ensure_gl": "video",
    "require_gl": "video",
    "render_video": "video",
    "render_trial_video": "video",
    "write_report": "html",
    "compare_runs": "html",
    "write_comparison": "html",
    "build_report": "build",
    "replay_best": "build",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    """Import the submodule that defines ``name`` on first use (PEP 562)."""
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
