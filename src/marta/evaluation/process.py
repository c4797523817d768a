"""The process-pool backend: one spawned worker per CPU, each with its own Simulator.

Workers die with their parent: on Linux each asks the kernel for SIGKILL when the process
that spawned it exits (``prctl(PR_SET_PDEATHSIG)``), so a training killed with ``kill -9``
leaves no orphans; elsewhere a worker checks its parent before each genome.
"""

from __future__ import annotations

import ctypes
import math
import multiprocessing as mp
import os
import signal
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

import numpy as np

from marta.errors import MartaInputError
from marta.evaluation.base import (
    EvalResult,
    EvalSpec,
    Evaluator,
    FaultPlan,
    Progress,
    evaluate_genome,
    evaluate_with_retry,
    fill_failures,
    genome_result,
    genome_trials,
    register_backend,
)

_PR_SET_PDEATHSIG = 1
_PARENT_PID: int | None = None


def _die_with_parent(parent_pid: int) -> None:
    """Worker initializer: exit when the parent does (see the module docstring)."""
    global _PARENT_PID
    _PARENT_PID = parent_pid
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # no prctl: the per-genome check below remains
            pass
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(0)


def _orphan_check() -> None:
    if _PARENT_PID is not None and os.getppid() != _PARENT_PID:
        os._exit(0)


def _work(
    spec: EvalSpec, genome_id: int, genome: list[float], faults: FaultPlan | None
) -> EvalResult:
    _orphan_check()
    return evaluate_with_retry(spec, genome_id, genome, faults)


def _work_again(
    spec: EvalSpec, genome_id: int, genome: list[float], faults: FaultPlan | None
) -> EvalResult:
    _orphan_check()
    return evaluate_genome(spec, genome_id, genome, 2, faults)


def _work_part(
    spec: EvalSpec, genome_id: int, genome: list[float], lo: int, hi: int,
    faults: FaultPlan | None,
) -> list[dict]:  # fmt: skip
    """Trials lo..hi-1 of a genome's first attempt, up to the first that is not "ok"."""
    _orphan_check()
    if faults is not None:
        faults.apply(genome_id, 1)
    return genome_trials(spec, genome_id, genome, lo, hi)


#: Trials of one genome per pool task, at most. A generation of 13 genomes on 2 workers
#: leaves one worker idle while the last genome runs; in parts of 9 trials (the tune
#: stage's 18 in 2, harden's 36 in 4) the batch's end is a part, not a genome. The trials
#: are the same either way: each is a function of (run seed, genome id, trial index).
TRIALS_PER_TASK = 9


