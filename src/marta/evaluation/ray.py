"""The Ray backend: one actor per CPU, each with its own Simulator, on one machine or many.

`RayEvaluator` gives the same results as the process pool for the same seeds: an actor runs
exactly `evaluation.base.evaluate_genome` and trial seeds come from (run seed, genome id, trial),
never from the actor or the node.

Scheduling is pull-based: each actor has at most one genome in flight and gets the next one
when it answers. Genomes differ a lot in cost (a fall ends a trial early), so this balances
the load, and an actor that dies takes only its own genome with it.

Faults mirror `ProcessEvaluator`: a dead actor is restarted by Ray (``max_restarts=-1``) and
the genome it was running is re-run once with ``attempt=2`` (our own resubmission, not Ray's
``max_task_retries``, so that a `FaultPlan` crash_once sees the second attempt); a
genome that kills its actor twice is marked ``crashed``. A Python error inside an evaluation
is the genome's fault and is marked ``crashed`` straight away.

Ray is optional (``pip install 'marta[ray]'``); this module imports it only when an evaluator
is built.
"""

from __future__ import annotations

import logging
import math
import os
from collections import deque
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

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
    register_backend,
    worker_simulator,
)

INSTALL_HINT = "install the ray extra: pip install 'marta[ray]'"
#: How long to wait for the actors to start (worker process, imports, model compile) [s].
ACTOR_START_TIMEOUT_S = 180.0


def import_ray() -> Any:
    """Import Ray or explain how to get it.

    Raises:
        MartaInputError: Ray is not installed.
    """
    try:
        import ray
    except ImportError:
        raise MartaInputError(f"the ray backend needs Ray: {INSTALL_HINT}") from None
    return ray


def _quiet_env() -> None:
    # No usage-stats prompt or upload attempt (machines here may be offline).
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")


def _messages_to_stderr(ray: Any) -> None:
    """Send the driver's background Ray messages to stderr instead of stdout.

    Even with ``log_to_driver=False`` the driver prints cluster errors (e.g. "(raylet) A worker
    died ...") on *stdout* from a background thread, which would corrupt the one JSON object
    that ``marta ... --json`` prints there (docs/DESIGN.md). Ray offers no switch for this, so the
    module-level printer is wrapped once; if a future Ray moves it, nothing is patched.
    """
    w = getattr(getattr(ray, "_private", None), "worker", None)
    orig = getattr(w, "print_to_stdstream", None)
    if orig is None or getattr(orig, "_marta_stderr", False):
        return

    def to_stderr(data: dict, *args: Any, **kw: Any) -> Any:
        return orig({**data, "is_err": True}, *args, **kw)

    to_stderr._marta_stderr = True  # type: ignore[attr-defined]
    w.print_to_stdstream = to_stderr  # type: ignore[union-attr]


def init_local_ray(num_cpus: int) -> None:
    """Start a private local Ray instance on loopback (no dashboard, quiet logs).

    ``address="local"`` always starts a new instance, even when another Ray runs on this
    machine (``address=None`` would join the latest one found in /tmp/ray or RAY_ADDRESS).

    Args:
        num_cpus: CPUs the instance advertises (one actor each).
    """
    ray = import_ray()
    _quiet_env()
    _messages_to_stderr(ray)
    ray.init(
        address="local",
        num_cpus=int(num_cpus),
        include_dashboard=False,
        log_to_driver=False,
        configure_logging=True,
        logging_level=logging.WARNING,
        _node_ip_address="127.0.0.1",
    )


@contextmanager
def local_ray(num_cpus: int) -> Iterator[None]:
    """Context manager around `init_local_ray` that shuts the instance down on exit.

    Evaluators built inside it reuse the running instance (and leave it running), which lets
    `marta bench` pay Ray's ~4 s start-up once for every worker count.
    """
    ray = import_ray()
    started = not ray.is_initialized()
    if started:
        init_local_ray(num_cpus)
    try:
        yield
    finally:
        if started:
            ray.shutdown()


class _EvalWorker:
    """The actor body: a process that keeps its Simulator between genomes.

    Args:
        spec: The run's spec; the Simulator is built now so that start-up (imports, model
            compile) is not charged to the first genome.
    """

    def __init__(self, spec: EvalSpec):
        worker_simulator(spec)

    def node_id(self) -> str:
        """The Ray node this actor runs on."""
        import ray

        return ray.get_runtime_context().get_node_id()

    def pid(self) -> int:
        """The actor's process id (on its node)."""
        return os.getpid()

    def evaluate(
        self,
        spec: EvalSpec,
        genome_id: int,
        genome: list[float],
        attempt: int,
        faults: FaultPlan | None,
    ) -> EvalResult:
        """All trials of one genome; `attempt` 2 is the re-run after a dead actor."""
        if attempt == 1:
            return evaluate_with_retry(spec, genome_id, genome, faults)
        r = evaluate_genome(spec, genome_id, genome, attempt, faults)
        r.attempts = attempt
        return r


