"""The Python API: what the ``marta`` command does, as functions.

    >>> import marta
    >>> gait = marta.load_gait()                  # the shipped gait
    >>> res = marta.walk(gait, trials=1, seconds=2, seed=1)
    >>> res.trials_up
    1

Every function validates its input and raises `marta.MartaInputError` (one line naming the
field and its allowed range) for bad input; the CLI prints that as ``error: ...`` with exit
code 2. Long functions take a ``progress`` flag (a bar on a terminal, periodic lines
otherwise, on stderr).
"""

from __future__ import annotations

import os
import signal
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from marta.config import (
    DEFAULT_SEED,
    TrainConfig,
    check_seed,
    resolve,
    resolve_experiment,
)
from marta.control.tfs import genome_to_dict
from marta.errors import MartaInputError
from marta.experiments import EXPERIMENTS, PUSH_DIRECTIONS, Experiment, push_vector
from marta.gait import Gait, load_gait, save_gait

__all__ = [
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
]

#: Trials of `walk` when none is given.
DEFAULT_WALK_TRIALS = 3
#: Duration of the chest push of `stand` and `walk` [s].
DEFAULT_PUSH_DURATION_S = 0.1
_PUSH_ALIASES = {"x": "+x", "y": "+y"}
Say = Callable[[str], None]


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _quiet(msg: str) -> None:
    pass


# ------------------------------------------------------------------ facts
def info() -> dict[str, Any]:
    """Robot facts read from the model itself: joints, mass, height, feet, servos, sensors."""
    from marta.sim import Simulator

    return Simulator().facts()


def experiments() -> dict[str, Experiment]:
    """The experiment registry (name -> `Experiment`)."""
    return dict(EXPERIMENTS)


# ------------------------------------------------------------------ trials
@dataclass(frozen=True)
class Push:
    """A push on the chest during a trial.

    Attributes:
        force_n: Force magnitude [N].
        direction: "+x" (forward), "-x", "+y" (to the robot's left) or "-y".
        at_s: Start time [s].
        duration_s: Duration [s].
    """

    force_n: float
    direction: str = "+x"
    at_s: float = 2.0
    duration_s: float = DEFAULT_PUSH_DURATION_S

    def __post_init__(self) -> None:
        d = _PUSH_ALIASES.get(self.direction, self.direction)
        if d not in PUSH_DIRECTIONS:
            raise MartaInputError(
                f"push direction = {self.direction!r}; allowed: {', '.join(PUSH_DIRECTIONS)}"
            )
        object.__setattr__(self, "direction", d)
        for name, v, lo, hi in (
            ("push force", self.force_n, 0.0, 500.0),
            ("push start", self.at_s, 0.0, 3600.0),
            ("push duration", self.duration_s, 0.01, 10.0),
        ):
            if not (isinstance(v, int | float) and lo <= v <= hi):
                raise MartaInputError(f"{name} = {v!r} is outside [{lo:g}, {hi:g}]")

    def as_tuple(self) -> tuple[float, tuple[float, float, float], float]:
        """(start [s], force vector [N], duration [s]) as `rollout.run_trial` takes it."""
        vec = push_vector(self.force_n, self.direction)
        return (float(self.at_s), vec, float(self.duration_s))

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {
            "force_n": self.force_n,
            "dir": self.direction,
            "at_s": self.at_s,
            "duration_s": self.duration_s,
        }


