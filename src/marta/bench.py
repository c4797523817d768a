"""`marta bench`: physics limit, closed-loop cost, evaluator scaling, thesis wall time.

Everything is measured in one run, and every ratio is taken between numbers measured side by
side (the loops alternate, ``repeats`` times), because shared machines are noisy:

* raw ``mj_step`` steps/s of the scene at ``home`` (``mj_step(nstep)`` per control period,
  constant ``ctrl``): the physics limit;
* closed-loop steps/s: `rollout.run_trial` with the whole EXP-05 controller on
  `STANDING_GENOME` with clean sensors, whose physics is the raw figure's own, so
  ``closed_loop_ratio`` is what the controller, sensors and checks cost;
* the same for a stepping genome (`BENCH_GENOME`) under EXP-05's perturbations, against raw
  ``mj_step`` replaying its own trajectory (``stepping_ratio_same_trajectory``) and against
  the idle robot (``stepping_ratio_to_raw``, which also contains the dearer contact physics
  of a moving robot: ``stepping_physics_ratio_to_raw``). Every robot must stay up on every
  repetition (a fallen robot is cheaper to simulate and would flatter the numbers);
* ratios are best ÷ best (the least-disturbed run of each) from per-thread CPU time, with
  the median of the paired ratios beside them;
* evaluations/s with 1..N workers per backend on one fixed batch, and the scaling efficiency
  evals/s(N) / (N · evals/s(1));
* the projected wall time of the thesis protocol (`THESIS_GENOMES` × 3 trials × 35 s).
"""

from __future__ import annotations

import functools
import math
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from marta._mujoco import mujoco
from marta.config import resolve
from marta.control.tfs import LOWER, UPPER, genome_from_dict
from marta.errors import MartaInputError
from marta.evaluation import BACKENDS, EvalSpec, Evaluator, ProcessEvaluator, make_evaluator
from marta.experiments import Experiment, get_experiment
from marta.optim import make_optimizer
from marta.rollout import run_trial, trial_seed
from marta.sim import PerturbationConfig, Simulator

#: EXP-05 genome used for the closed-loop numbers: a slow (T = 0.8 s) low-amplitude sway of
#: hips, knees and arms inside Table 6 bounds that stays up for 35 s under the EXP-05
#: perturbations (verified by the benchmark itself on every repetition).
BENCH_GENOME: dict[str, float] = {
    "T": 0.8,
    "D_plus": 0.03,
    "A_plvP": -0.045,
    "O_plvP": 0.036,
    "A_plvR": 0.018,
    "t2_plvR": 0.0,
    "C_knP": -0.09,
    "O_knP": -0.075,
    "t2_knP": 0.0,
}
#: The same controller on a robot standing still: every gait amplitude zero, the offsets at
#: the `home` posture. With clean sensors its physics is the raw workload's (the robot at
#: home), so the ratio to raw isolates what the controller, sensors and checks cost per
#: control step: their Python runs the same code whatever the genome's values.
STANDING_GENOME: dict[str, float] = {
    "T": 0.8,
    "D_plus": 0.0,
    "A_plvP": 0.0,
    "O_plvP": 0.12,
    "A_plvR": 0.0,
    "t2_plvR": 0.0,
    "C_knP": 0.0,
    "O_knP": -0.25,
    "t2_knP": 0.0,
}
BENCH_EXPERIMENT = "EXP-05"
#: The thesis protocol (§6.4.1): the GA's planned evaluations at population 100, 80
#: generations (the budget formula lives in the optimizer only).
THESIS_GENOMES: int = make_optimizer(
    "ga", LOWER, UPPER, seed=0, population=100, generations=80
).planned_evaluations
THESIS_TRIALS = 3
THESIS_SECONDS = 35.0

#: Sizes of the two modes (quick is meant for tests and smoke checks).
_SIZES: dict[bool, dict[str, Any]] = {
    True: {"hot_seconds": 5.0, "repeats": 7, "batch_per_worker": 4, "eval_seconds": 3.0,
           "scaling_repeats": 2, "early_stop_genomes": 8},
    False: {"hot_seconds": 15.0, "repeats": 7, "batch_per_worker": 8, "eval_seconds": 8.0,
            "scaling_repeats": 3, "early_stop_genomes": 24},
}  # fmt: skip


