"""The run directory (DESIGN.md §5): atomic checkpoints every generation, and resume.

Files, each written atomically (temp file, fsync, rename, fsync of the directory):

* ``config.json``: the fully resolved run configuration, versions and seed;
* ``history.csv``: one row per generation;
* ``evaluations.csv``: every genome evaluated, its genes, per-trial figures and fitness;
* ``best.json``: the best genome so far with its trials;
* ``checkpoint.json``: the optimizer state (RNG included) and the counters needed to resume;
* ``status.json``: ``{"state": "running" | "complete", "generation"}``.

A generation is committed when ``checkpoint.json`` is renamed into place (it is written last).
Resuming truncates the CSVs to the committed rows and re-evaluates the interrupted
generation; trial seeds depend only on (run seed, genome id, trial), so the re-run is
identical and the resumed run equals an uninterrupted one.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import platform
import shutil
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from marta import __version__
from marta.atomic import atomic_write_json, atomic_write_text
from marta.control.tfs import GENE_NAMES, LOWER, UPPER, genome_to_dict
from marta.errors import MartaInputError
from marta.evaluators import EvalResult, EvalSpec, Evaluator
from marta.experiments import Experiment, experiment_from_dict
from marta.optim import make_optimizer
from marta.optim.base import StateMismatchError

CHECKPOINT_FORMAT = "marta-checkpoint/1"
HISTORY_COLUMNS = (
    "generation",
    "evaluations",
    "sim_seconds",
    "wall_seconds",
    "best",
    "mean",
    "std",
    "best_dx_m",
    "best_time_s",
)
#: Config keys that may change between a run and its resume without changing its results.
_NON_RESULT_KEYS = ("workers", "backend", "ray_address", "generations", "versions", "created")


# ------------------------------------------------------------------ I/O
def _csv_text(header: list[str], rows: list[list]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


def _num(x: float) -> str:
    # repr round-trips a float exactly: resumed and uninterrupted runs compare byte for byte.
    return repr(float(x))


# ------------------------------------------------------------------ config
@dataclass
class TrainConfig:
    """Everything `marta train` was asked to do.

    Attributes:
        experiment: The arm, fully resolved (`Experiment.to_dict`).
        optimizer: "ga" or "cma".
        fitness: Fitness name (FF1..FF5).
        population: Population size (GA) or CMA-ES popsize.
        generations: Generations after the initial population.
        trials: Trials per genome.
        seconds: Trial length [s].
        seed: Run seed (optimizer and trial seeds derive from it).
        optimizer_options: Extra optimizer options.
        workers: Worker processes (does not change results).
        backend: "serial", "process" or "ray" (does not change results).
        ray_address: Ray cluster address, if any.
        gains_file: The `--gains` file the waist gains came from, if any.
    """

    experiment: dict
    optimizer: str = "ga"
    fitness: str = "FF4"
    population: int = 100
    generations: int = 80
    trials: int = 3
    seconds: float = 35.0
    seed: int = 100
    optimizer_options: dict = field(default_factory=dict)
    workers: int | None = None
    backend: str = "process"
    ray_address: str | None = None
    gains_file: str | None = None

    def to_dict(self) -> dict:
        """The content of config.json (with versions)."""
        d = asdict(self)
        d["versions"] = versions()
        d["created"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        return d

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        """Inverse of `to_dict` (ignores versions and created)."""
        known = set(cls.__dataclass_fields__)
        return cls(**{k: v for k, v in d.items() if k in known})

    def result_hash(self) -> str:
        """Hash of every setting that changes results (a checkpoint must match it)."""
        d = {k: v for k, v in asdict(self).items() if k not in _NON_RESULT_KEYS}
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]

    def spec(self) -> EvalSpec:
        """What the evaluator ships to workers."""
        return EvalSpec.make(
            self.experiment_obj(), self.fitness, self.trials, self.seconds, self.seed
        )

    def experiment_obj(self) -> Experiment:
        """The experiment as an object."""
        return experiment_from_dict(self.experiment)

    def make_optimizer(self):
        """A fresh optimizer for this run."""
        return make_optimizer(
            self.optimizer,
            LOWER,
            UPPER,
            seed=self.seed,
            population=self.population,
            generations=self.generations,
            **self.optimizer_options,
        )


def versions() -> dict[str, str]:
    """Versions of everything that can change a result."""
    import cma
    import mujoco

    return {
        "marta": __version__,
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        "cma": cma.__version__,
        "python": platform.python_version(),
    }


# ------------------------------------------------------------------ the run
def _eval_header(trials: int) -> list[str]:
    h = [
        "generation",
        "genome_id",
        *GENE_NAMES,
        "fitness",
        "status",
        "attempts",
        "error",
        "mean_dx_m",
        "mean_dy_m",
        "mean_time_s",
    ]
    for i in range(trials):
        h += [
            f"t{i}_seed",
            f"t{i}_dx_m",
            f"t{i}_dy_m",
            f"t{i}_time_s",
            f"t{i}_fell",
            f"t{i}_fitness",
        ]
    return h


def _mean(trials: list[dict], key: str) -> float:
    return float(np.mean([t[key] for t in trials])) if trials else math.nan


class Run:
    """A training run living in a directory.

    Use `Run.create` for a new run and `Run.open` to resume one.
    """

    def __init__(self, path: Path, config: TrainConfig):
        self.path = path
        self.config = config
        self.history: list[list[str]] = []
        self.eval_rows: list[list[str]] = []
        self.best: dict | None = None
        self.next_id = 0
        self.sim_seconds = 0.0
        self.wall_seconds = 0.0
        self.optimizer = config.make_optimizer()

    # ---------------------------------------------------------- create / open
    @classmethod
    def create(cls, path: Path | str, config: TrainConfig, force: bool = False) -> Run:
        """Start a new run in `path`.

        Raises:
            MartaInputError: `path` exists and is not empty, unless `force`.
        """
        path = Path(path)
        run = cls(path, config)  # validates the optimizer options before touching disk
        config.spec()
        if path.exists() and any(path.iterdir()):
            if not force:
                raise MartaInputError(
                    f"--out {path} already exists and is not empty; use --force to overwrite "
                    f"or `marta resume {path}` to continue it"
                )
            shutil.rmtree(path)
        path.mkdir(parents=True, exist_ok=True)
        atomic_write_json(path / "config.json", config.to_dict())
        atomic_write_json(path / "status.json", {"state": "running", "generation": -1})
        return run

    @classmethod
    def open(cls, path: Path | str, generations: int | None = None) -> Run:
        """Reopen a run for `marta resume`.

        Raises:
            MartaInputError: not a run directory, or a corrupted or foreign checkpoint (the
                files are left untouched).
        """
        path = Path(path)
        cfg_file = path / "config.json"
        if not cfg_file.is_file():
            raise MartaInputError(f"{path} is not a run directory (no config.json)")
        try:
            raw = json.loads(cfg_file.read_text())
            config = TrainConfig.from_dict(raw)
        except (json.JSONDecodeError, TypeError, ValueError) as e:
            raise MartaInputError(f"{cfg_file} is corrupted: {e}") from None
        if generations is not None:
            if generations < 1:
                raise MartaInputError(f"--generations = {generations} must be >= 1")
            config.generations = int(generations)
        run = cls(path, config)
        ck_file = path / "checkpoint.json"
        if not ck_file.exists():
            return run  # killed before the first generation was committed: start over
        try:
            ck = json.loads(ck_file.read_text())
        except json.JSONDecodeError as e:
            raise MartaInputError(
                f"{ck_file} is corrupted (invalid JSON: {e}); not resuming"
            ) from None
        if not isinstance(ck, dict) or ck.get("format") != CHECKPOINT_FORMAT:
            raise MartaInputError(f"{ck_file} is not a Marta checkpoint ({CHECKPOINT_FORMAT})")
        if ck.get("config_hash") != config.result_hash():
            raise MartaInputError(
                f"{ck_file} belongs to a different run configuration than {cfg_file}; not resuming"
            )
        try:
            run.optimizer.load_state_dict(ck["optimizer"])
        except (StateMismatchError, KeyError, TypeError, ValueError) as e:
            raise MartaInputError(f"{ck_file} does not match its optimizer: {e}") from None
        run.next_id = int(ck["next_genome_id"])
        run.sim_seconds = float(ck["sim_seconds"])
        run.wall_seconds = float(ck["wall_seconds"])
        run.best = ck["best"]
        run.history = _read_rows(path / "history.csv", int(ck["history_rows"]))
        run.eval_rows = _read_rows(path / "evaluations.csv", int(ck["evaluation_rows"]))
        if generations is not None:
            atomic_write_json(cfg_file, {**raw, "generations": config.generations})
        return run

    # ---------------------------------------------------------- the loop
    @property
    def done(self) -> bool:
        """Whether the optimizer has reached its stop condition."""
        return bool(self.optimizer.stop())

    def train(
        self, evaluator: Evaluator, on_generation: Callable[[dict], None] | None = None
    ) -> dict:
        """Run generations until the optimizer stops, checkpointing after each one.

        Args:
            evaluator: Scores genomes (any backend).
            on_generation: Called with the history row (as a dict) after each generation.

        Returns:
            The content of best.json.
        """
        opt = self.optimizer
        while not opt.stop():
            t0 = time.perf_counter()
            genomes = opt.ask()
            ids = list(range(self.next_id, self.next_id + len(genomes)))
            results = evaluator.evaluate(ids, genomes)
            fitness = np.array([r.fitness for r in results], dtype=np.float64)
            opt.tell(genomes, fitness)
            gen = len(self.history)  # 0-based; for the GA, 0 is the initial population
            self.next_id += len(genomes)
            for g, r in zip(genomes, results, strict=True):
                self._record(gen, g, r)
            self.wall_seconds += time.perf_counter() - t0
            row = self._history_row(gen, fitness)
            self._commit(gen)
            if on_generation:
                on_generation(dict(zip(HISTORY_COLUMNS, row, strict=True)))
        atomic_write_json(
            self.path / "status.json", {"state": "complete", "generation": len(self.history) - 1}
        )
        return self.best or {}

    def _record(self, gen: int, genome: np.ndarray, r: EvalResult) -> None:
        self.sim_seconds += r.sim_seconds
        row = [
            str(gen),
            str(r.genome_id),
            *(_num(x) for x in genome),
            _num(r.fitness),
            r.status,
            str(r.attempts),
            (r.error or "").replace("\n", " "),
            _num(_mean(r.trials, "dx_m")),
            _num(_mean(r.trials, "dy_m")),
            _num(_mean(r.trials, "time_s")),
        ]
        for i in range(self.config.trials):
            if i < len(r.trials):
                t = r.trials[i]
                row += [
                    str(t["seed"]),
                    _num(t["dx_m"]),
                    _num(t["dy_m"]),
                    _num(t["time_s"]),
                    str(int(t["fell"])),
                    _num(t["fitness"][self.config.fitness]),
                ]
            else:
                row += [""] * 6
        self.eval_rows.append(row)
        if r.status == "ok" and (self.best is None or r.fitness > self.best["fitness"]):
            self.best = {
                "genome": genome_to_dict(genome),
                "fitness": float(r.fitness),
                "fitness_name": self.config.fitness,
                "experiment": self.config.experiment["name"],
                "genome_id": r.genome_id,
                "generation": gen,
                "trials": r.trials,
                "mean": {k: _mean(r.trials, k) for k in ("dx_m", "dy_m", "time_s")},
                "gains": self.config.experiment["controller"]["waist"]["gains"],
                "run": {
                    "optimizer": self.config.optimizer,
                    "seed": self.config.seed,
                    "population": self.config.population,
                    "trials": self.config.trials,
                    "seconds": self.config.seconds,
                },
            }

    def _history_row(self, gen: int, batch_fitness: np.ndarray) -> list[str]:
        pop_fit = getattr(self.optimizer, "population_fitness", None)
        f = np.asarray(pop_fit if pop_fit is not None else batch_fitness, dtype=np.float64)
        b = self.best or {"fitness": math.nan, "mean": {"dx_m": math.nan, "time_s": math.nan}}
        row = [
            str(gen),
            str(self.next_id),
            _num(self.sim_seconds),
            f"{self.wall_seconds:.3f}",
            _num(b["fitness"]),
            _num(f.mean()),
            _num(f.std(ddof=1) if len(f) > 1 else 0.0),
            _num(b["mean"]["dx_m"]),
            _num(b["mean"]["time_s"]),
        ]
        self.history.append(row)
        return row

    def _commit(self, gen: int) -> None:
        p = self.path
        atomic_write_text(
            p / "evaluations.csv", _csv_text(_eval_header(self.config.trials), self.eval_rows)
        )
        atomic_write_text(p / "history.csv", _csv_text(list(HISTORY_COLUMNS), self.history))
        if self.best is not None:
            atomic_write_json(p / "best.json", self.best)
        atomic_write_json(
            p / "checkpoint.json",
            {
                "format": CHECKPOINT_FORMAT,
                "config_hash": self.config.result_hash(),
                "generation": gen,
                "next_genome_id": self.next_id,
                "sim_seconds": self.sim_seconds,
                "wall_seconds": self.wall_seconds,
                "history_rows": len(self.history),
                "evaluation_rows": len(self.eval_rows),
                "best": self.best,
                "optimizer": self.optimizer.state_dict(),
            },
        )
        atomic_write_json(p / "status.json", {"state": "running", "generation": gen})


def _read_rows(path: Path, n: int) -> list[list[str]]:
    if n == 0:
        return []
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))[1:]
    except FileNotFoundError:
        raise MartaInputError(f"{path} is missing; cannot resume") from None
    if len(rows) < n:
        raise MartaInputError(f"{path} has {len(rows)} rows, the checkpoint expects {n}")
    return rows[:n]