@dataclass
class WalkResult:
    """The trials of one `walk`.

    Attributes:
        experiment: The experiment's label.
        genome: The genes walked.
        seconds: Trial length [s].
        trials: Per-trial figures (seed, dx_m, dy_m, time_s, fell, fitness, perturbation,
            status).
        mean: Means over the trials (dx_m, dy_m, abs_dy_m, time_s, fell, trials_up, fitness).
        overrides: What the caller changed against the gait file (e.g. "experiment EXP-05").
        conditions: Disturbances of the trials (push), recorded as given.
        video: The video written, if any.
        log: The first trial's time series, when asked for.
        logs: Every trial's time series, in order, when asked for (``log="all"``).
    """

    experiment: str
    genome: dict[str, float]
    seconds: float
    trials: list[dict[str, Any]]
    mean: dict[str, Any]
    overrides: list[str] = field(default_factory=list)
    conditions: dict[str, Any] = field(default_factory=dict)
    video: str | None = None
    log: dict[str, np.ndarray] | None = field(default=None, repr=False)
    logs: list[dict[str, np.ndarray]] | None = field(default=None, repr=False)

    @property
    def trials_up(self) -> int:
        """Trials that stayed up the whole time."""
        return int(self.mean["trials_up"])

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``marta walk --json``."""
        d: dict[str, Any] = {
            "experiment": self.experiment,
            "genome": self.genome,
            "seconds": self.seconds,
            "trials": self.trials,
            "mean": self.mean,
        }
        if self.overrides:
            d["overrides"] = self.overrides
        if self.conditions:
            d["conditions"] = self.conditions
        if self.video:
            d["video"] = self.video
        return d

    def summary(self) -> str:
        """A short human summary."""
        m = self.mean
        n = len(self.trials)
        return (
            f"{self.experiment}: {m['trials_up']}/{n} trials up over {self.seconds:g} s, "
            f"mean dx {m['dx_m']:+.2f} m, mean |dy| {m['abs_dy_m']:.2f} m, "
            f"mean time up {m['time_s']:.1f} s"
        )


def _as_gait(gait: Gait | str | os.PathLike[str] | None) -> Gait:
    if gait is None or isinstance(gait, str | os.PathLike):
        return load_gait(gait)
    if isinstance(gait, Gait):
        return gait
    raise MartaInputError(f"gait: expected a Gait or a file, got {type(gait).__name__}")


def _override(
    gait: Gait, experiment: str | Experiment | None, gains: Any
) -> tuple[Experiment, list[str]]:
    notes: list[str] = []
    exp = gait.experiment
    if experiment is not None:
        exp, _ = resolve_experiment(experiment)
        notes.append(f"experiment {exp.name} (the gait file's is {gait.label})")
    if gains is not None:
        exp, gains_file = resolve_experiment(exp, gains)
        notes.append(f"waist gains from {gains_file or 'the caller'}")
    return exp, notes


def walk(
    gait: Gait | str | os.PathLike[str] | None = None,
    *,
    trials: int = DEFAULT_WALK_TRIALS,
    seconds: float | None = None,
    seed: int = 0,
    experiment: str | Experiment | None = None,
    gains: str | os.PathLike[str] | Mapping[str, Any] | None = None,
    push: Push | None = None,
    scene: str | os.PathLike[str] | None = None,
    latency_ms: float = 0.0,
    replay: bool = False,
    video: str | os.PathLike[str] | None = None,
    log: bool | Literal["all"] = False,
    say: Say | None = _stderr,
    indices: Sequence[int] | None = None,
) -> WalkResult:
    """Walk a gait for seeded, perturbed trials.

    Args:
        gait: A `Gait`, a gait file, or None for the shipped gait.
        trials: Number of trials, in [1, 1000].
        seconds: Trial length [s]; default the gait's experiment's.
        seed: Seed of the trials, in [0, 2**63); trial i uses ``trial_seed(seed, 0, i)``.
        experiment: Replace the gait's experiment (an explicit override, reported).
        gains: Replace waist gains (a gains file or a mapping; reported).
        push: A chest push in every trial.
        scene: An MJCF scene that includes the robot's marta.xml and brings its own floor,
            terrain and options (`marta.scenes` writes slopes, bumps, contact variants);
            default the shipped flat floor.
        latency_ms: Actuator latency: targets reach the servos this much later [ms], a whole
            multiple of the 2 ms physics step, in [0, 500].
        replay: Re-run the trials the gait was scored on in its run (its seeds, count and
            length from the file); `seed`, `trials` and `seconds` are then ignored.
        video: Write an MP4 of the first trial here (needs offscreen OpenGL), and its log
            as the `.npz` beside it.
        log: Keep the first trial's time series in `WalkResult.log`; ``"all"``: every
            trial's too, in `WalkResult.logs` (e.g. to study how each fall happens).
        say: Where the per-trial lines go (None: nowhere).
        indices: Walk only these of the `trials` trials, in this order, each as it is in
            the whole set (its seed and stratum): to share one set among processes, whose
            results joined in trial order are the whole set's. Default: all.

    Raises:
        MartaInputError: bad arguments, a bad gait file, or no OpenGL for `video`.
    """
    from marta.rollout import aggregate_trials, run_trial, trial_seed, trial_stratum
    from marta.sim import SCENE_XML, Simulator

    g = _as_gait(gait)
    exp, overrides = _override(g, experiment, gains)
    say = say or _quiet
    if isinstance(trials, bool) or not isinstance(trials, int) or not 1 <= trials <= 1000:
        raise MartaInputError(f"trials = {trials!r} must be an integer in [1, 1000]")
    check_seed("seed", seed)
    run_seed, genome_id = seed, 0
    if replay:
        run_seed, genome_id, trials, seconds = _replay_coordinates(g)
    seconds = exp.seconds if seconds is None else float(seconds)
    if not 0.01 <= seconds <= 3600:
        raise MartaInputError(f"seconds = {seconds} is outside [0.01, 3600]")
    if push is not None and push.at_s >= seconds:
        raise MartaInputError(f"push start = {push.at_s} s must be < the trial's {seconds} s")
    if isinstance(latency_ms, bool) or not isinstance(latency_ms, int | float):
        raise MartaInputError(f"latency = {latency_ms!r} ms must be a number")
    if not 0.0 <= latency_ms <= 500.0:
        raise MartaInputError(f"latency = {latency_ms} ms is outside [0, 500]")
    if not (isinstance(log, bool) or log == "all"):
        raise MartaInputError(f"log = {log!r}; allowed: False, True, 'all'")
    if indices is None:
        indices = range(trials)
    elif (
        not indices
        or any(isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < trials
               for i in indices)
        or len(set(indices)) != len(indices)
    ):  # fmt: skip
        raise MartaInputError(
            f"indices = {list(indices)!r} must be distinct trial numbers in [0, {trials - 1}], "
            "at least one"
        )
    conditions = _conditions(scene, latency_ms, push)
    video_path, log_path = _video_paths(video)
    sim = Simulator(exp.sim_config(latency_ms / 1000.0), scene or SCENE_XML)
    results = []
    logs: list[dict[str, np.ndarray]] = []
    want_log = bool(log) or video_path is not None
    for n, i in enumerate(indices):
        r = run_trial(
            exp,
            g.genome,
            trial_seed(run_seed, genome_id, i),
            seconds,
            sim=sim,
            log=(log == "all" or (n == 0 and want_log)),
            push=None if push is None else push.as_tuple(),
            stratum=trial_stratum(run_seed, genome_id, i, trials),
        )
        if r.log is not None:
            logs.append(r.log)
        results.append(r)
        say(
            f"trial {i + 1}/{trials}: dx {r.dx_m:+.2f} m, dy {r.dy_m:+.2f} m, "
            f"up {r.time_s:.1f} s{' (fell)' if r.fell else ''}"
        )
    keys = ("seed", "dx_m", "dy_m", "time_s", "fell", "fitness", "perturbation", "status")
    rows = []
    for r in results:
        d = r.to_dict()
        rows.append({**{k: d[k] for k in keys}, "conditions": conditions})
    out = WalkResult(
        experiment=exp.name,
        genome=genome_to_dict(g.genome),
        seconds=seconds,
        trials=rows,
        mean=aggregate_trials(rows),
        overrides=overrides,
        conditions=conditions,
        log=logs[0] if log else None,
        logs=logs if log == "all" else None,
    )
    first_log = logs[0] if logs else None
    if video_path is not None and log_path is not None and first_log is not None:
        from marta.reporting.video import render_trial_video
        from marta.rollout import save_log

        render_trial_video(
            first_log, video_path, label=exp.name, model=None if scene is None else Path(scene)
        )
        save_log(first_log, log_path)
        out.video = str(video_path)
    return out


def _conditions(
    scene: str | os.PathLike[str] | None, latency_ms: float, push: Push | None
) -> dict[str, Any]:
    """What a trial ran under, as recorded in each trial of `walk`'s JSON."""
    import hashlib

    out: dict[str, Any] = {"scene": "flat (shipped)", "latency_ms": float(latency_ms)}
    if scene is not None:
        p = Path(scene)
        if not p.is_file():
            raise MartaInputError(f"--scene {p}: no such file")
        out["scene"] = str(p)
        out["scene_sha256"] = hashlib.sha256(p.read_bytes()).hexdigest()[:16]
    out["push"] = None if push is None else push.to_dict()
    return out


