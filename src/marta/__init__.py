"""Marta: a decoupled, model-free walking controller for the Marta humanoid in MuJoCo.

The Python API (see docs/api.md), loaded on first use so that ``import marta.control``
stays free of MuJoCo::

    import marta
    gait = marta.load_gait()                            # the shipped gait
    res = marta.walk(gait, trials=3, seconds=35, seed=2027)
    run = marta.train("EXP-05", out="runs/x", preset="quick")
    marta.report(run.path)
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.2.0"

_API = (
    "Push",
    "StandResult",
    "TrainResult",
    "WalkResult",
    "compare",
    "experiments",
    "info",
    "load_gait",
    "report",
    "resume",
    "save_gait",
    "stand",
    "train",
    "walk",
)
_OTHER = {
    "Gait": "marta.gait",
    "TrainConfig": "marta.config",
    "resolve": "marta.config",
    "MartaInputError": "marta.errors",
    "Recipe": "marta.recipes",
    "RecipeResult": "marta.recipes",
    "train_recipe": "marta.recipes",
    "resume_recipe": "marta.recipes",
    "check_bar": "marta.robustness",
}
__all__ = [
    "Gait",
    "MartaInputError",
    "Push",
    "Recipe",
    "RecipeResult",
    "StandResult",
    "TrainConfig",
    "TrainResult",
    "WalkResult",
    "__version__",
    "check_bar",
    "compare",
    "experiments",
    "info",
    "load_gait",
    "report",
    "resolve",
    "resume",
    "resume_recipe",
    "save_gait",
    "stand",
    "train",
    "train_recipe",
    "walk",
]

if TYPE_CHECKING:
    from marta.api import (
        Push,
        StandResult,
        TrainResult,
        WalkResult,
        compare,
        experiments,
        info,
        load_gait,
        report,
        resume,
        save_gait,
        stand,
        train,
        walk,
    )
    from marta.config import TrainConfig, resolve
    from marta.errors import MartaInputError
    from marta.gait import Gait
    from marta.recipes import Recipe, RecipeResult, resume_recipe, train_recipe
    from marta.robustness import check_bar


def __getattr__(name: str) -> Any:
    if name in _API:
        return getattr(importlib.import_module("marta.api"), name)
    if name in _OTHER:
        return getattr(importlib.import_module(_OTHER[name]), name)
    raise AttributeError(f"module 'marta' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
