"""A training run in its directory: atomic checkpoints every generation, and resume.

The files are described in `marta.rundir` (which also reads them). Each is written
atomically (temp file, fsync, rename, fsync of the directory). A generation is committed
when ``checkpoint.json`` is renamed into place (it is written last). Resuming truncates the
CSVs to the committed rows and re-evaluates the interrupted generation; trial seeds depend
only on (run seed, genome id, trial), so the re-run is identical and the resumed run equals an
uninterrupted one.

A writer holds an exclusive lock on the directory (``.marta.lock``, `fcntl.flock`) for as long
as it trains: a second ``train`` or ``resume`` into it is refused, ``--force`` or not.
``--force`` only ever deletes a directory that is recognisably a marta run.
"""

from __future__ import annotations

import csv
import fcntl
import io
import math
import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from marta.atomic import atomic_write_json, atomic_write_text
from marta.config import TrainConfig
from marta.control.tfs import genome_to_dict
from marta.errors import MartaInputError
from marta.evaluation import EvalResult, Evaluator
from marta.gait import GAIT_FORMAT
from marta.optim import OPTIMIZERS
from marta.optim.base import StateMismatchError
from marta.rundir import (
    BEST,
    CHECKPOINT,
    CHECKPOINT_FORMAT,
    CONFIG,
    EVALUATIONS,
    HISTORY,
    HISTORY_COLUMNS,
    REPORT_FILES,
    RUN_FILES,
    STATUS,
    evaluation_columns,
    read_json_object,
)
from marta.schemas import CHECKPOINT as CHECKPOINT_SCHEMA
from marta.schemas import validate

LOCK = ".marta.lock"


