"""Evaluators: score genomes on the serial, process-pool or Ray backend, with the same results.

An evaluator ships (spec, genome id, genome) to workers; each worker builds its own Simulator
once and reuses it. A trial's seed is ``rollout.trial_seed(run_seed, genome_id, trial)``, so the
backend and the number of workers never change a result.

Faults cost one evaluation, never the run: a genome whose trial diverges (NaN, MuJoCo warning)
or whose worker dies is retried once (the crashed pool is rebuilt); if it fails again it is
marked ``diverged`` or ``crashed`` and gets the batch's worst fitness.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field

import numpy as np

from marta.errors import MartaInputError
from marta.experiments import Experiment, experiment_from_dict
from marta.fitness import fitness_of
from marta.rollout import run_trial, trial_seed, trial_stratum
from marta.sim import Simulator

#: Fault injection for tests: "crash:<genome_id>[,<genome_id>]" kills the worker process when
#: it evaluates those genome ids; "crash-once:<id>" only on the first attempt.
FAULT_ENV = "MARTA_FAULT_INJECT"


@dataclass(frozen=True)
class EvalSpec:
    """What is the same for every genome of a run.

    Attributes:
        experiment: The arm (as a dict, `Experiment.to_dict`).
        fitness: Fitness name (FF1..FF5).
        trials: Trials per genome.
        seconds: Trial length [s].
        run_seed: Seed of the run.
    """

    experiment: dict
    fitness: str
    trials: int
    seconds: float
    run_seed: int

    @classmethod
    def make(
        cls, experiment: Experiment, fitness: str, trials: int, seconds: float, run_seed: int
    ) -> EvalSpec:
        """Build a spec, validating the fitness name."""
        fitness_of(fitness)
        return cls(
            experiment.to_dict(), fitness.upper(), int(trials), float(seconds), int(run_seed)
        )

    def key(self) -> str:
        """A canonical string for caching per-worker state."""
        return json.dumps(self.experiment, sort_keys=True)


@dataclass
class EvalResult:
    """The score of one genome.

    Attributes:
        genome_id: Sequential id of the genome in its run.
        fitness: Mean of the trials' fitness (NaN until a failure is replaced by the worst).
        trials: Per-trial figures (`TrialResult.to_dict`).
        status: "ok", "diverged" or "crashed".
        error: What went wrong, if anything.
        attempts: How many times the genome was evaluated.
    """

    genome_id: int
    fitness: float
    trials: list[dict] = field(default_factory=list)
    status: str = "ok"
    error: str | None = None
    attempts: int = 1

    @property
    def sim_seconds(self) -> float:
        """Simulated time spent on this genome [s]."""
        return float(sum(t.get("sim_seconds", 0.0) for t in self.trials))


# ---------------------------------------------------------------- worker side
_WORKER_CACHE: dict[str, tuple[Experiment, Simulator]] = {}


def _worker_sim(spec: EvalSpec) -> tuple[Experiment, Simulator]:
    key = spec.key()
    hit = _WORKER_CACHE.get(key)
    if hit is None:
        exp = experiment_from_dict(spec.experiment)
        hit = (exp, Simulator(exp.sim_config()))
        _WORKER_CACHE.clear()
        _WORKER_CACHE[key] = hit
    return hit


def _maybe_inject_fault(genome_id: int, attempt: int) -> None:
    spec = os.environ.get(FAULT_ENV)
    if not spec:
        return
    kind, _, ids = spec.partition(":")
    if str(genome_id) in ids.split(",") and (
        kind == "crash" or (kind == "crash-once" and attempt == 1)
    ):
        os._exit(13)


def evaluate_genome(
    spec: EvalSpec, genome_id: int, genome: Sequence[float], attempt: int = 1
) -> EvalResult:
    """Run all trials of one genome (in whichever process calls it)."""
    _maybe_inject_fault(genome_id, attempt)
    exp, sim = _worker_sim(spec)
    g = np.asarray(genome, dtype=np.float64)
    trials = []
    for i in range(spec.trials):
        seed = trial_seed(spec.run_seed, genome_id, i)
        stratum = trial_stratum(spec.run_seed, genome_id, i, spec.trials)
        r = run_trial(exp, g, seed, spec.seconds, sim=sim, stratum=stratum)
        trials.append(r.to_dict())
        if r.status != "ok":
            return EvalResult(genome_id, math.nan, trials, "diverged", r.error, attempt)
    fit = float(np.mean([t["fitness"][spec.fitness] for t in trials]))
    return EvalResult(genome_id, fit, trials, "ok", None, attempt)


def _evaluate_with_retry(spec: EvalSpec, genome_id: int, genome: Sequence[float]) -> EvalResult:
    r = evaluate_genome(spec, genome_id, genome, 1)
    if r.status == "diverged":
        r = evaluate_genome(spec, genome_id, genome, 2)
    return r


# ---------------------------------------------------------------- driver side
def fill_failures(results: list[EvalResult]) -> list[EvalResult]:
    """Give failed genomes the batch's worst finite fitness (0 if every genome failed)."""
    finite = [r.fitness for r in results if math.isfinite(r.fitness)]
    worst = min(finite) if finite else 0.0
    for r in results:
        if not math.isfinite(r.fitness):
            r.fitness = worst
    return results


