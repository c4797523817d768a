"""Optimizers behind one ask/tell protocol: steady-state GA, CMA-ES and MAP-Elites.

Importing this package registers every optimizer in :data:`OPTIMIZERS`, the GA first
(the thesis's optimizer, so listings and help texts show it first).
"""

from marta.optim.base import (
    OPTIMIZERS,
    Optimizer,
    OptimizerResult,
    StateMismatchError,
    make_optimizer,
    optimizer_from_state,
    run_optimizer,
)
from marta.optim.ga import GeneticAlgorithm

# isort: split
from marta.optim.cmaes import CMAES
from marta.optim.qd import MapElites

__all__ = [
    "CMAES",
    "OPTIMIZERS",
    "GeneticAlgorithm",
    "MapElites",
    "Optimizer",
    "OptimizerResult",
    "StateMismatchError",
    "make_optimizer",
    "optimizer_from_state",
    "run_optimizer",
]