def _replay_coordinates(g: Gait) -> tuple[int, int, int, float]:
    run = g.meta.get("run")
    gid = g.meta.get("genome_id")
    if not isinstance(run, Mapping) or not isinstance(gid, int):
        raise MartaInputError(
            f"gait {g.source or ''}: replay needs a run's best.json (genome_id and run seed)"
        )
    try:
        return (
            check_seed("run seed", run["seed"]),
            gid,
            int(run["trials"]),
            float(run["seconds"]),
        )
    except (KeyError, TypeError, ValueError):
        raise MartaInputError(f"gait {g.source or ''}: its run record is incomplete") from None


def _video_paths(video: str | os.PathLike[str] | None) -> tuple[Path | None, Path | None]:
    """The video and its log's paths, checked before any trial runs."""
    if video is None:
        return None, None
    from marta.reporting.video import require_gl
    from marta.rollout import is_trial_log

    path = Path(video)
    if path.suffix.lower() != ".mp4":
        raise MartaInputError(f"--video {path}: the file name must end in .mp4")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise MartaInputError(f"--video {path}: {parent} is not a writable directory")
    log = path.with_suffix(".npz")
    if log.exists() and not is_trial_log(log):
        raise MartaInputError(
            f"--video {path}: its log {log} would overwrite a file marta did not write"
        )
    require_gl()
    return path, log