# ------------------------------------------------------------------ I/O
def _csv_text(header: list[str], rows: list[list[str]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


def _num(x: float) -> str:
    # repr round-trips a float exactly: resumed and uninterrupted runs compare byte for byte.
    return repr(float(x))


def _mean(trials: list[dict], key: str) -> float:
    return float(np.mean([t[key] for t in trials])) if trials else math.nan


# ------------------------------------------------------------------ lock and --force
class RunLock:
    """An exclusive, advisory lock on a run directory, released when the process ends.

    Raises:
        MartaInputError: another process holds it (its pid is named).
    """

    def __init__(self, directory: Path):
        self.path = directory / LOCK
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as e:
            raise MartaInputError(f"cannot lock {directory}: {e.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise MartaInputError(
                f"{directory} is in use by another marta process (pid {holder}); "
                "wait for it to finish or stop it first"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._fd: int | None = fd

    def release(self) -> None:
        """Unlock (idempotent)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def _is_own_temp(name: str) -> bool:
    # `atomic` writes ".NAME.<random>.tmp" beside NAME.
    return name.startswith(".") and name.endswith(".tmp")


def refuse_special(path: Path) -> None:
    """Refuse `--force` on the working directory, its parents, the home directory or root.

    Raises:
        MartaInputError: `path` is one of those.
    """
    real = path.resolve()
    cwd = Path.cwd().resolve()
    home = Path.home().resolve()
    if real == cwd or real in cwd.parents or real == home or real == Path(real.anchor):
        raise MartaInputError(
            f"--force refuses to delete {path}: it is the working directory, one of its "
            "parents, the home directory or the root; choose a run directory"
        )


def check_replaceable(path: Path) -> None:
    """Refuse `--force` on anything but a marta run directory.

    Raises:
        MartaInputError: `path` is the working directory, one of its parents, the home
            directory or the root, or holds files a run does not write, or has no valid
            config.json.
    """
    refuse_special(path)
    if path.is_symlink() or not path.is_dir():
        raise MartaInputError(f"--out {path} exists and is not a directory; not replacing it")
    allowed = set(RUN_FILES) | set(REPORT_FILES) | {LOCK}
    foreign = sorted(n for n in os.listdir(path) if n not in allowed and not _is_own_temp(n))
    cfg = read_json_object(path / CONFIG, required=False) if (path / CONFIG).is_file() else {}
    if foreign or not isinstance(cfg.get("experiment"), dict) or "seed" not in cfg:
        what = f"it holds {', '.join(foreign[:3])}" if foreign else "it has no run config.json"
        raise MartaInputError(
            f"--force refuses to delete {path}: it is not a marta run directory ({what}); "
            "choose another --out"
        )


def claim_directory(
    path: Path, force: bool, replaceable: Callable[[Path], None], kind: str
) -> RunLock:
    """Make `path` an empty, locked output directory for a new run (or recipe).

    Args:
        path: The directory (created with its parents when missing).
        force: Empty it first if it holds something that `replaceable` accepts.
        replaceable: Raises `MartaInputError` unless the directory may be replaced.
        kind: What it must be to be replaced, for the message ("marta run").

    Returns:
        The held lock.

    Raises:
        MartaInputError: it is a file or a link, holds something (without `force`, or that
            `replaceable` refuses), cannot be created, or is not writable.
    """
    if path.is_symlink() or (path.exists() and not path.is_dir()):
        raise MartaInputError(f"--out {path} exists and is not a directory")
    if path.exists() and any(path.iterdir()):
        if not force:
            raise MartaInputError(
                f"--out {path} already exists and is not empty; `marta resume {path}` "
                f"continues it, --force replaces it if it is a {kind} directory"
            )
        replaceable(path)
        lock = RunLock(path)
        _clear(path)
        return lock
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise MartaInputError(f"--out {path}: cannot create it ({e.strerror})") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise MartaInputError(f"--out {path} is not writable")
    return RunLock(path)


def _clear(path: Path) -> None:
    """Delete a run directory's contents, keeping the (held) lock file."""
    for name in os.listdir(path):
        if name == LOCK:
            continue
        p = path / name
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        else:
            p.unlink()


# ------------------------------------------------------------------ checkpoint fields
def _ck_int(ck: dict[str, Any], key: str, where: Path, minimum: int = 0) -> int:
    v = ck.get(key)
    if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
        raise MartaInputError(f"{where}: {key} = {v!r} must be an integer >= {minimum}")
    return v


def _ck_float(ck: dict[str, Any], key: str, where: Path) -> float:
    v = ck.get(key)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
        raise MartaInputError(f"{where}: {key} = {v!r} must be a finite number >= 0")
    return float(v)


class Run:
    """A training run living in a directory.

    Use `Run.create` for a new run and `Run.open` to resume one; both take the directory's
    lock, which `close` (or the end of the process) releases.
    """

    def __init__(self, path: Path, config: TrainConfig, lock: RunLock | None = None):
        self.path = path
        self.config = config
        self.history: list[list[str]] = []
        self.eval_rows: list[list[str]] = []
        self.best: dict | None = None
        self.next_id = 0
        self.sim_seconds = 0.0
        self.wall_seconds = 0.0
        self.optimizer = config.make_optimizer()
        self._lock = lock

    def close(self) -> None:
        """Release the directory's lock."""
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    # ---------------------------------------------------------- create / open
    @classmethod
    def create(
        cls,
        path: str | os.PathLike[str],
        config: TrainConfig,
        force: bool = False,
        execution: dict[str, Any] | None = None,
    ) -> Run:
        """Start a new run in `path`.

        Args:
            path: The run directory (created).
            config: The resolved configuration.
            force: Replace an existing run directory (never anything else).
            execution: How it is run (backend, workers), recorded in config.json only.

        Raises:
            MartaInputError: `path` exists and is not empty (unless `force` and it is a marta
                run that no other process holds), or cannot be created.
        """
        path = Path(path)
        cls(path, config)  # validates the optimizer options before touching disk
        config.spec()
        lock = claim_directory(path, force, check_replaceable, "marta run")
        run = cls(path, config, lock)
        try:
            atomic_write_json(path / CONFIG, {**config.to_dict(), **(execution or {})})
            run._status("running", -1)
        except OSError as e:
            run.close()
            raise MartaInputError(f"--out {path}: cannot write ({e.strerror})") from None
        return run

    @classmethod
    def open(cls, path: str | os.PathLike[str], generations: int | None = None) -> Run:
        """Reopen a run for `marta resume`.

        Args:
            path: The run directory.
            generations: A new budget (>= the generations already committed).

        Raises:
            MartaInputError: not a run directory, held by another process, or a corrupted
                or foreign checkpoint (the files are left untouched).
        """
        path = Path(path)
        cfg_file = path / CONFIG
        if not path.is_dir():
            raise MartaInputError(f"{path} is not a run directory")
        if not cfg_file.is_file():
            raise MartaInputError(f"{path} is not a run directory (no config.json)")
        config = TrainConfig.from_dict(read_json_object(cfg_file), str(cfg_file))
        lock = RunLock(path)
        try:
            run = cls._load(path, config, generations, lock)
        except BaseException:
            lock.release()
            raise
        return run

    @classmethod
    def _load(cls, path: Path, config: TrainConfig, generations: int | None, lock: RunLock) -> Run:
        ck_file = path / CHECKPOINT
        ck = read_json_object(ck_file, required=False) if ck_file.exists() else None
        done = 0
        if ck is not None:
            if ck.get("format") != CHECKPOINT_FORMAT:
                raise MartaInputError(f"{ck_file} is not a Marta checkpoint ({CHECKPOINT_FORMAT})")
            validate(ck, CHECKPOINT_SCHEMA, str(ck_file))
            if ck.get("config_hash") != config.result_hash():
                raise MartaInputError(
                    f"{ck_file} belongs to a different run configuration than {path / CONFIG}; "
                    "not resuming"
                )
            done = _ck_int(ck, "history_rows", ck_file)
        if generations is not None:
            # GA, MAP-Elites: generation 0 is the initial batch, so n generations mean n + 1
            # rows.
            offset = 1 if OPTIMIZERS[config.optimizer].initial_generation else 0
            if generations + offset < done:
                raise MartaInputError(
                    f"--generations = {generations} is fewer than the {done - offset} this run "
                    "has already done"
                )
            config = config.with_generations(generations)
        run = cls(path, config, lock)
        if ck is None:
            return run  # killed before the first generation was committed: start over
        try:
            run.optimizer.load_state_dict(ck["optimizer"])
        except (StateMismatchError, KeyError, TypeError, ValueError) as e:
            raise MartaInputError(f"{ck_file} does not match its optimizer: {e}") from None
        run.next_id = _ck_int(ck, "next_genome_id", ck_file)
        run.sim_seconds = _ck_float(ck, "sim_seconds", ck_file)
        run.wall_seconds = _ck_float(ck, "wall_seconds", ck_file)
        n_eval = _ck_int(ck, "evaluation_rows", ck_file)
        if n_eval != run.next_id:
            raise MartaInputError(
                f"{ck_file}: evaluation_rows = {n_eval} differs from next_genome_id = {run.next_id}"
            )
        best = ck.get("best")
        if not (best is None and n_eval == 0) and not (
            isinstance(best, dict) and isinstance(best.get("fitness"), int | float)
        ):
            raise MartaInputError(f"{ck_file}: best = {best!r:.60} is not a best genome record")
        run.best = best
        run.history = _read_rows(path / HISTORY, done, list(HISTORY_COLUMNS))
        run.eval_rows = _read_rows(
            path / EVALUATIONS, n_eval, evaluation_columns(config.trials, config.experiment.learn)
        )
        _clean_temps(path)
        if generations is not None:
            raw = read_json_object(path / CONFIG)
            atomic_write_json(path / CONFIG, {**raw, "generations": config.generations})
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
        try:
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
        except KeyboardInterrupt:
            self._status("interrupted", len(self.history) - 1)
            raise
        except BaseException:
            self._status("failed", len(self.history) - 1)
            raise
        self._status("complete", len(self.history) - 1)
        return self.best_gait()

    def best_gait(self) -> dict[str, Any]:
        """best.json: the best genome so far as a self-describing gait file (`marta.gait`)."""
        if self.best is None:
            return {}
        rec = {k: v for k, v in self.best.items() if k not in ("experiment", "gains")}
        # Learned gains go into the gait's experiment: a replay needs no search vector.
        exp = self.config.experiment.with_learned(rec.get("learned", {}))
        return {
            "format": GAIT_FORMAT,
            "genome": rec.pop("genome"),
            "experiment": exp.to_dict(),
            "fitness_name": self.config.fitness,
            **rec,
        }

    def _status(self, state: str, generation: int) -> None:
        atomic_write_json(
            self.path / STATUS, {"state": state, "generation": generation, "pid": os.getpid()}
        )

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
            tfs_genome, exp = self.config.experiment.split(genome)
            self.best = {
                "genome": genome_to_dict(tfs_genome),
                **({"learned": exp.learned_values()} if exp.learn else {}),
                "fitness": float(r.fitness),
                "fitness_name": self.config.fitness,
                "genome_id": r.genome_id,
                "generation": gen,
                "trials": r.trials,
                "mean": {k: _mean(r.trials, k) for k in ("dx_m", "dy_m", "time_s")},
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
            p / EVALUATIONS,
            _csv_text(
                evaluation_columns(self.config.trials, self.config.experiment.learn),
                self.eval_rows,
            ),
        )
        atomic_write_text(p / HISTORY, _csv_text(list(HISTORY_COLUMNS), self.history))
        if self.best is not None:
            atomic_write_json(p / BEST, self.best_gait())
        atomic_write_json(
            p / CHECKPOINT,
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
        self._status("running", gen)


def _read_rows(path: Path, n: int, columns: list[str]) -> list[list[str]]:
    """The first `n` data rows of one of the run's CSVs, checked for shape and numbers.

    Every column but ``status`` and ``error`` must hold a number (or be empty).
    """
    width = len(columns)
    numeric = [j for j, c in enumerate(columns) if c not in ("status", "error")]
    if n == 0:
        return []
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))[1:]
    except FileNotFoundError:
        raise MartaInputError(f"{path} is missing; cannot resume") from None
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise MartaInputError(f"{path} cannot be read ({e}); cannot resume") from None
    if len(rows) < n:
        raise MartaInputError(f"{path} has {len(rows)} rows, the checkpoint expects {n}")
    for k, row in enumerate(rows[:n]):
        if len(row) != width:
            raise MartaInputError(
                f"{path}: row {k + 1} has {len(row)} fields, expected {width}; cannot resume"
            )
        for j in numeric:
            cell = row[j]
            try:
                if cell != "":
                    float(cell)
            except ValueError:
                raise MartaInputError(
                    f"{path}: row {k + 1}, column {j + 1} = {cell[:20]!r} is not a number; "
                    "cannot resume"
                ) from None
    return rows[:n]


def _clean_temps(path: Path) -> None:
    """Remove temporary files that a killed writer left behind (never anything else)."""
    for name in os.listdir(path):
        if _is_own_temp(name) and any(name.startswith(f".{f}.") for f in RUN_FILES):
            (path / name).unlink(missing_ok=True)
