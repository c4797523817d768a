"""Optimizers behind one ask/tell protocol: a steady-state GA (GALib semantics) and CMA-ES.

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

__all__ = [
    "CMAES",
    "OPTIMIZERS",
    "GeneticAlgorithm",
    "Optimizer",
    "OptimizerResult",
    "StateMismatchError",
    "make_optimizer",
    "optimizer_from_state",
    "run_optimizer",
]