@dataclass
class StandResult:
    """One `stand` trial.

    Attributes:
        fell: Whether the robot fell.
        seconds: Time up [s].
        max_trunk_tilt_deg: Largest trunk tilt from the vertical [deg].
        drift_m: Horizontal drift of the mid-ankle reference [m].
        waist: "fixed" or "pid".
        seed: The trial's seed.
        push: The push, if any.
    """

    fell: bool
    seconds: float
    max_trunk_tilt_deg: float
    drift_m: float
    waist: str
    seed: int
    push: Push | None = None

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``marta stand --json``."""
        d: dict[str, Any] = {
            "fell": self.fell,
            "seconds": self.seconds,
            "max_trunk_tilt_deg": self.max_trunk_tilt_deg,
            "drift_m": self.drift_m,
            "waist": self.waist,
            "seed": self.seed,
        }
        if self.push is not None:
            d["push"] = self.push.to_dict()
        return d

    def summary(self) -> str:
        """A short human summary."""
        state = "fell" if self.fell else "stayed up"
        return (
            f"{state} for {self.seconds:g} s (waist {self.waist}), max trunk tilt "
            f"{self.max_trunk_tilt_deg:.2f}°, drift {self.drift_m * 1000:.1f} mm"
        )


def stand(
    *,
    seconds: float = 10.0,
    waist: str = "fixed",
    seed: int = 0,
    gains: str | os.PathLike[str] | Mapping[str, Any] | None = None,
    push: Push | None = None,
) -> StandResult:
    """Stand at `home` (optionally pushed on the chest) and report the trunk's tilt.

    Args:
        seconds: Trial length [s], in [0.01, 3600].
        waist: "fixed" (EXP-01's rigid trunk) or "pid" (EXP-05's waist PID).
        seed: Trial seed, in [0, 2**63).
        gains: Waist gains (file or mapping); only with ``waist="pid"``.
        push: A chest push.

    Raises:
        MartaInputError: bad arguments.
    """
    from marta.rollout import run_trial

    if waist not in ("fixed", "pid"):
        raise MartaInputError(f"waist = {waist!r}; allowed: fixed, pid")
    if gains is not None and waist == "fixed":
        raise MartaInputError("--gains applies to --waist pid only (a fixed waist has no PID)")
    check_seed("seed", seed)
    if not 0.01 <= float(seconds) <= 3600:
        raise MartaInputError(f"seconds = {seconds} is outside [0.01, 3600]")
    if push is not None and push.at_s >= seconds:
        raise MartaInputError(f"--push-at = {push.at_s} must be < --seconds = {seconds}")
    exp, _ = resolve_experiment("EXP-01" if waist == "fixed" else "EXP-05", gains)
    r = run_trial(
        exp, None, seed, seconds, log=True, push=None if push is None else push.as_tuple()
    )
    assert r.log is not None
    return StandResult(
        fell=r.fell,
        seconds=r.time_s,
        max_trunk_tilt_deg=round(float(r.log["tilt_deg"].max()), 4),
        drift_m=round(float(np.hypot(r.dx_m, r.dy_m)), 5),
        waist=waist,
        seed=seed,
        push=push,
    )


# ------------------------------------------------------------------ training
@dataclass
class TrainResult:
    """The outcome of `train` or `resume`.

    Attributes:
        path: The run directory.
        config: Its resolved configuration.
        evaluations: Genomes evaluated in all.
        generations: Generations committed (for the GA, the initial population is one).
        wall_seconds: Wall time of this call [s].
        best: best.json (a gait file).
    """

    path: Path
    config: TrainConfig
    evaluations: int
    generations: int
    wall_seconds: float
    best: dict[str, Any]

    @property
    def gait(self) -> Gait:
        """The best genome as a `Gait`."""
        return load_gait(self.path / "best.json")

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``marta train --json``."""
        return {
            "out": str(self.path),
            "experiment": self.config.experiment.name,
            "optimizer": self.config.optimizer,
            "fitness_name": self.config.fitness,
            "evaluations": self.evaluations,
            "generations": self.generations,
            "wall_seconds": round(self.wall_seconds, 2),
            "best_fitness": self.best.get("fitness"),
            "best_genome": self.best.get("genome"),
            "best_mean": self.best.get("mean"),
        }

    def summary(self) -> str:
        """A short human summary."""
        m = self.best.get("mean") or {}
        fit = self.best.get("fitness")
        best = f"{fit:.2f}" if isinstance(fit, int | float) else "n/a"
        return (
            f"{self.config.experiment.name} with {self.config.optimizer} "
            f"({self.config.fitness}): {self.evaluations} evaluations, "
            f"{self.generations} generations in {self.wall_seconds:.0f} s; best fitness "
            f"{best}, its mean dx {m.get('dx_m', float('nan')):+.2f} m, time up "
            f"{m.get('time_s', float('nan')):.1f} s -> {self.path}/best.json"
        )