class RayEvaluator(Evaluator):
    """Score genomes on Ray actors (default: one per CPU of the cluster).

    Args:
        spec: What is the same for every genome of the run.
        workers: Number of actors (one CPU each); default: every CPU of the cluster (of the
            local instance: ``os.cpu_count()``).
        address: Address of an existing cluster ("host:port", as ``ray start`` prints it);
            None starts a private local instance on 127.0.0.1 that `close` shuts down.
        progress: Called with 1 after each genome.

    Raises:
        MartaInputError: Ray is not installed, or a bad worker count.
        RuntimeError: The actors did not start (e.g. marta is missing on a node).
    """

    backend = "ray"

    def __init__(
        self,
        spec: EvalSpec,
        workers: int | None = None,
        address: str | None = None,
        progress: Progress | None = None,
        faults: FaultPlan | None = None,
    ):
        super().__init__(spec, progress, faults)
        ray = import_ray()
        self._ray = ray
        if workers is not None and int(workers) < 1:
            raise MartaInputError(f"workers = {workers} must be >= 1")
        self._owns_ray = False
        if not ray.is_initialized():
            if address is None:
                init_local_ray(int(workers) if workers else (os.cpu_count() or 1))
            else:
                _quiet_env()
                _messages_to_stderr(ray)
                try:
                    ray.init(
                        address=address,
                        log_to_driver=False,
                        configure_logging=True,
                        logging_level=logging.WARNING,
                    )
                except (ConnectionError, ValueError) as e:
                    raise MartaInputError(
                        f"--ray-address {address}: cannot connect to a Ray cluster ({e})"
                    ) from None
            self._owns_ray = True  # we started it (local) or connected to it: undo on close
        cpus = int(ray.cluster_resources().get("CPU", 0))
        n = int(workers) if workers is not None else max(1, cpus)
        if n > cpus:
            self.close()
            raise MartaInputError(
                f"workers = {n} is more than the {cpus} CPU(s) of the Ray cluster"
            )
        self.workers = n
        actor_cls = ray.remote(num_cpus=1, max_restarts=-1, max_task_retries=0)(_EvalWorker)
        self._actors = [actor_cls.remote(spec) for _ in range(n)]
        try:
            self._nodes = ray.get(
                [a.node_id.remote() for a in self._actors], timeout=ACTOR_START_TIMEOUT_S
            )
        except Exception as e:
            self.close()
            raise RuntimeError(f"Ray actors did not start: {type(e).__name__}: {e}") from e

    def worker_nodes(self) -> list[str]:
        """Ray node id of each actor (at start-up), e.g. to check a run spans nodes."""
        return list(self._nodes)

    def worker_pids(self) -> list[int]:
        """Process id of each actor now (each on its own node; for CPU-time accounting)."""
        return self._ray.get([a.pid.remote() for a in self._actors])

    def evaluate(self, genome_ids: Sequence[int], genomes: np.ndarray) -> list[EvalResult]:
        """Score a batch across the actors; results in input order, failures filled."""
        ray = self._ray
        from ray.exceptions import RayActorError, RayTaskError

        ids = [int(i) for i in genome_ids]
        gl = [list(map(float, g)) for g in genomes]
        if len(ids) != len(gl):
            raise ValueError(f"{len(ids)} genome ids for {len(gl)} genomes")
        spec_ref = ray.put(self.spec)  # shipped once per batch, not once per genome
        pending: deque[tuple[int, int]] = deque((k, 1) for k in range(len(ids)))
        idle = list(reversed(self._actors))
        inflight: dict[Any, tuple[int, int, Any]] = {}
        # Actors being restarted. A call sent to a restarting actor fails at once ("the actor
        # is restarting"), which must not count as a second death of the genome; so a dead
        # actor gets work again only after a ping (retried by Ray until the actor is back)
        # has answered.
        recovering: dict[Any, Any] = {}
        results: dict[int, EvalResult] = {}
        while pending or inflight:
            while pending and idle:
                k, attempt = pending.popleft()
                actor = idle.pop()
                ref = actor.evaluate.remote(spec_ref, ids[k], gl[k], attempt, self.faults)
                inflight[ref] = (k, attempt, actor)
            if not inflight and not recovering:
                raise RuntimeError("every Ray actor of this evaluator is gone")
            done, _ = ray.wait([*inflight, *recovering], num_returns=1)
            for ref in done:
                if ref in recovering:
                    actor = recovering.pop(ref)
                    try:
                        ray.get(ref)
                        idle.append(actor)
                    except RayActorError:  # dead for good (e.g. its constructor failed)
                        self._actors.remove(actor)
                    continue
                k, attempt, actor = inflight.pop(ref)
                try:
                    r = ray.get(ref)
                    idle.append(actor)
                except RayActorError:
                    ping = actor.node_id.options(max_task_retries=-1).remote()
                    recovering[ping] = actor
                    if attempt == 1:
                        pending.appendleft((k, 2))
                        continue
                    r = EvalResult(
                        ids[k], math.nan, [], "crashed", "Ray actor died twice on this genome", 2
                    )
                except RayTaskError as e:  # a Python error inside the evaluation
                    idle.append(actor)
                    cause = getattr(e, "cause", None) or e
                    r = EvalResult(ids[k], math.nan, [], "crashed", repr(cause), attempt)
                results[k] = r
                if self._progress:
                    self._progress(1)
        for ref, actor in recovering.items():  # let restarts finish before the next batch
            try:
                ray.get(ref)
            except RayActorError:
                self._actors.remove(actor)
        return fill_failures([results[k] for k in range(len(ids))])

    def close(self) -> None:
        """Stop the actors; shut down the Ray instance if this evaluator started it.

        An external cluster keeps running: only this driver's connection to it is closed.
        """
        ray = self._ray
        for a in getattr(self, "_actors", []):
            try:
                ray.kill(a)
            except Exception:  # already gone: nothing to release
                pass
        self._actors = []
        if self._owns_ray and ray.is_initialized():
            ray.shutdown()
        self._owns_ray = False


@register_backend("ray")
def _make(
    spec: EvalSpec,
    workers: int | None,
    ray_address: str | None,
    progress: Progress | None,
    faults: FaultPlan | None,
) -> Evaluator:
    return RayEvaluator(spec, workers, ray_address, progress, faults)
