"""Scoring genomes: one contract (`base`), three backends that register themselves.

``make_evaluator(spec, backend, workers, ray_address)`` builds an `Evaluator`; the serial,
process-pool and Ray backends give the same results for the same seeds.
"""

from marta.evaluation import process, ray, serial  # noqa: F401  (they register themselves)
from marta.evaluation.base import (
    BACKENDS,
    EvalResult,
    EvalSpec,
    Evaluator,
    FaultPlan,
    evaluate_genome,
    fill_failures,
    make_evaluator,
)
from marta.evaluation.process import ProcessEvaluator
from marta.evaluation.serial import SerialEvaluator

__all__ = [
    "BACKENDS",
    "EvalResult",
    "EvalSpec",
    "Evaluator",
    "FaultPlan",
    "ProcessEvaluator",
    "SerialEvaluator",
    "evaluate_genome",
    "fill_failures",
    "make_evaluator",
]
