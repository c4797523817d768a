"""The serial backend: everything in the calling process."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from marta.evaluation.base import (
    EvalResult,
    EvalSpec,
    Evaluator,
    FaultPlan,
    Progress,
    evaluate_with_retry,
    fill_failures,
    register_backend,
)


class SerialEvaluator(Evaluator):
    """Everything in this process (a crash here is a crash of the caller)."""

    def evaluate(self, genome_ids: Sequence[int], genomes: np.ndarray) -> list[EvalResult]:
        """Score a batch one genome after the other."""
        out = []
        for i, g in zip(genome_ids, genomes, strict=True):
            out.append(evaluate_with_retry(self.spec, int(i), list(map(float, g)), self.faults))
            if self._progress:
                self._progress(1)
        return fill_failures(out)


@register_backend("serial")
def _make(
    spec: EvalSpec,
    workers: int | None,
    ray_address: str | None,
    progress: Progress | None,
    faults: FaultPlan | None,
) -> Evaluator:
    return SerialEvaluator(spec, progress, faults)
