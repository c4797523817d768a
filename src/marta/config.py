"""One resolved configuration: registry defaults + preset + overrides -> `TrainConfig`.

`resolve` is the only place where a training's defaults are filled in. Its precedence, from
weakest to strongest: the budget of the thesis (`DEFAULT_POPULATION`, `DEFAULT_GENERATIONS`;
for CMA-ES the population defaults to pycma's own, `cma_default_population`), the
experiment's own trial count, trial length and fitness, a preset (`PRESETS`), then the
caller's explicit values. The CLI, the Python API, the scripts and the benchmarks all go
through it, so `TrainConfig` never has to guess.

A `TrainConfig` is frozen and round-trips through JSON (`to_dict` / `from_dict`): it is the
content of a run's ``config.json``. How a run is executed (backend, workers, Ray address) is
not part of it: that never changes a result and is chosen on the command line each time.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from marta import __version__
from marta.errors import MartaInputError
from marta.experiments import (
    Experiment,
    experiment_from_dict,
    get_experiment,
    load_gains_file,
    parse_learn,
)
from marta.fitness import fitness_of

#: The thesis's GA budget (§6.4.1): a population of 100 over 80 generations.
DEFAULT_POPULATION = 100
DEFAULT_GENERATIONS = 80
#: Seed of a training when none is given.
DEFAULT_SEED = 100
OPTIMIZERS: tuple[str, ...] = ("ga", "cma", "map-elites")
#: Largest budget a config may ask for (population x generations), against typos.
MAX_GENERATIONS = 100_000
MAX_POPULATION = 100_000
MAX_SEED = 2**63


def cma_default_population(extra: int = 0) -> int:
    """CMA-ES's population when none is given: pycma's ``4 + floor(3 ln dim)``.

    ``dim`` is the number of genes of the TFS genome (Table 6: 9 genes, so 10) plus `extra`
    learned gains (`Experiment.learn`). The GA's population of 100 (the thesis's) is ten
    times that, which slows CMA-ES's adaptation per evaluation (see
    ``benchmarks/ga_operators.py``).
    """
    from marta.control.tfs import LOWER
    from marta.optim.cmaes import default_population

    return default_population(len(LOWER) + extra)


@dataclass(frozen=True)
class Preset:
    """A named training size; None leaves the experiment's (or the default) value.

    Attributes:
        population: Population size of the GA only: CMA-ES ignores it and keeps pycma's
            default (`cma_default_population`). A population given to `resolve` explicitly
            applies to either optimizer.
        generations: Generations after the initial population.
        trials: Trials per genome.
        seconds: Trial length [s].
        description: One line for help texts.
    """

    population: int | None = None
    generations: int | None = None
    trials: int | None = None
    seconds: float | None = None
    description: str = ""


PRESETS: dict[str, Preset] = {
    "quick": Preset(24, 10, 2, 10.0, "a demo-sized run: a few minutes on 2 cores"),
    "thesis": Preset(100, 80, 3, 35.0, "the thesis protocol: 100 x 80, 3 trials of 35 s"),
}


def _int(name: str, value: Any, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise MartaInputError(f"{name} = {value!r} must be an integer in [{lo}, {hi}]")
    return value


def _float(name: str, value: Any, lo: float, hi: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise MartaInputError(f"{name} = {value!r} must be a number in [{lo:g}, {hi:g}]")
    v = float(value)
    if not (math.isfinite(v) and lo <= v <= hi):
        raise MartaInputError(f"{name} = {value!r} is outside [{lo:g}, {hi:g}]")
    return v


def fitness_name(name: str) -> str:
    """The canonical spelling of a fitness name ("ff5" -> "FF5").

    Raises:
        MartaInputError: not a known fitness function.
    """
    fitness_of(name)
    return name.strip().upper()


def check_seed(name: str, value: Any) -> int:
    """A seed: an integer in [0, 2**63) (never folded modulo anything).

    Raises:
        MartaInputError: anything else.
    """
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < MAX_SEED:
        raise MartaInputError(f"{name} = {value!r} must be an integer in [0, 2**63)")
    return value


@dataclass(frozen=True)
class TrainConfig:
    """Everything that decides a training's result, fully resolved (see `resolve`).

    Attributes:
        experiment: The arm: controller (waist modes and gains, ankle strategy, ramp),
            perturbation ranges, registry label.
        optimizer: "ga" or "cma".
        fitness: Fitness name (FF1..FF8).
        population: Population size (GA) or CMA-ES popsize, resolved (never None).
        generations: Generations after the initial population.
        trials: Trials per genome.
        seconds: Trial length [s].
        seed: Run seed (optimizer and trial seeds derive from it).
        optimizer_options: Extra optimizer options (e.g. ``x0``, ``sigma0``), and
            ``bounds``: a narrower search box for some columns of the search vector, e.g.
            ``{"T": [0.4, 0.7]}`` (a gene or a learned gain's name, each inside its own
            bounds): a GA's random first population is drawn inside it (`search_bounds`).
        gains_file: The file the waist gains were read from, if any (a record only: the
            gains themselves are in `experiment`).
    """

    experiment: Experiment
    optimizer: str
    fitness: str
    population: int
    generations: int
    trials: int
    seconds: float
    seed: int
    optimizer_options: Mapping[str, Any] = field(default_factory=dict)
    gains_file: str | None = None

    def __post_init__(self) -> None:
        if self.optimizer not in OPTIMIZERS:
            raise MartaInputError(
                f"optimizer = {self.optimizer!r}; allowed: {', '.join(OPTIMIZERS)}"
            )
        if fitness_name(self.fitness) != self.fitness:
            raise MartaInputError(f"fitness = {self.fitness!r} must be spelled FF1..FF8")
        _int("population", self.population, 2, MAX_POPULATION)
        _int("generations", self.generations, 1, MAX_GENERATIONS)
        _int("trials", self.trials, 1, 1000)
        _float("seconds", self.seconds, 0.01, 3600.0)
        check_seed("seed", self.seed)
        if not isinstance(self.optimizer_options, Mapping):
            raise MartaInputError("optimizer_options must be a JSON object")
        object.__setattr__(self, "optimizer_options", dict(self.optimizer_options))
        self.search_bounds()  # a bad ``bounds`` option is refused here, before any run

    def search_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The optimizer's box: the experiment's, narrowed by the ``bounds`` option.

        Raises:
            MartaInputError: a ``bounds`` entry that names no column, is not [low, high]
                with low < high, or reaches outside the column's own bounds.
        """
        from marta.control.tfs import GENE_NAMES

        lower, upper = self.experiment.search_bounds()
        bounds = self.optimizer_options.get("bounds")
        if bounds is None:
            return lower, upper
        if not isinstance(bounds, Mapping):
            raise MartaInputError("optimizer_options bounds must be a JSON object")
        cols = [*GENE_NAMES, *self.experiment.learn]
        for name, pair in bounds.items():
            if name not in cols:
                raise MartaInputError(
                    f"optimizer_options bounds names {name!r}; allowed: {', '.join(cols)}"
                )
            j = cols.index(name)
            ok = (
                isinstance(pair, Sequence)
                and not isinstance(pair, str)
                and len(pair) == 2
                and all(isinstance(v, int | float) and not isinstance(v, bool) for v in pair)
            )
            if not ok or not lower[j] <= pair[0] < pair[1] <= upper[j]:
                raise MartaInputError(
                    f"optimizer_options bounds {name!r} = {pair!r}; allowed: [low, high] with "
                    f"{lower[j]:g} <= low < high <= {upper[j]:g}"
                )
            lower[j], upper[j] = float(pair[0]), float(pair[1])
        return lower, upper

    # ------------------------------------------------------------ JSON
    def result_dict(self) -> dict[str, Any]:
        """The settings that change results, as JSON (what `result_hash` hashes)."""
        return {
            "experiment": self.experiment.to_dict(),
            "optimizer": self.optimizer,
            "fitness": self.fitness,
            "population": self.population,
            "trials": self.trials,
            "seconds": self.seconds,
            "seed": self.seed,
            "optimizer_options": dict(self.optimizer_options),
            "gains_file": self.gains_file,
        }

    def to_dict(self) -> dict[str, Any]:
        """The content of config.json: the settings, the budget and the versions."""
        d = self.result_dict()
        d["generations"] = self.generations
        d["versions"] = versions()
        d["created"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], source: str = "config") -> TrainConfig:
        """Inverse of `to_dict`, checked against `schemas.CONFIG`.

        Keys that do not decide results (versions, the execution record) are ignored.

        Args:
            d: The parsed config.json.
            source: The file, for messages.

        Raises:
            MartaInputError: a missing or wrongly typed field (named).
        """
        from marta.schemas import CONFIG, validate

        validate(d, CONFIG, source)
        try:
            exp = d["experiment"]
            if not isinstance(exp, Mapping):
                raise MartaInputError("config: experiment must be a JSON object")
            return cls(
                experiment=experiment_from_dict(exp),
                optimizer=d.get("optimizer", "ga"),
                fitness=d["fitness"],
                population=d["population"],
                generations=d["generations"],
                trials=d["trials"],
                seconds=d["seconds"],
                seed=d["seed"],
                optimizer_options=d.get("optimizer_options") or {},
                gains_file=d.get("gains_file"),
            )
        except KeyError as e:
            raise MartaInputError(f"config: missing field {e.args[0]!r}") from None
        except (TypeError, AttributeError, ValueError) as e:
            if isinstance(e, MartaInputError):
                raise
            raise MartaInputError(f"config: {e}") from None

    def result_hash(self) -> str:
        """Hash of every setting that changes results (a checkpoint must match it)."""
        text = json.dumps(self.result_dict(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    # ------------------------------------------------------------ derived
    def with_generations(self, generations: int) -> TrainConfig:
        """The same run with another budget (`marta resume --generations`)."""
        return replace(self, generations=generations)

    def spec(self) -> Any:
        """What the evaluator ships to workers (`marta.evaluation.EvalSpec`)."""
        from marta.evaluation import EvalSpec

        return EvalSpec.make(self.experiment, self.fitness, self.trials, self.seconds, self.seed)

    def make_optimizer(self) -> Any:
        """A fresh optimizer for this run (`marta.optim.Optimizer`)."""
        from marta.optim import make_optimizer

        lower, upper = self.search_bounds()
        options = {k: v for k, v in self.optimizer_options.items() if k != "bounds"}
        return make_optimizer(
            self.optimizer,
            lower,
            upper,
            seed=self.seed,
            population=self.population,
            generations=self.generations,
            **options,
        )

    def planned_evaluations(self) -> int:
        """Genomes the run evaluates in all (the optimizer's budget)."""
        return int(self.make_optimizer().planned_evaluations)


def versions() -> dict[str, str]:
    """Versions of everything that can change a result."""
    import cma
    import numpy as np

    from marta._mujoco import mujoco

    return {
        "marta": __version__,
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        "cma": cma.__version__,
        "python": platform.python_version(),
        **numerics(),
    }


def kernels_changed(recorded: Mapping[str, Any] | None) -> str | None:
    """A one-line warning when this machine's kernels differ from a run's recorded ones.

    Args:
        recorded: The run's ``versions`` (config.json or recipe.json); None or a record
            from before `numerics` gives no warning.

    Returns:
        The warning, or None when the kernels match or were not recorded.
    """
    if not recorded:
        return None
    now = numerics()
    diff = [f"{k} {recorded[k]} -> {v}" for k, v in now.items() if recorded.get(k, v) != v]
    if not diff:
        return None
    return (
        f"warning: this machine's CPU kernels differ from the run's ({'; '.join(diff)}): a "
        "CMA-ES stage resumed here can step differently from an uninterrupted run"
    )


def numerics() -> dict[str, str]:
    """The CPU kernels numpy and its OpenBLAS picked on this machine.

    A trial does not depend on them (`marta.sim.sensors` uses libm), but CMA-ES does: pycma's
    linear algebra goes through OpenBLAS and its other arithmetic through numpy, whose
    kernels for AVX-512 and for AVX2 round differently, so one seed's CMA-ES stage takes
    other steps on another CPU (RESULTS §23; DESIGN §5 names the variables that pin them).
    """
    import ctypes
    import glob

    import numpy as np

    out = {"numpy_simd": "unknown", "openblas_core": "unknown"}
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

        out["numpy_simd"] = " ".join(k for k in __cpu_dispatch__ if __cpu_features__.get(k))
    except ImportError:  # another numpy layout: say so rather than guess
        pass
    libs = glob.glob(os.path.join(os.path.dirname(np.__file__), os.pardir, "numpy.libs",
                                  "libscipy_openblas*.so*"))  # fmt: skip
    for lib in libs:
        try:
            fn = ctypes.CDLL(lib).scipy_openblas_get_corename64_
        except (OSError, AttributeError):
            continue
        fn.restype = ctypes.c_char_p
        out["openblas_core"] = fn().decode()
        break
    return out


def resolve_experiment(
    experiment: str | Experiment | Mapping[str, Any],
    gains: str | os.PathLike[str] | Mapping[str, Any] | None = None,
) -> tuple[Experiment, str | None]:
    """An experiment from a registry name, an object or its dict, with waist gains applied.

    Args:
        experiment: Registry name, `Experiment`, or `Experiment.to_dict` output.
        gains: A gains file (path) or a mapping joint -> (kp, ki, kd); None keeps the
            experiment's.

    Returns:
        The experiment, and the gains file's path (None unless `gains` was a path).
    """
    if isinstance(experiment, str):
        exp = get_experiment(experiment)
    elif isinstance(experiment, Experiment):
        exp = experiment
    elif isinstance(experiment, Mapping):
        exp = experiment_from_dict(experiment)
    else:
        raise MartaInputError(f"experiment: expected a name or an Experiment, got {experiment!r}")
    gains_file = None
    if gains is not None:
        if isinstance(gains, str | os.PathLike):
            gains_file = str(gains)
            gains = load_gains_file(Path(gains))
        exp = exp.with_gains({k: (v[0], v[1], v[2]) for k, v in dict(gains).items()})
    return exp, gains_file


def resolve(
    experiment: str | Experiment | Mapping[str, Any],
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
    optimizer_options: Mapping[str, Any] | None = None,
    learn: str | Sequence[str] | None = None,
    start_learned: Mapping[str, float] | None = None,
) -> TrainConfig:
    """Merge registry defaults, a preset and explicit values into one `TrainConfig`.

    Args:
        experiment: Registry name (`marta experiments`), `Experiment` or its dict.
        preset: A `PRESETS` name; its values override the experiment's defaults.
        optimizer: "ga" or "cma".
        fitness: FF1..FF8; default the experiment's.
        population: Population size. Default for the GA: the preset's, else
            `DEFAULT_POPULATION` (100, the thesis's). Default for CMA-ES: pycma's
            ``4 + floor(3 ln 9) = 10`` (`cma_default_population`), whatever the preset,
            whose population is the GA's. An explicit value wins for either.
        generations: Generations; default the preset's, else `DEFAULT_GENERATIONS`.
        trials: Trials per genome; default the preset's, else the experiment's.
        seconds: Trial length [s]; default the preset's, else the experiment's.
        seed: Run seed, in [0, 2**63).
        gains: Waist gains file or mapping (see `resolve_experiment`).
        optimizer_options: Extra options of the optimizer.
        learn: Gains to learn beside the genome (`experiments.LEARNABLE` names or groups,
            e.g. ``"balance"``); None keeps the experiment's `learn`. Nine-gene start
            genomes in `optimizer_options` are extended by the experiment's values.
        start_learned: Values of learnable gains from the gait a run starts from
            (`Experiment.learned_values`); those in `learn` replace the experiment's
            values, so a run that goes on from a gait walks its genome with its gains.
            The others are ignored.

    Raises:
        MartaInputError: an unknown name or a value out of range (named).
    """
    exp, gains_file = resolve_experiment(experiment, gains)
    if learn is not None:
        exp = replace(exp, learn=parse_learn(learn))
    if start_learned:
        exp = exp.with_learned({k: v for k, v in start_learned.items() if k in exp.learn})
    if preset is None:
        p = Preset()
    elif preset in PRESETS:
        p = PRESETS[preset]
    else:
        raise MartaInputError(f"preset = {preset!r}; allowed: {', '.join(PRESETS)}")

    def pick(explicit: Any, from_preset: Any, default: Any) -> Any:
        return (
            explicit
            if explicit is not None
            else (from_preset if from_preset is not None else default)
        )

    if optimizer == "cma":
        pop = population if population is not None else cma_default_population(len(exp.learn))
    else:
        pop = pick(population, p.population, DEFAULT_POPULATION)
    return TrainConfig(
        experiment=exp,
        optimizer=optimizer,
        fitness=fitness_name(fitness or exp.fitness),
        population=pop,
        generations=pick(generations, p.generations, DEFAULT_GENERATIONS),
        trials=pick(trials, p.trials, exp.trials),
        seconds=float(pick(seconds, p.seconds, exp.seconds)),
        seed=seed,
        optimizer_options=_extend_starts(exp, optimizer_options or {}),
        gains_file=gains_file,
    )


def _extend_starts(exp: Experiment, options: Mapping[str, Any]) -> dict[str, Any]:
    """Options whose start genomes (``x0``, ``initial_population``) carry `exp`'s gains.

    Nine-gene starts get `Experiment.extend`'s values after their genes; longer ones are
    already search vectors.
    """
    from marta.control.tfs import LOWER

    out = dict(options)
    if not exp.learn:
        return out

    def ext(g: Sequence[float]) -> list[float]:
        return exp.extend(g).tolist() if len(g) == len(LOWER) else list(g)

    if "x0" in out:
        out["x0"] = ext(out["x0"])
    if "initial_population" in out:
        out["initial_population"] = [ext(g) for g in out["initial_population"]]
    return out
