"""Run reports: figures (``plots``), MP4 replays (``video``) and static HTML (``html``).

Names are resolved lazily so that ``import marta.report`` stays cheap and, in particular, does
not import matplotlib or mujoco: the video render worker imports ``marta.report.video`` in a
fresh interpreter and must get there quickly.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS: dict[str, str] = {
    "load_history": "plots",
    "load_trial_log": "plots",
    "plot_fitness_history": "plots",
    "plot_foot_trajectories": "plots",
    "plot_joint_tracking": "plots",
    "plot_run_comparison": "plots",
    "plot_waist_angles": "plots",
    "DRIVEN_JOINTS": "plots",
    "RenderUnavailable": "video",
    "ensure_gl": "video",
    "render_video": "video",
    "render_trial_video": "video",
    "write_report": "html",
    "compare_runs": "html",
    "write_comparison": "html",
    "load_run": "html",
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