def task_parts(trials: int, per_task: int = TRIALS_PER_TASK) -> list[tuple[int, int]]:
    """A genome's trials as contiguous (lo, hi) parts of near-equal size."""
    n = -(-trials // per_task)
    cuts = [round(k * trials / n) for k in range(n + 1)]
    return list(zip(cuts[:-1], cuts[1:], strict=True))


class ProcessEvaluator(Evaluator):
    """A pool of worker processes (default: one per CPU), each with its own Simulator.

    A worker that dies takes its genome with it; the pool is rebuilt and the lost genomes are
    re-run one at a time, so a genome that kills its worker again is identified and marked
    ``crashed`` without taking others down with it.

    Args:
        spec: What is the same for every genome of the run.
        workers: Worker processes; default ``os.cpu_count()``.
        progress: Called with 1 after each genome.
        faults: Test hook (`FaultPlan`).
        trials_per_task: A genome with more trials than this is walked in parts
            (`task_parts`), each its own pool task; the results are the same.
    """

    backend = "process"

    def __init__(
        self,
        spec: EvalSpec,
        workers: int | None = None,
        progress: Progress | None = None,
        faults: FaultPlan | None = None,
        trials_per_task: int = TRIALS_PER_TASK,
    ):
        super().__init__(spec, progress, faults)
        n = (os.cpu_count() or 1) if workers is None else int(workers)
        if n < 1:
            raise MartaInputError(f"workers = {n} must be >= 1")
        if int(trials_per_task) < 1:
            raise MartaInputError(f"trials_per_task = {trials_per_task} must be >= 1")
        self.workers = n
        self.parts = task_parts(spec.trials, int(trials_per_task))
        self._pool: ProcessPoolExecutor | None = None

    def _new_pool(self, n: int) -> ProcessPoolExecutor:
        # spawn: a clean interpreter per worker (no inherited MuJoCo or thread state).
        return ProcessPoolExecutor(
            max_workers=n,
            mp_context=mp.get_context("spawn"),
            initializer=_die_with_parent,
            initargs=(os.getpid(),),
        )

    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = self._new_pool(self.workers)
        return self._pool

    def worker_pids(self) -> list[int]:
        """Process ids of the pool's live workers."""
        if self._pool is None:
            return []
        procs = getattr(self._pool, "_processes", None) or {}
        return [p.pid for p in procs.values() if p.pid is not None]

    def evaluate(self, genome_ids: Sequence[int], genomes: np.ndarray) -> list[EvalResult]:
        """Score a batch across the pool."""
        if len(self.parts) > 1:
            return self._evaluate_in_parts(genome_ids, genomes)
        ids = [int(i) for i in genome_ids]
        gl = [list(map(float, g)) for g in genomes]
        results: dict[int, EvalResult] = {}
        lost: list[int] = []
        pool = self._get_pool()
        futs = {
            pool.submit(_work, self.spec, gid, g, self.faults): k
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

    def _evaluate_in_parts(
        self, genome_ids: Sequence[int], genomes: np.ndarray
    ) -> list[EvalResult]:
        """`evaluate` with each genome's trials in `parts`, each part a pool task.

        Each genome's result is what `evaluate_with_retry` returns: its trials in order up to
        the first that diverged, whose genome is then evaluated again whole (attempt 2).
        """
        spec = self.spec
        ids = [int(i) for i in genome_ids]
        gl = [list(map(float, g)) for g in genomes]
        results: dict[int, EvalResult] = {}
        lost: list[int] = []
        again: list[int] = []
        pool = self._get_pool()
        futs = [
            [pool.submit(_work_part, spec, gid, g, lo, hi, self.faults) for lo, hi in self.parts]
            for gid, g in zip(ids, gl, strict=True)
        ]
        for k, parts in enumerate(futs):
            trials: list[dict] = []
            try:
                for fut in parts:
                    trials += fut.result()
            except BrokenProcessPool:
                lost.append(k)
            except Exception as e:  # a Python error inside the worker: the genome's fault
                results[k] = EvalResult(ids[k], math.nan, [], "crashed", repr(e), 1)
            else:
                if all(t["status"] == "ok" for t in trials):
                    results[k] = genome_result(spec, ids[k], trials, 1)
                else:
                    again.append(k)
            if self._progress and k not in again:
                self._progress(1)
        if lost:
            self._discard_pool()
            for k in lost:
                results[k] = self._retry_alone(ids[k], gl[k])
        if again:  # a trial diverged: the whole genome once more, as evaluate_with_retry does
            pool = self._get_pool()
            retry = {k: pool.submit(_work_again, spec, ids[k], gl[k], self.faults) for k in again}
            broken: list[int] = []
            for k, again_fut in retry.items():
                try:
                    results[k] = again_fut.result()
                except BrokenProcessPool:
                    broken.append(k)
                except Exception as e:
                    results[k] = EvalResult(ids[k], math.nan, [], "crashed", repr(e), 2)
                if self._progress:
                    self._progress(1)
            if broken:  # as for the first pass's lost genomes
                self._discard_pool()
                for k in broken:
                    results[k] = self._retry_alone(ids[k], gl[k])
        return fill_failures([results[k] for k in range(len(ids))])

    def _retry_alone(self, gid: int, g: list[float]) -> EvalResult:
        with self._new_pool(1) as solo:
            try:
                r = solo.submit(_work_again, self.spec, gid, g, self.faults).result()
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


@register_backend("process")
def _make(
    spec: EvalSpec,
    workers: int | None,
    ray_address: str | None,
    progress: Progress | None,
    faults: FaultPlan | None,
) -> Evaluator:
    if ray_address is not None:
        raise MartaInputError("--ray-address applies to --backend ray only")
    return ProcessEvaluator(spec, workers, progress, faults)