def _log(msg: str) -> None:
    print(f"bench: {msg}", file=sys.stderr, flush=True)


# ------------------------------------------------------------------ single core
class _Clock:
    """Wall and CPU time of this thread around a block [s].

    CPU time leaves out the time other processes held the core, so rates from it stay
    meaningful on a shared machine; on an idle one the two agree.
    """

    def __enter__(self) -> _Clock:
        self.wall = time.perf_counter()
        self.cpu = time.thread_time()
        return self

    def __exit__(self, *exc: object) -> None:
        self.wall = time.perf_counter() - self.wall
        self.cpu = time.thread_time() - self.cpu


def _home(sim: Simulator) -> None:
    m, d = sim.model, sim.data
    mujoco.mj_resetDataKeyframe(m, d, sim.home_key)
    mujoco.mj_forward(m, d)
    d.ctrl[:] = sim.home_targets


def raw_step_rate(sim: Simulator, seconds: float) -> tuple[_Clock, int]:
    """Physics only: the scene at ``home`` with constant targets, ``mj_step(nstep)`` chunks.

    Args:
        sim: A Simulator (its model and data are used directly).
        seconds: Simulated time [s].

    Returns:
        (times, physics steps).
    """
    m, d = sim.model, sim.data
    _home(sim)
    nstep = sim.config.substeps
    n = round(seconds / sim.config.ctrl_dt)
    step = mujoco.mj_step
    with _Clock() as c:
        for _ in range(n):
            step(m, d, nstep=nstep)
    return c, n * nstep


def _solver_iterations(sim: Simulator, n: int, targets: np.ndarray | None) -> float:
    # Outside the timed loops: mean Newton iterations per physics step (the physics workload).
    m, d = sim.model, sim.data
    total = 0
    for k in range(n):
        if targets is not None:
            d.ctrl[:] = targets[k]
        for _ in range(sim.config.substeps):
            mujoco.mj_step(m, d)
            total += int(d.solver_niter[0])
    return total / (n * sim.config.substeps)


def replay_rate(
    sim: Simulator, targets: np.ndarray, seed: int, own: bool = False
) -> tuple[_Clock, int]:
    """Physics only, on the closed loop's own trajectory: its targets replayed.

    Args:
        sim: The Simulator the trajectory came from.
        targets: Joint targets of every control step, shape (n, 25).
        seed: The trial's seed (same perturbations, so the same trajectory).
        own: Step as `Simulator.step` does (sensors evaluated only in a period's last physics
            step) instead of one plain ``mj_step(nstep)`` per period.

    Returns:
        (times, physics steps).
    """
    m, d = sim.model, sim.data
    nstep = sim.config.substeps
    step = mujoco.mj_step
    physics = sim.step_physics
    ctrl = d.ctrl
    sim.reset(seed)
    with _Clock() as c:
        if own:
            for row in targets:
                ctrl[:] = row
                physics()
        else:
            for row in targets:
                ctrl[:] = row
                step(m, d, nstep=nstep)
    return c, len(targets) * nstep


def sim_step_rate(sim: Simulator, seconds: float, seed: int = 0) -> tuple[_Clock, int]:
    """`Simulator.step` with a constant target: sensors and checks, no controller.

    Args:
        sim: The Simulator.
        seconds: Simulated time [s].
        seed: Reset seed.

    Returns:
        (times, physics steps).
    """
    sim.reset(seed)
    targets = sim.home_targets.copy()
    n = round(seconds / sim.config.ctrl_dt)
    step = sim.step
    with _Clock() as c:
        for _ in range(n):
            step(targets)
    return c, n * sim.config.substeps


