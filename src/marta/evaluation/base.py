"""The evaluation contract shared by every backend: spec, result, one genome's trials.

An evaluator ships (spec, genome id, genome) to workers; each worker builds its own Simulator
once and reuses it. A trial's seed is ``rollout.trial_seed(run_seed, genome_id, trial)``, so the
backend and the number of workers never change a result.

Faults cost one evaluation, never the run: a genome whose trial diverges (NaN, MuJoCo warning)
or whose worker dies is retried once; if it fails again it is marked ``diverged`` or
``crashed`` and gets the batch's worst fitness (`fill_failures`).

Backends live in their own modules (`serial`, `process`, `ray`) and register a factory here
with `register_backend`; `make_evaluator` builds one by name.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from marta.errors import MartaInputError
from marta.experiments import Experiment, TrialCondition
from marta.fitness import fitness_of
from marta.rollout import TrialResult, run_trial, trial_seed, trial_stratum
from marta.scenes import write_scene
from marta.sim import SCENE_XML, Simulator

Progress = Callable[[int], None]


@dataclass(frozen=True)
class EvalSpec:
    """What is the same for every genome of a run.

    Attributes:
        experiment: The arm, fully resolved.
        fitness: Fitness name (FF1..FF8).
        trials: Trials per genome.
        seconds: Trial length [s].
        run_seed: Seed of the run.
    """

    experiment: Experiment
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
        return cls(experiment, fitness.upper(), int(trials), float(seconds), int(run_seed))

    @functools.cached_property
    def key(self) -> str:
        """A canonical string for caching per-worker state (computed once per spec)."""
        return json.dumps(self.experiment.to_dict(), sort_keys=True)


@dataclass(frozen=True)
class FaultPlan:
    """Test hook: which genome ids kill their worker process.

    An explicit argument of the evaluator, shipped with each genome; never read from the
    environment.

    Attributes:
        crash: Genome ids that kill the worker on every attempt.
        crash_once: Genome ids that kill the worker on their first attempt only.
    """

    crash: frozenset[int] = frozenset()
    crash_once: frozenset[int] = frozenset()

    def apply(self, genome_id: int, attempt: int) -> None:
        """Kill this process if the plan says so (exit code 13, as a segfault would)."""
        if genome_id in self.crash or (attempt == 1 and genome_id in self.crash_once):
            os._exit(13)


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
_WORKER_CACHE: dict[tuple[str, str], Simulator] = {}
_SCENE_DIR: list[str] = []


def worker_simulator(spec: EvalSpec, condition: TrialCondition | None = None) -> Simulator:
    """This process's Simulator for `spec` under `condition` (built once, then reused).

    A condition's scene is written into a private temporary folder of this process: it is
    a pure function of the condition's arguments, so every worker builds the same floor.
    """
    key = (spec.key, json.dumps(None if condition is None else condition.to_dict()))
    sim = _WORKER_CACHE.get(key)
    if sim is None:
        if not any(k[0] == key[0] for k in _WORKER_CACHE):
            _WORKER_CACHE.clear()  # a new spec: the old simulators are done with
        text = None if condition is None else condition.scene_text()
        path: str | Path = SCENE_XML
        if text is not None:
            if not _SCENE_DIR:
                _SCENE_DIR.append(tempfile.mkdtemp(prefix="marta-scenes-"))
            name = hashlib.sha256(text.encode()).hexdigest()[:16] + ".xml"
            path = write_scene(text, Path(_SCENE_DIR[0]) / name)
        latency = 0.0 if condition is None else condition.latency_ms / 1000.0
        sim = Simulator(spec.experiment.sim_config(latency), path)
        _WORKER_CACHE[key] = sim
    return sim


def genome_trial(
    spec: EvalSpec, genome_id: int, genes: np.ndarray, experiment: Experiment, i: int
) -> TrialResult:
    """Trial `i` of one genome, in this process's Simulator for the trial's condition.

    `genes` and `experiment` are the search vector split by `Experiment.split` (the nine TFS
    genes [rad, s], and the experiment with the learned gains set). Its seed and stratum are
    functions of (run seed, genome id, trial index) only, so a trial is the same whichever
    worker runs it and whatever ran before it there.
    """
    condition = spec.experiment.condition(i)
    sim = worker_simulator(spec, condition)
    seed = trial_seed(spec.run_seed, genome_id, i)
    stratum = trial_stratum(spec.run_seed, genome_id, i, spec.trials)
    push = None if condition is None else condition.push_tuple()
    return run_trial(experiment, genes, seed, spec.seconds, sim=sim, stratum=stratum, push=push)


def genome_trials(
    spec: EvalSpec, genome_id: int, genome: Sequence[float], lo: int = 0, hi: int | None = None
) -> list[dict]:
    """Trials lo..hi-1 (default: all) of one genome, up to the first that is not "ok"."""
    # The search vector may carry learned gains after the nine genes (Experiment.learn).
    g, exp = spec.experiment.split(np.asarray(genome, dtype=np.float64))
    trials = []
    for i in range(lo, spec.trials if hi is None else hi):
        r = genome_trial(spec, genome_id, g, exp, i)
        trials.append(r.to_dict())
        if r.status != "ok":
            break
    return trials


def genome_result(spec: EvalSpec, genome_id: int, trials: list[dict], attempt: int) -> EvalResult:
    """A genome's score from its trials in order (`genome_trials`).

    The trials' mean fitness, or "diverged" with the last trial's error if it was not "ok".
    """
    if trials and trials[-1]["status"] != "ok":
        return EvalResult(genome_id, math.nan, trials, "diverged", trials[-1]["error"], attempt)
    fit = float(np.mean([t["fitness"][spec.fitness] for t in trials]))
    return EvalResult(genome_id, fit, trials, "ok", None, attempt)


def evaluate_genome(
    spec: EvalSpec,
    genome_id: int,
    genome: Sequence[float],
    attempt: int = 1,
    faults: FaultPlan | None = None,
) -> EvalResult:
    """Run all trials of one genome (in whichever process calls it)."""
    if faults is not None:
        faults.apply(genome_id, attempt)
    return genome_result(spec, genome_id, genome_trials(spec, genome_id, genome), attempt)


def evaluate_with_retry(
    spec: EvalSpec, genome_id: int, genome: Sequence[float], faults: FaultPlan | None = None
) -> EvalResult:
    """`evaluate_genome`, once more if the first attempt diverged."""
    r = evaluate_genome(spec, genome_id, genome, 1, faults)
    if r.status == "diverged":
        r = evaluate_genome(spec, genome_id, genome, 2, faults)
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
    """Base class: `evaluate(genome_ids, genomes)` -> results in the same order.

    Args:
        spec: What is the same for every genome of the run.
        progress: Called with 1 after each genome.
        faults: Test hook (`FaultPlan`); None in real runs.
    """

    workers: int = 1
    backend: str = "serial"

    def __init__(
        self, spec: EvalSpec, progress: Progress | None = None, faults: FaultPlan | None = None
    ):
        self.spec = spec
        self._progress = progress
        self.faults = faults

    def evaluate(self, genome_ids: Sequence[int], genomes: np.ndarray) -> list[EvalResult]:
        """Score a batch; failures are already replaced by the batch's worst fitness."""
        raise NotImplementedError

    def worker_pids(self) -> list[int]:
        """Process ids of the live workers (empty when everything runs in this process)."""
        return []

    def close(self) -> None:
        """Release workers."""

    def __enter__(self) -> Evaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class EvaluatorFactory(Protocol):
    """Builds one backend's evaluator."""

    def __call__(
        self,
        spec: EvalSpec,
        workers: int | None,
        ray_address: str | None,
        progress: Progress | None,
        faults: FaultPlan | None,
    ) -> Evaluator:
        """Build the evaluator (see `make_evaluator` for the arguments)."""
        ...


#: Backend name -> factory, filled by the backend modules (`register_backend`).
BACKENDS: dict[str, EvaluatorFactory] = {}


def register_backend(name: str) -> Callable[[EvaluatorFactory], EvaluatorFactory]:
    """Decorator: make a factory available to `make_evaluator` under `name`."""

    def deco(factory: EvaluatorFactory) -> EvaluatorFactory:
        BACKENDS[name] = factory
        return factory

    return deco


def make_evaluator(
    spec: EvalSpec,
    backend: str = "process",
    workers: int | None = None,
    ray_address: str | None = None,
    progress: Progress | None = None,
    faults: FaultPlan | None = None,
) -> Evaluator:
    """Build an evaluator by backend name.

    Raises:
        MartaInputError: unknown backend, bad worker count, or Ray missing.
    """
    try:
        factory = BACKENDS[backend]
    except KeyError:
        raise MartaInputError(f"backend = {backend!r}; allowed: {', '.join(BACKENDS)}") from None
    return factory(spec, workers, ray_address, progress, faults)