class Evaluator:
    """Base class: `evaluate(genome_ids, genomes)` -> results in the same order."""

    workers: int = 1
    backend: str = "serial"

    def __init__(self, spec: EvalSpec, progress: Callable[[int], None] | None = None):
        self.spec = spec
        self._progress = progress

    def evaluate(self, genome_ids: Sequence[int], genomes: np.ndarray) -> list[EvalResult]:
        """Score a batch; failures are already replaced by the batch's worst fitness."""
        raise NotImplementedError

    def close(self) -> None:
        """Release workers."""

    def __enter__(self) -> Evaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SerialEvaluator(Evaluator):
    """Everything in this process (a crash here is a crash of the caller)."""

    def evaluate(self, genome_ids: Sequence[int], genomes: np.ndarray) -> list[EvalResult]:
        """Score a batch one genome after the other."""
        out = []
        for i, g in zip(genome_ids, genomes, strict=True):
            out.append(_evaluate_with_retry(self.spec, int(i), list(map(float, g))))
            if self._progress:
                self._progress(1)
        return fill_failures(out)


class ProcessEvaluator(Evaluator):
    """A pool of worker processes (default: one per CPU), each with its own Simulator.

    A worker that dies takes its genome with it; the pool is rebuilt and the lost genomes are
    re-run one at a time, so a genome that kills its worker again is identified and marked
    ``crashed`` without taking others down with it.
    """

    backend = "process"

    def __init__(
        self,
        spec: EvalSpec,
        workers: int | None = None,
        progress: Callable[[int], None] | None = None,
    ):
        super().__init__(spec, progress)
        n = (os.cpu_count() or 1) if workers is None else int(workers)
        if n < 1:
            raise MartaInputError(f"workers = {n} must be >= 1")
        self.workers = n
        self._pool: ProcessPoolExecutor | None = None

    def _new_pool(self, n: int) -> ProcessPoolExecutor:
        # spawn: a clean interpreter per worker (no inherited MuJoCo or thread state).
        return ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("spawn"))

    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = self._new_pool(self.workers)
        return self._pool

    def evaluate(self, genome_ids: Sequence[int], genomes: np.ndarray) -> list[EvalResult]:
        """Score a batch across the pool."""
        ids = [int(i) for i in genome_ids]
        gl = [list(map(float, g)) for g in genomes]
        results: dict[int, EvalResult] = {}
        lost: list[int] = []
        pool = self._get_pool()
        futs = {
            pool.submit(_evaluate_with_retry, self.spec, gid, g): k
            for k, (gid, g) in enumerate(zip(ids, gl, strict=True))
        }
        for fut, k in futs.items():
            try:
                results[k] = fut.result()
            except BrokenProcessPool:
                lost.append(k)
            except Exception as e:  # a Python error inside the worker: the genome's fault
                results[k] = EvalResult(ids[k], math.nan, [], "crashed", repr(e), 1)
            if self._progress:
                self._progress(1)
        if lost:
            self._discard_pool()
            for k in lost:
                results[k] = self._retry_alone(ids[k], gl[k])
        return fill_failures([results[k] for k in range(len(ids))])

    def _retry_alone(self, gid: int, g: list[float]) -> EvalResult:
        with self._new_pool(1) as solo:
            try:
                r = solo.submit(evaluate_genome, self.spec, gid, g, 2).result()
                r.attempts = 2
                return r
            except BrokenProcessPool:
                return EvalResult(
                    gid, math.nan, [], "crashed", "worker process died twice on this genome", 2
                )

    def _discard_pool(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def close(self) -> None:
        """Shut the pool down."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


BACKENDS = ("serial", "process", "ray")


def make_evaluator(
    spec: EvalSpec,
    backend: str = "process",
    workers: int | None = None,
    ray_address: str | None = None,
    progress: Callable[[int], None] | None = None,
) -> Evaluator:
    """Build an evaluator by backend name.

    Raises:
        MartaInputError: unknown backend, bad worker count, or Ray missing.
    """
    if backend == "serial":
        return SerialEvaluator(spec, progress)
    if backend == "process":
        return ProcessEvaluator(spec, workers, progress)
    if backend == "ray":
        from marta.ray_backend import RayEvaluator

        return RayEvaluator(spec, workers, ray_address, progress)
    raise MartaInputError(f"backend = {backend!r}; allowed: {', '.join(BACKENDS)}")