def closed_loop_rate(
    exp: Experiment, genome: np.ndarray, sim: Simulator, seconds: float, seed: int
) -> tuple[_Clock, int, bool]:
    """A whole `run_trial`: controller, sensors, checks and physics.

    Args:
        exp: The experiment (its controller runs every control step).
        genome: The TFS genome.
        sim: A Simulator built from ``exp.sim_config()``.
        seconds: Trial length [s].
        seed: Trial seed.

    Returns:
        (times, physics steps, whether the robot fell).
    """
    with _Clock() as c:
        r = run_trial(exp, genome, seed, seconds, sim=sim)
    return c, round(r.sim_seconds / sim.config.sim_dt), bool(r.fell)


#: The hot-path workloads: (genome, whether the experiment's perturbations are on).
#: "standing" is the headline: the EXP-05 controller on a robot standing at home with clean
#: sensors, so its physics is the raw figure's own and closed ÷ raw is what the controller,
#: sensors and checks cost.
#: "stepping" and "standing_noisy" carry the EXP-05 perturbations (0.2° IMU noise makes the
#: waist PIDs move every step): their physics is dearer than the idle robot's, so each is also
#: compared with raw ``mj_step`` replaying its own trajectory.
WORKLOADS: dict[str, tuple[dict[str, float], bool]] = {
    "standing": (STANDING_GENOME, False),
    "stepping": (BENCH_GENOME, True),
    "standing_noisy": (STANDING_GENOME, True),
}


def _workload(name: str) -> tuple[Experiment, np.ndarray, Simulator]:
    genome, perturbed = WORKLOADS[name]
    exp = get_experiment(BENCH_EXPERIMENT)
    if not perturbed:
        exp = replace(exp, perturbation=PerturbationConfig())
    return exp, genome_from_dict(genome), Simulator(exp.sim_config())