@dataclass(frozen=True)
class Execution:
    """How a run is executed; never changes its result, never read back from a file.

    Attributes:
        backend: "serial", "process" or "ray".
        workers: Worker processes or Ray actors (None: one per CPU).
        ray_address: An existing Ray cluster ("host:port"); None starts a private one.
    """

    backend: str = "process"
    workers: int | None = None
    ray_address: str | None = None

    def __post_init__(self) -> None:
        from marta.evaluation import BACKENDS

        if self.backend not in BACKENDS:
            raise MartaInputError(f"backend = {self.backend!r}; allowed: {', '.join(BACKENDS)}")
        if self.workers is not None and (
            isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1
        ):
            raise MartaInputError(f"workers = {self.workers!r} must be an integer >= 1")
        if self.ray_address is not None and self.backend != "ray":
            raise MartaInputError("--ray-address applies to --backend ray only")
        cpus = os.cpu_count() or 1
        if self.backend == "process" and self.workers is not None and self.workers > 4 * cpus:
            raise MartaInputError(
                f"workers = {self.workers} is more than 4x the {cpus} CPUs of this machine"
            )

    def record(self) -> dict[str, Any]:
        """What config.json records of it (shown, never dialled)."""
        return {"backend": self.backend, "workers": self.workers, "ray_address": self.ray_address}


@contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM behaves like Ctrl-C while training (clean checkpoint, status "interrupted")."""
    try:
        old = signal.signal(signal.SIGTERM, signal.default_int_handler)
    except ValueError:  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _run_training(
    run: Any, execution: Execution, progress: bool, say: Say, faults: Any = None
) -> TrainResult:
    from marta.evaluation import make_evaluator
    from marta.progress import progress as progress_bar

    cfg = run.config
    total = cfg.planned_evaluations()
    cpus = os.cpu_count() or 1
    if execution.backend == "process" and (execution.workers or 0) > cpus:
        say(f"warning: {execution.workers} workers on {cpus} CPUs: they will share cores")
    say(
        f"training {cfg.experiment.name} with {cfg.optimizer} ({cfg.fitness}), "
        f"{cfg.population} genomes/generation, {cfg.trials} x {cfg.seconds:g} s trials, "
        f"{execution.backend} backend -> {run.path}"
    )
    bar = progress_bar(total, initial=run.next_id, desc="train", quiet=not progress)

    def on_gen(row: dict) -> None:
        bar.set_postfix_str(
            f"gen {row['generation']} best {float(row['best']):.2f} mean {float(row['mean']):.2f}"
        )

    t0 = time.perf_counter()
    try:
        ev = make_evaluator(
            cfg.spec(),
            execution.backend,
            execution.workers,
            execution.ray_address,
            progress=bar.update,
            faults=faults,
        )
        with _sigterm_as_interrupt(), ev:
            best = run.train(ev, on_gen)
    finally:
        bar.close()
        run.close()
    return TrainResult(
        path=run.path,
        config=cfg,
        evaluations=run.next_id,
        generations=len(run.history),
        wall_seconds=time.perf_counter() - t0,
        best=best,
    )


def train(
    experiment: str | Experiment,
    out: str | os.PathLike[str],
    *,
    preset: str | None = None,
    optimizer: str = "ga",
    fitness: str | None = None,
    population: int | None = None,
    generations: int | None = None,
    trials: int | None = None,
    seconds: float | None = None,
    seed: int = DEFAULT_SEED,
    gains: str | os.PathLike[str] | Mapping[str, Any] | None = None,
    init_genome: Gait | str | os.PathLike[str] | Sequence[float] | None = None,
    sigma0: float | None = None,
    options: Mapping[str, Any] | None = None,
    learn: str | Sequence[str] | None = None,
    backend: str = "process",
    workers: int | None = None,
    ray_address: str | None = None,
    force: bool = False,
    progress: bool = True,
    say: Say | None = _stderr,
) -> TrainResult:
    """Learn a gait into a run directory (see `marta.config.resolve` for the defaults).

    Args:
        experiment: Registry name or `Experiment`.
        out: The run directory (must not exist, or be empty, or be a marta run with `force`).
        preset: "quick" or "thesis" (`marta.config.PRESETS`).
        optimizer: "ga" or "cma".
        fitness: FF1..FF8; default the experiment's.
        population: Population size.
        generations: Generations after the initial population.
        trials: Trials per genome.
        seconds: Trial length [s].
        seed: Run seed, in [0, 2**63).
        gains: Waist gains (file or mapping), recorded in the run's experiment.
        init_genome: Start from this genome (CMA-ES: the mean; GA: one member). A gait
            (file, shipped name or `Gait`) also starts the gains it was learned with,
            those of them that this run learns (`learn`), from its values.
        sigma0: CMA-ES initial step in bound-normalised units.
        options: Other optimizer options, e.g. ``{"crossover": "sbx", "mutation":
            "polynomial"}`` for the GA (see each optimizer's class); recorded in config.json.
        learn: Gains learned beside the genome (`marta.experiments.LEARNABLE` names, or
            ``"balance"``, ``"all"``); they start from the experiment's values (the
            `init_genome` gait's, where it learned them) and end in best.json's experiment.
        backend: "serial", "process" or "ray" (does not change the result).
        workers: Workers (does not change the result).
        ray_address: An existing Ray cluster.
        force: Replace an existing marta run at `out`.
        progress: Show progress on stderr.
        say: Where the one-line announcements go (None: nowhere).

    Raises:
        MartaInputError: bad arguments or an unusable `out`.
    """
    from marta.runs import Run

    execution = Execution(backend, workers, ray_address)
    start_genome, start = _start(init_genome)
    options = {**dict(options or {}), **_init_options(optimizer, start_genome, sigma0)}
    cfg = resolve(
        experiment,
        preset=preset,
        optimizer=optimizer,
        fitness=fitness,
        population=population,
        generations=generations,
        trials=trials,
        seconds=seconds,
        seed=seed,
        gains=gains,
        optimizer_options=options,
        learn=learn,
        start_learned=None if start is None else start.experiment.learned_values(),
    )
    run = Run.create(out, cfg, force=force, execution=execution.record())
    return _run_training(run, execution, progress, say or _quiet)


def _start(
    init_genome: Gait | str | os.PathLike[str] | Sequence[float] | None,
) -> tuple[np.ndarray | None, Gait | None]:
    """The genome a run starts from, and its gait when `init_genome` names one."""
    from marta.control.tfs import as_genome

    if init_genome is None:
        return None, None
    if isinstance(init_genome, str | os.PathLike):
        init_genome = load_gait(init_genome)
    if isinstance(init_genome, Gait):
        return init_genome.genome, init_genome
    return as_genome(init_genome), None


def _init_options(
    optimizer: str,
    init_genome: np.ndarray | None,
    sigma0: float | None,
) -> dict[str, Any]:
    """Optimizer options that start the search from a genome and/or set CMA-ES's step."""
    if sigma0 is not None and optimizer != "cma":
        raise MartaInputError("--sigma0 applies to --optimizer cma only")
    if init_genome is None:
        return {} if sigma0 is None else {"sigma0": float(sigma0)}
    x = [float(v) for v in init_genome]
    if optimizer == "cma":
        return {"x0": x, "sigma0": float(sigma0) if sigma0 is not None else 0.05}
    return {"initial_population": [x]}


def resume(
    path: str | os.PathLike[str],
    *,
    generations: int | None = None,
    backend: str = "process",
    workers: int | None = None,
    ray_address: str | None = None,
    progress: bool = True,
    say: Say | None = _stderr,
) -> TrainResult:
    """Continue a run to exactly the result of an uninterrupted one.

    The backend and workers are the caller's (the run's recorded ones are never dialled).

    Args:
        path: The run directory (a recipe's: `marta.resume_recipe`).
        generations: Extend (or set) the budget; not below what is already done.
        backend: "serial", "process" or "ray".
        workers: Workers.
        ray_address: An existing Ray cluster.
        progress: Show progress on stderr.
        say: Where the one-line announcements go.

    Raises:
        MartaInputError: not a run, held by another process, or a bad checkpoint.
    """
    from marta.runs import Run

    if (Path(path) / "recipe.json").is_file():
        raise MartaInputError(
            f"{path} is a recipe directory: marta.resume_recipe({str(path)!r}) continues it"
        )
    from marta.config import kernels_changed
    from marta.rundir import read_json_object

    execution = Execution(backend, workers, ray_address)
    run = Run.open(path, generations=generations)
    recorded = read_json_object(Path(path) / "config.json").get("versions")
    if (warn := kernels_changed(recorded)) is not None:
        (say or _quiet)(warn)
    return _run_training(run, execution, progress, say or _quiet)


# ------------------------------------------------------------------ reports
def report(
    path: str | os.PathLike[str], *, video: bool = True, seconds: float | None = None
) -> Path:
    """Write DIR/report.html with its figures and the best individual's video.

    Args:
        path: A run directory.
        video: Render the MP4 (skipped with a warning when there is no OpenGL).
        seconds: Replay length [s]; default the run's trial length.

    Returns:
        The report's path.
    """
    from marta.reporting.build import build_report

    if (Path(path) / "recipe.json").is_file():
        from marta.reporting.recipe import write_recipe_report

        if seconds is not None:
            raise MartaInputError("--seconds: a recipe's report replays its last stage's length")
        return write_recipe_report(Path(path), video=video)
    return build_report(Path(path), video=video, seconds=seconds)


def compare(
    paths: Sequence[str | os.PathLike[str]], out: str | os.PathLike[str] = "."
) -> tuple[str, list[dict[str, Any]], dict[str, Path]]:
    """Compare run directories: markdown table, rows, and the files written in `out`."""
    from marta.reporting.html import compare_runs, write_comparison

    dirs = [Path(d) for d in paths]
    md, rows = compare_runs(dirs)
    files = write_comparison(dirs, Path(out))
    return md, rows, files