def hot_path(seconds: float, repeats: int) -> dict:
    """Raw physics, `Simulator.step` and the closed loop of each workload, alternately.

    Loops: raw (``mj_step(nstep)`` at home, constant ctrl), sim_step (`Simulator.step` with
    constant targets) and, for each of `WORKLOADS`, closed (`run_trial` with the EXP-05
    controller), replay (its targets replayed with plain ``mj_step(nstep)``: the same physics
    without the controller) and replay_own (replayed with the Simulator's own stepping, which
    skips sensor evaluation where nobody reads it: the physics the closed loop itself runs).

    Args:
        seconds: Simulated time per measurement [s].
        repeats: Alternating repetitions.

    Returns:
        Best rates [physics steps/s] by wall and by CPU time, the cost ratios (from CPU
        time, best ÷ best; wall-time ratios and per-repetition medians beside them), the
        Python µs per control step and the solver iterations per step of each workload.
        ``closed_loop_*`` keys are the "standing" workload's, ``stepping_*`` the other's.

    Raises:
        RuntimeError: A workload's robot fell (its closed-loop number would be meaningless).
    """
    seed = trial_seed(1, 0, 0)
    loads = {}
    for name in WORKLOADS:
        exp, genome, sim = _workload(name)
        logged = run_trial(exp, genome, seed, seconds, sim=sim, log=True)
        if logged.fell:
            raise RuntimeError(f"the {name} bench genome fell: its figures would be wrong")
        loads[name] = (exp, genome, sim, logged.require_log()["targets"])
    raw_sim = loads["standing"][2]
    keys = ["raw", "sim_step"] + [
        f"{w}_{k}" for w in WORKLOADS for k in ("closed", "replay", "replay_own")
    ]
    samples: dict[str, dict[str, list[float]]] = {k: {"wall": [], "cpu": []} for k in keys}

    def add(name: str, clock: _Clock, steps: int) -> None:
        samples[name]["wall"].append(steps / clock.wall)
        samples[name]["cpu"].append(steps / max(clock.cpu, 1e-9))

    for i in range(repeats):
        add("raw", *raw_step_rate(raw_sim, seconds))
        add("sim_step", *sim_step_rate(raw_sim, seconds, seed=i))
        for name, (exp, genome, sim, targets) in loads.items():
            c, n, fell = closed_loop_rate(exp, genome, sim, seconds, seed)
            if fell:
                raise RuntimeError(f"the {name} bench genome fell: its figures would be wrong")
            add(f"{name}_closed", c, n)
            add(f"{name}_replay", *replay_rate(sim, targets, seed))
            add(f"{name}_replay_own", *replay_rate(sim, targets, seed, own=True))

    best = {k: {t: max(v[t]) for t in v} for k, v in samples.items()}

    def ratio(a: str, b: str, t: str = "cpu") -> float:
        return best[a][t] / best[b][t]

    def median_ratio(a: str, b: str) -> float:
        return statistics.median(
            x / y for x, y in zip(samples[a]["cpu"], samples[b]["cpu"], strict=True)
        )

    # Outside the timed loops: mean Newton iterations per physics step (the physics workload).
    _home(raw_sim)
    niter = {"raw": _solver_iterations(raw_sim, len(loads["standing"][3]), None)}
    per_ctrl = raw_sim.config.substeps
    workloads = {}
    for name, (_, _, sim, targets) in loads.items():
        sim.reset(seed)
        niter[name] = _solver_iterations(sim, len(targets), targets)
        closed, own = best[f"{name}_closed"]["cpu"], best[f"{name}_replay_own"]["cpu"]
        # Python's cost: the closed loop minus the physics it runs (the same stepping).
        python_us = 1e6 * (1.0 / closed - 1.0 / own)
        workloads[name] = {
            "genome": dict(WORKLOADS[name][0]),
            "perturbed": WORKLOADS[name][1],
            "closed_loop_steps_per_s": best[f"{name}_closed"]["wall"],
            "closed_loop_steps_per_cpu_s": closed,
            "replay_steps_per_cpu_s": best[f"{name}_replay"]["cpu"],
            "replay_own_steps_per_cpu_s": own,
            "ratio_to_raw": ratio(f"{name}_closed", "raw"),
            "ratio_to_raw_median": median_ratio(f"{name}_closed", "raw"),
            "ratio_same_trajectory": ratio(f"{name}_closed", f"{name}_replay"),
            "ratio_same_trajectory_median": median_ratio(f"{name}_closed", f"{name}_replay"),
            "physics_ratio_to_raw": ratio(f"{name}_replay", "raw"),
            "python_us_per_control_step": python_us * per_ctrl,
            "physics_us_per_control_step": 1e6 / own * per_ctrl,
            "python_fraction_of_physics": python_us * own / 1e6,
            "solver_iterations_per_step": niter[name],
        }
    head, step = workloads["standing"], workloads["stepping"]
    return {
        "raw_steps_per_s": best["raw"]["wall"],
        "raw_steps_per_cpu_s": best["raw"]["cpu"],
        "closed_loop_steps_per_s": head["closed_loop_steps_per_s"],
        "closed_loop_steps_per_cpu_s": head["closed_loop_steps_per_cpu_s"],
        "closed_loop_ratio": head["ratio_to_raw"],
        "closed_loop_ratio_wall": ratio("standing_closed", "raw", "wall"),
        "closed_loop_ratio_median": head["ratio_to_raw_median"],
        "closed_loop_physics_ratio": head["physics_ratio_to_raw"],
        "python_us_per_control_step": head["python_us_per_control_step"],
        "physics_us_per_control_step": head["physics_us_per_control_step"],
        "python_fraction_of_physics": head["python_fraction_of_physics"],
        "stepping_steps_per_s": step["closed_loop_steps_per_s"],
        "stepping_steps_per_cpu_s": step["closed_loop_steps_per_cpu_s"],
        "stepping_ratio_same_trajectory": step["ratio_same_trajectory"],
        "stepping_ratio_to_raw": step["ratio_to_raw"],
        "stepping_physics_ratio_to_raw": step["physics_ratio_to_raw"],
        "stepping_python_fraction_of_physics": step["python_fraction_of_physics"],
        "sim_step_steps_per_s": best["sim_step"]["wall"],
        "sim_step_steps_per_cpu_s": best["sim_step"]["cpu"],
        "sim_step_ratio": ratio("sim_step", "raw"),
        "sensor_skip_gain": ratio("stepping_replay_own", "stepping_replay"),
        "workloads": workloads,
        "solver_iterations_per_step": niter,
        "hot_path_samples": samples,
        "seconds_per_sample": seconds,
        "repeats": repeats,
        "seed": seed,
        "fell": False,
    }


def early_stop_fraction(n: int, seed: int = 0) -> dict:
    """Mean fraction of a 35 s trial a random genome stays up (so is simulated).

    The genomes are uniform in the Table 6 bounds, as the GA's initial population is. Evolved
    populations stay up longer, so this is the optimistic end for a whole run.

    Args:
        n: Number of genomes.
        seed: Seed of the genomes and of their trials.

    Returns:
        ``{"fraction", "genomes", "source"}``.
    """
    exp = get_experiment(BENCH_EXPERIMENT)
    sim = Simulator(exp.sim_config())
    rng = np.random.default_rng(seed)
    times = []
    for i in range(n):
        g = rng.uniform(LOWER, UPPER)
        r = run_trial(exp, g, trial_seed(seed, i, 0), THESIS_SECONDS, sim=sim)
        times.append(r.time_s)
    return {
        "fraction": float(np.mean(times)) / THESIS_SECONDS,
        "genomes": n,
        "source": f"{n} genomes uniform in Table 6 bounds (the GA's generation 0), EXP-05, "
        f"one {THESIS_SECONDS:g} s trial each",
    }


# ------------------------------------------------------------------ scaling
def bench_batch(per_worker: int, workers: int) -> tuple[list[int], np.ndarray]:
    """The fixed scaling batch: the bench genome under ``per_worker · workers`` genome ids."""
    n = per_worker * workers
    g = genome_from_dict(BENCH_GENOME)
    return list(range(1000, 1000 + n)), np.tile(g, (n, 1))


def _warm(ev: Evaluator, workers: int) -> None:
    # Spawn every worker and build its Simulator before timing: many very short genomes
    # (same experiment, so the workers' cached Simulator is the one the batch uses).
    spec = ev.spec
    ev.spec = replace(spec, seconds=0.05)
    try:
        ids, genomes = bench_batch(4, workers)
        ev.evaluate(ids, genomes)
    finally:
        ev.spec = spec


def evals_per_s(
    make: Callable[[int], Evaluator],
    workers: list[int],
    per_worker: int,
    repeats: int,
) -> dict:
    """Evaluations/s of one backend for each worker count, on the same batch.

    Args:
        make: Builds an evaluator with the given number of workers.
        workers: Worker counts to measure.
        per_worker: Batch size per worker at the largest count (the batch is fixed).
        repeats: Timed repetitions per count (best is kept).

    Returns:
        ``{"evals_per_s": {N: rate}, "scaling_efficiency": {N: eff}, "evals_per_cpu_s":
        {N: rate}, "cpu_efficiency": {N: eff}, "fell": count, "batch": size}``. The CPU
        figures count the workers' own CPU time (Linux /proc; absent elsewhere): evaluations
        per worker-CPU-second at N over that at 1 shows what running side by side costs the
        workers (shared caches, memory, clock), independent of how much of the machine
        other processes left them, which the wall-clock efficiency also contains.
    """
    ids, genomes = bench_batch(per_worker, max(workers))
    rates: dict[str, float] = {}
    cpu_rates: dict[str, float] = {}
    fell = 0
    for n in workers:
        with make(n) as ev:
            _warm(ev, n)
            pids = ev.worker_pids()
            best = math.inf
            cpu0 = _cpu_seconds(pids)
            for _ in range(repeats):
                t0 = time.perf_counter()
                res = ev.evaluate(ids, genomes)
                best = min(best, time.perf_counter() - t0)
            cpu1 = _cpu_seconds(pids)
            fell = max(fell, sum(any(t["fell"] for t in r.trials) for r in res))
            bad = [r.status for r in res if r.status != "ok"]
            if bad:
                raise RuntimeError(f"{len(bad)} bench evaluations failed: {bad[:3]}")
        rates[str(n)] = len(ids) / best
        if cpu0 is not None and cpu1 is not None and cpu1 > cpu0:
            cpu_rates[str(n)] = len(ids) * repeats / (cpu1 - cpu0)
    one = rates.get("1")
    eff = {k: (v / (int(k) * one) if one else math.nan) for k, v in rates.items()}
    out = {"evals_per_s": rates, "scaling_efficiency": eff, "fell": fell, "batch": len(ids)}
    if "1" in cpu_rates:
        out["evals_per_cpu_s"] = cpu_rates
        out["cpu_efficiency"] = {k: v / cpu_rates["1"] for k, v in cpu_rates.items()}
    return out


def _cpu_seconds(pids: list[int]) -> float | None:
    """CPU time (user + system) of these processes [s] (Linux; None if unavailable)."""
    if not pids:
        return None
    tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
    total = 0
    try:
        for pid in pids:
            with open(f"/proc/{pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            total += int(fields[11]) + int(fields[12])  # utime, stime
    except (OSError, ValueError, IndexError):
        return None
    return total / tick


def _ray_available() -> bool:
    try:
        import ray  # noqa: F401
    except ImportError:
        return False
    return True


def _make_by_name(spec: EvalSpec, backend: str, workers: int) -> Evaluator:
    return make_evaluator(spec, backend, workers)


def worker_counts(max_workers: int) -> list[int]:
    """1..N for N <= 4, else 1, 2, 4, 8, ... and N (one pool start per count adds up)."""
    if max_workers <= 4:
        return list(range(1, max_workers + 1))
    counts = [1]
    while counts[-1] * 2 < max_workers:
        counts.append(counts[-1] * 2)
    return [*counts, max_workers]


def check_backends(backends: str | Sequence[str]) -> list[str]:
    """Parse and validate evaluator backend names before anything is measured.

    Args:
        backends: Comma-separated names (``"process,ray"``) or a sequence of names; empty
            entries are dropped.

    Returns:
        The names, in order.

    Raises:
        MartaInputError: A name is not in `marta.evaluation.BACKENDS` (the message lists
            the allowed ones).
    """
    items = backends.split(",") if isinstance(backends, str) else list(backends)
    names = [b.strip() for b in items if b and b.strip()]
    unknown = [b for b in names if b not in BACKENDS]
    if unknown:
        raise MartaInputError(
            f"--backends: unknown backend {', '.join(map(repr, unknown))}; "
            f"allowed: {', '.join(BACKENDS)}"
        )
    return names


def scaling(backends: list[str], max_workers: int, quick: bool) -> dict:
    """Evaluations/s for 1..max_workers workers per backend (see `evals_per_s`).

    Raises:
        MartaInputError: An unknown backend name (checked before any measurement).
    """
    backends = check_backends(backends)
    sz = _SIZES[quick]
    spec = resolve(BENCH_EXPERIMENT, trials=1, seconds=sz["eval_seconds"], seed=1).spec()
    counts = worker_counts(max_workers)
    out: dict[str, dict] = {}
    for b in backends:
        t0 = time.perf_counter()
        if b == "process":
            out[b] = evals_per_s(
                lambda n: ProcessEvaluator(spec, n),
                counts,
                sz["batch_per_worker"],
                sz["scaling_repeats"],
            )
        elif b == "ray":
            if not _ray_available():
                out[b] = {"skipped": "install the ray extra: pip install 'marta[ray]'"}
                continue
            from marta.evaluation.ray import RayEvaluator, local_ray

            t_start = time.perf_counter()
            with local_ray(max_workers):
                start_s = time.perf_counter() - t_start
                out[b] = evals_per_s(
                    lambda n: RayEvaluator(spec, n),
                    counts,
                    sz["batch_per_worker"],
                    sz["scaling_repeats"],
                )
            out[b]["ray_start_s"] = start_s
        elif b == "serial":
            from marta.evaluation import SerialEvaluator

            out[b] = evals_per_s(lambda n: SerialEvaluator(spec), [1], sz["batch_per_worker"], 1)
        else:  # any other registered backend, through the common factory
            check_backends([b])
            out[b] = evals_per_s(
                functools.partial(_make_by_name, spec, b),
                counts,
                sz["batch_per_worker"],
                sz["scaling_repeats"],
            )
        out[b]["wall_s"] = time.perf_counter() - t0
        _log(f"{b}: evals/s {out[b]['evals_per_s']}")
    return out


# ------------------------------------------------------------------ projection
def thesis_projection(closed_loop_steps_per_s: float, efficiency: dict, fraction: dict) -> dict:
    """Wall time of the thesis protocol at the measured closed-loop rate.

    Args:
        closed_loop_steps_per_s: Physics steps/s of one worker on the closed loop.
        efficiency: ``{N: scaling efficiency}`` of the process pool.
        fraction: `early_stop_fraction` output.

    Returns:
        Seconds and hours for 1..N workers, without and with the early stop on falls.
    """
    sim_dt = get_experiment(BENCH_EXPERIMENT).sim_config().sim_dt
    steps = THESIS_GENOMES * THESIS_TRIALS * THESIS_SECONDS / sim_dt
    one = steps / closed_loop_steps_per_s
    f = fraction["fraction"]
    by_n = {}
    for n, eff in efficiency.items():
        speed = int(n) * (eff if math.isfinite(eff) else 1.0)
        by_n[n] = {
            "no_early_stop_s": one / speed,
            "early_stop_s": one * f / speed,
            "no_early_stop_h": one / speed / 3600.0,
            "early_stop_h": one * f / speed / 3600.0,
        }
    return {
        "genomes": THESIS_GENOMES,
        "trials": THESIS_TRIALS,
        "seconds": THESIS_SECONDS,
        "physics_steps": steps,
        "workers": by_n,
        "early_stop_fraction": f,
        "early_stop_source": fraction["source"],
        "note": "no_early_stop: every trial runs its 35 s (upper bound); early_stop: trials "
        "end at the fall, with the mean fraction up of random genomes (GA generation 0; "
        "evolved populations stay up longer, so a real run lies between the two). The "
        "closed-loop rate is that of the stepping bench genome; multiply by the mean "
        "time_s / 35 of a finished run's evaluations.csv for its own figure.",
    }


# ------------------------------------------------------------------ entry
def machine() -> dict:
    """CPU count, platform and load of this machine."""
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = []
    return {
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "loadavg_1_5_15": load,
    }


def _versions() -> dict:
    from marta.config import versions

    v = versions()
    try:
        import ray

        v["ray"] = ray.__version__
    except ImportError:
        v["ray"] = "not installed"
    return v


@dataclass(frozen=True)
class BenchResult:
    """Everything `marta bench` measured.

    Attributes:
        quick: Whether the small sizes were used.
        experiment: The bench experiment (``EXP-05``).
        hot_path: `hot_path`'s figures (rates, ratios, per-workload details).
        scaling: Per backend, `evals_per_s`'s figures (or ``{"skipped": why}``).
        eval_spec: Trials and seconds of each scaling evaluation.
        projected_thesis: `thesis_projection`'s figures.
        machine: `machine` at the start, plus ``loadavg_end``.
        versions: Package versions.
        wall_s: Wall time of the whole benchmark [s].
    """

    quick: bool
    experiment: str
    hot_path: dict[str, Any]
    scaling: dict[str, dict[str, Any]]
    eval_spec: dict[str, Any]
    projected_thesis: dict[str, Any]
    machine: dict[str, Any]
    versions: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def closed_loop_ratio(self) -> float:
        """Closed loop ÷ raw ``mj_step`` (CPU time, standing workload): the headline."""
        return float(self.hot_path["closed_loop_ratio"])

    @property
    def scaling_efficiency(self) -> dict[str, dict[str, float]]:
        """Backend -> worker count -> evals/s(N) / (N · evals/s(1))."""
        return {
            b: r["scaling_efficiency"] for b, r in self.scaling.items() if "scaling_efficiency" in r
        }

    def summary(self) -> str:
        """A few lines for a terminal (``--json`` has everything)."""
        lines = [f"closed loop / raw mj_step (standing, CPU time): {self.closed_loop_ratio:.3f}"]
        for b, eff in self.scaling_efficiency.items():
            per = ", ".join(f"{n} workers {e:.2f}" for n, e in eff.items())
            lines.append(f"{b} scaling efficiency: {per}")
        for b, r in self.scaling.items():
            if "skipped" in r:
                lines.append(f"{b}: skipped ({r['skipped']})")
        lines.append(f"({self.wall_s:.0f} s; marta bench --json for every figure)")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """The ``marta bench --json`` object (keys in this order, JSON-ready)."""
        sc = self.scaling
        eff = self.scaling_efficiency
        return {
            "quick": self.quick,
            "experiment": self.experiment,
            **self.hot_path,
            "evals_per_s": {b: r["evals_per_s"] for b, r in sc.items() if "evals_per_s" in r},
            "scaling_efficiency": eff,
            "scaling_efficiency_at_2": {b: e.get("2") for b, e in eff.items()},
            "cpu_efficiency": {
                b: r["cpu_efficiency"] for b, r in sc.items() if "cpu_efficiency" in r
            },
            "scaling": sc,
            "eval_spec": self.eval_spec,
            "projected_thesis": self.projected_thesis,
            "machine": self.machine,
            "versions": self.versions,
            "wall_s": self.wall_s,
        }


def run_bench(
    quick: bool = False, max_workers: int | None = None, backends: str = "process,ray"
) -> BenchResult:
    """Measure everything `marta bench` reports.

    Args:
        quick: Small sizes (a smoke check rather than a measurement).
        max_workers: Largest worker count (default: the CPU count).
        backends: Comma-separated evaluator backends to scale (names of
            `marta.evaluation.BACKENDS`); an empty string skips the scaling part.

    Returns:
        The figures; `BenchResult.to_dict` has at least ``raw_steps_per_s``,
        ``closed_loop_steps_per_s``, ``closed_loop_ratio``, ``evals_per_s``,
        ``scaling_efficiency`` (backend -> N -> eff), ``scaling_efficiency_at_2`` (backend ->
        eff, the headline), ``projected_thesis``, ``machine`` and ``versions``.

    Raises:
        MartaInputError: An unknown backend or a worker count below 1, before anything runs.
    """
    t_start = time.perf_counter()
    names = check_backends(backends or "")
    if max_workers is not None and (isinstance(max_workers, bool) or int(max_workers) < 1):
        raise MartaInputError(f"--workers = {max_workers!r} must be >= 1")
    sz = _SIZES[bool(quick)]
    n_max = int(max_workers) if max_workers else (os.cpu_count() or 1)
    m0 = machine()
    _log(f"hot path ({sz['repeats']} x {sz['hot_seconds']:g} s, alternating)")
    hp = hot_path(sz["hot_seconds"], sz["repeats"])
    _log(
        f"raw {hp['raw_steps_per_cpu_s']:.0f}, closed loop (standing) "
        f"{hp['closed_loop_steps_per_cpu_s']:.0f} steps/CPU-s, ratio "
        f"{hp['closed_loop_ratio']:.3f}; "
        f"stepping / its replay {hp['stepping_ratio_same_trajectory']:.3f}, / raw "
        f"{hp['stepping_ratio_to_raw']:.3f}"
    )
    sc = scaling(names, n_max, bool(quick))
    _log(f"early stop sample ({sz['early_stop_genomes']} random genomes)")
    frac = early_stop_fraction(sz["early_stop_genomes"])
    proc = sc.get("process", {})
    proc_eff = proc.get("scaling_efficiency", {str(n): 1.0 for n in range(1, n_max + 1)})
    return BenchResult(
        quick=bool(quick),
        experiment=BENCH_EXPERIMENT,
        hot_path=hp,
        scaling=sc,
        eval_spec={"trials": 1, "seconds": sz["eval_seconds"]},
        projected_thesis=thesis_projection(hp["stepping_steps_per_cpu_s"], proc_eff, frac),
        machine={**m0, "loadavg_end": machine()["loadavg_1_5_15"]},
        versions=_versions(),
        wall_s=time.perf_counter() - t_start,
    )
