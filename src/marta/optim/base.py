"""The ask/tell protocol shared by every optimizer, its registry and factory.

The protocol follows pycma's shape so that evaluators and the run loop never care which
optimizer they drive::

    opt = make_optimizer("ga", lower, upper, seed=100)
    while not opt.stop():
        genomes = opt.ask()                 # (n, dim) float64, inside [lower, upper]
        opt.tell(genomes, fitness(genomes))  # 1-D, higher is better
    opt.result.best_genome

Conventions that hold for every optimizer:

* Fitness is maximised. Only the CMA-ES adapter negates it, internally, for ``cma``.
* ``ask()`` is idempotent: until ``tell()`` it returns the same outstanding batch, so a
  checkpoint written between the two, or a retry of a crashed evaluation, cannot desync
  the random stream.
* ``tell()`` accepts exactly the outstanding batch (same values, same order).
* Every random draw comes from one ``numpy.random.Generator`` seeded from ``seed``; no
  global random state is read or written.
* ``state_dict()`` is plain JSON (lists, floats, ints, strings, ``None``); loading it into
  a fresh optimizer built with the same options continues bit-identically.
"""

from __future__ import annotations

import abc
import inspect
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

import numpy as np

from marta.errors import MartaInputError

#: Version of the ``state_dict`` layout; bump it when the layout changes.
STATE_VERSION = 1

#: Options that may differ between a checkpoint and the optimizer that loads it (``marta
#: resume DIR --generations N`` extends a run); every other option must match.
RESUMABLE_OPTIONS = frozenset({"generations"})


class StateMismatchError(ValueError):
    """A state dict does not fit this optimizer, or replaying it did not reproduce it."""


@dataclass(frozen=True)
class OptimizerResult:
    """The best genome seen so far and the optimizer's counters.

    Attributes:
        best_genome: Best genome told so far, shape ``(dim,)``; empty before the first tell.
        best_fitness: Its fitness (higher is better); ``-inf`` before the first tell.
        evaluations: Number of genomes told so far.
        generation: Completed generations (the GA's initial population is generation 0).
    """

    best_genome: np.ndarray
    best_fitness: float
    evaluations: int
    generation: int


#: Registry of the optimizers by their CLI name (``--optimizer``), filled by
#: :func:`register_optimizer`; ``marta.optim`` imports every module that registers one.
OPTIMIZERS: dict[str, type[Optimizer]] = {}

_T = TypeVar("_T", bound="type[Optimizer]")


def register_optimizer(cls: _T) -> _T:
    """Class decorator: add ``cls`` to :data:`OPTIMIZERS` under ``cls.name``."""
    if cls.name in OPTIMIZERS and OPTIMIZERS[cls.name] is not cls:
        raise ValueError(f"optimizer name {cls.name!r} registered twice")
    OPTIMIZERS[cls.name] = cls
    return cls


def option_names(cls: type[Optimizer]) -> tuple[str, ...]:
    """Keyword options accepted by an optimizer class (its keyword-only parameters)."""
    params = inspect.signature(cls.__init__).parameters.values()
    return tuple(p.name for p in params if p.kind is inspect.Parameter.KEYWORD_ONLY)


def make_optimizer(
    name: str,
    lower: Sequence[float] | np.ndarray,
    upper: Sequence[float] | np.ndarray,
    seed: int,
    **options: Any,
) -> Optimizer:
    """Build a registered optimizer by name.

    Args:
        name: Registry key, e.g. ``"ga"`` or ``"cma"``.
        lower: Lower bound of each gene (gene units, e.g. s or rad).
        upper: Upper bound of each gene, strictly above ``lower``.
        seed: Non-negative integer seeding the optimizer's only random generator.
        **options: Optimizer options (see each class); ``None`` values mean "default".

    Returns:
        A fresh optimizer.

    Raises:
        MartaInputError: Unknown name, unknown option or an option outside its range.
    """
    if name not in OPTIMIZERS:
        raise MartaInputError(f"optimizer must be one of {', '.join(OPTIMIZERS)}; got {name!r}")
    cls = OPTIMIZERS[name]
    allowed = option_names(cls)
    for key in options:
        if key not in allowed:
            raise MartaInputError(
                f"optimizer option {key!r} is not known to {name!r}; allowed: {', '.join(allowed)}"
            )
    return cls(lower, upper, seed, **{k: v for k, v in options.items() if v is not None})


def optimizer_from_state(state: Mapping[str, Any], **overrides: Any) -> Optimizer:
    """Rebuild an optimizer from :meth:`Optimizer.state_dict` output.

    Args:
        state: A state dict, e.g. read back from ``checkpoint.json``.
        **overrides: Options to change on resume; only :data:`RESUMABLE_OPTIONS`.

    Returns:
        An optimizer that continues exactly where ``state`` left off.

    Raises:
        MartaInputError: An override that cannot change on resume.
        StateMismatchError: The state is malformed or does not replay.
    """
    for key in overrides:
        if key not in RESUMABLE_OPTIONS:
            raise MartaInputError(
                f"option {key!r} cannot change on resume; only {', '.join(RESUMABLE_OPTIONS)}"
            )
    try:
        options = dict(state["options"]) | overrides
        opt = make_optimizer(
            state["name"], state["lower"], state["upper"], state["seed"], **options
        )
    except (KeyError, TypeError) as exc:
        raise StateMismatchError(f"malformed optimizer state: {exc!r}") from exc
    opt.load_state_dict(state)
    return opt


# --- validation helpers: each raises MartaInputError with a one-line message ---------------


def check_int(name: str, value: Any, minimum: int) -> int:
    """Return ``value`` as an int if it is an integer >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise MartaInputError(f"{name} must be an integer >= {minimum}; got {value!r}")
    return int(value)


def check_float(
    name: str,
    value: Any,
    low: float,
    high: float,
    *,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """Return ``value`` as a float if it lies in the interval from ``low`` to ``high``."""
    bad_type = isinstance(value, bool) or not isinstance(value, int | float | np.number)
    x = math.nan if bad_type else float(value)
    above_low = x > low if low_open else x >= low
    below_high = x < high if high_open else x <= high
    if not (above_low and below_high):
        interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
        raise MartaInputError(f"{name} must be a number in {interval}; got {value!r}")
    return x


def check_choice(name: str, value: Any, choices: Sequence[str]) -> str:
    """Return ``value`` if it is one of ``choices``."""
    if value not in choices:
        raise MartaInputError(f"{name} must be one of {', '.join(choices)}; got {value!r}")
    return str(value)


def check_bounds(
    lower: Sequence[float] | np.ndarray, upper: Sequence[float] | np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Validate gene bounds and return them as read-only float64 arrays."""
    lo = np.array(lower, dtype=np.float64, copy=True)
    hi = np.array(upper, dtype=np.float64, copy=True)
    if lo.ndim != 1 or lo.shape != hi.shape or lo.size == 0:
        raise MartaInputError(
            f"bounds must be two 1-D sequences of equal, non-zero length; got shapes "
            f"{lo.shape} and {hi.shape}"
        )
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise MartaInputError("bounds must be finite numbers")
    bad = np.flatnonzero(~(lo < hi))
    if bad.size:
        i = int(bad[0])
        raise MartaInputError(f"bounds: gene {i} needs lower < upper; got [{lo[i]}, {hi[i]}]")
    lo.flags.writeable = False
    hi.flags.writeable = False
    return lo, hi


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """True when two float64 arrays have the same shape and the same bytes."""
    a64 = np.ascontiguousarray(a, dtype=np.float64)
    b64 = np.ascontiguousarray(b, dtype=np.float64)
    return a64.shape == b64.shape and a64.tobytes() == b64.tobytes()


def matrix_from_json(value: Any, name: str, dim: int) -> np.ndarray:
    """Turn a JSON list of lists into an ``(n, dim)`` float64 array, or fail clearly."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise StateMismatchError(f"state field {name!r} must be a list of {dim}-gene rows")
    return arr


class Optimizer(abc.ABC):
    """Base class for every optimizer: bounds, seed, ask/tell bookkeeping, best-so-far.

    Subclasses implement :meth:`_propose` (the next batch), :meth:`_accept` (learn from
    its fitness), :meth:`stop`, :attr:`options` and the state (de)serialisation hooks.

    Args:
        lower: Lower bound of each gene (gene units).
        upper: Upper bound of each gene, strictly above ``lower``.
        seed: Non-negative integer; the only source of randomness.

    Raises:
        MartaInputError: Bad bounds or seed.
    """

    #: Registry key and the ``name`` field of the state dict.
    name: ClassVar[str] = ""

    #: Whether the first batch is generation 0 (GA, MAP-Elites: an initial population, so
    #: a budget of G generations asks G + 1 batches) rather than generation 1 (CMA-ES).
    initial_generation: ClassVar[bool] = False
    #: Options added after states of this optimizer were first written, with the value
    #: that an older state, which lacks the key, was run with; such a state still loads.
    added_options: ClassVar[Mapping[str, Any]] = {}

    def __init__(
        self, lower: Sequence[float] | np.ndarray, upper: Sequence[float] | np.ndarray, seed: int
    ) -> None:
        self._lower, self._upper = check_bounds(lower, upper)
        self._seed = check_int("seed", seed, 0)
        self._rng = np.random.default_rng(self._seed)
        self._pending: np.ndarray | None = None
        self._evaluations = 0
        self._generation = 0
        self._best_genome = np.empty(0)
        self._best_fitness = -math.inf

    # --- public protocol ---------------------------------------------------------------

    @property
    def lower(self) -> np.ndarray:
        """Lower gene bounds (read-only), shape ``(dim,)``."""
        return self._lower

    @property
    def upper(self) -> np.ndarray:
        """Upper gene bounds (read-only), shape ``(dim,)``."""
        return self._upper

    @property
    def dim(self) -> int:
        """Number of genes."""
        return int(self._lower.size)

    @property
    def seed(self) -> int:
        """The seed this optimizer was built with."""
        return self._seed

    @property
    @abc.abstractmethod
    def options(self) -> dict[str, Any]:
        """Fully resolved options as JSON-safe values (what ``config.json`` records)."""

    def ask(self) -> np.ndarray:
        """Return the next batch of genomes to evaluate.

        Returns:
            A fresh ``(n, dim)`` float64 array inside ``[lower, upper]``. Calling again
            before :meth:`tell` returns the same batch.
        """
        if self._pending is None:
            batch = np.clip(self._propose(), self._lower, self._upper)
            batch.flags.writeable = False
            self._pending = batch
        return self._pending.copy()

    def tell(
        self, genomes: np.ndarray | Sequence[Sequence[float]], fitness: Sequence[float] | np.ndarray
    ) -> None:
        """Report the fitness of the outstanding batch.

        Args:
            genomes: The array the last :meth:`ask` returned (same values and order).
            fitness: One finite fitness per genome, higher is better.

        Raises:
            RuntimeError: No batch is outstanding.
            ValueError: ``genomes`` is not the outstanding batch, or ``fitness`` has the
                wrong shape or non-finite values (map failed evaluations to a finite
                value before telling).
        """
        if self._pending is None:
            raise RuntimeError("tell() called without an outstanding ask()")
        pending = self._pending
        told = np.asarray(genomes, dtype=np.float64)
        if told.shape != pending.shape or not np.array_equal(told, pending):
            raise ValueError("tell() genomes differ from the batch the last ask() returned")
        fit = np.array(fitness, dtype=np.float64, copy=True)
        if fit.shape != (pending.shape[0],):
            raise ValueError(f"fitness must have shape ({pending.shape[0]},); got {fit.shape}")
        if not np.all(np.isfinite(fit)):
            raise ValueError("fitness must be finite; map failed evaluations to a finite value")
        self._accept(pending, fit)
        best = int(np.argmax(fit))
        if fit[best] > self._best_fitness:
            self._best_fitness = float(fit[best])
            self._best_genome = pending[best].copy()
        self._evaluations += int(fit.size)
        self._pending = None

    @abc.abstractmethod
    def stop(self) -> dict[str, object]:
        """Why the optimizer is done, e.g. ``{"generations": 80}``; empty while running."""

    @property
    def planned_evaluations(self) -> int:
        """Genomes this optimizer asks for before `stop` says so (its budget)."""
        raise NotImplementedError

    @property
    def result(self) -> OptimizerResult:
        """Best genome and fitness seen so far, with the evaluation and generation counts."""
        return OptimizerResult(
            best_genome=self._best_genome.copy(),
            best_fitness=self._best_fitness,
            evaluations=self._evaluations,
            generation=self._generation,
        )

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue bit-identically, as plain JSON-safe values."""
        state: dict[str, Any] = {
            "name": self.name,
            "version": STATE_VERSION,
            "seed": self._seed,
            "lower": self._lower.tolist(),
            "upper": self._upper.tolist(),
            "options": self.options,
            "rng": self._rng.bit_generator.state,
            "pending": None if self._pending is None else self._pending.tolist(),
            "evaluations": self._evaluations,
            "generation": self._generation,
            # None rather than -inf: bare JSON has no infinity.
            "best_fitness": None if self._evaluations == 0 else self._best_fitness,
            "best_genome": self._best_genome.tolist(),
        }
        state.update(self._extra_state())
        return state

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Continue from ``state``, produced by an optimizer of this class and options.

        Args:
            state: Output of :meth:`state_dict`, possibly through ``json.dumps``/``loads``.

        Raises:
            StateMismatchError: Different optimizer, bounds, seed or (non-resumable)
                options, a malformed state, or a replay that did not reproduce it.
        """
        try:
            self._check_compatible(state)
            self._load(state)
        except StateMismatchError:
            raise
        except (KeyError, TypeError, ValueError) as exc:
            raise StateMismatchError(f"malformed {self.name} state: {exc!r}") from exc

    # --- subclass hooks ------------------------------------------------------------------

    @abc.abstractmethod
    def _propose(self) -> np.ndarray:
        """Draw the next batch, shape ``(n, dim)``; it is clipped to the bounds afterwards."""

    @abc.abstractmethod
    def _accept(self, genomes: np.ndarray, fitness: np.ndarray) -> None:
        """Learn from the fitness of ``genomes`` (the outstanding batch)."""

    @abc.abstractmethod
    def _extra_state(self) -> dict[str, Any]:
        """Subclass fields to add to :meth:`state_dict`, JSON-safe."""

    @abc.abstractmethod
    def _load(self, state: Mapping[str, Any]) -> None:
        """Restore from a state already checked by :meth:`_check_compatible`."""

    # --- helpers for subclasses ----------------------------------------------------------

    def _check_compatible(self, state: Mapping[str, Any]) -> None:
        if state.get("name") != self.name:
            raise StateMismatchError(f"state is for {state.get('name')!r}, not {self.name!r}")
        if state.get("version") != STATE_VERSION:
            raise StateMismatchError(
                f"state version {state.get('version')!r} is not {STATE_VERSION}"
            )
        if state.get("seed") != self._seed:
            raise StateMismatchError(f"state seed {state.get('seed')!r} is not {self._seed}")
        for key, mine in (("lower", self._lower), ("upper", self._upper)):
            theirs = np.asarray(state.get(key), dtype=np.float64)
            if not same_bits(theirs, mine):
                raise StateMismatchError(f"state {key} bounds differ from this optimizer's")
        theirs_opts = state.get("options")
        if not isinstance(theirs_opts, Mapping):
            raise StateMismatchError("state has no 'options' mapping")
        mine_opts = self.options
        theirs_opts = {**self.added_options, **theirs_opts}
        for key in sorted(set(mine_opts) | set(theirs_opts)):
            if key in RESUMABLE_OPTIONS:
                continue
            if mine_opts.get(key) != theirs_opts.get(key):
                raise StateMismatchError(
                    f"option {key!r} differs: state has {theirs_opts.get(key)!r}, "
                    f"this optimizer {mine_opts.get(key)!r}"
                )

    def _load_common(self, state: Mapping[str, Any]) -> None:
        """Restore the base-class fields (counters, best, pending batch, RNG)."""
        self._rng.bit_generator.state = dict(state["rng"])
        pending = state["pending"]
        if pending is None:
            self._pending = None
        else:
            batch = matrix_from_json(pending, "pending", self.dim)
            batch.flags.writeable = False
            self._pending = batch
        self._evaluations = check_state_int(state, "evaluations")
        self._generation = check_state_int(state, "generation")
        if state["best_fitness"] is None:
            self._best_fitness = -math.inf
            self._best_genome = np.empty(0)
        else:
            self._best_fitness = float(state["best_fitness"])
            self._best_genome = np.asarray(state["best_genome"], dtype=np.float64).copy()
            if self._best_genome.shape != (self.dim,):
                raise StateMismatchError(f"state best_genome must have {self.dim} genes")


def check_state_int(state: Mapping[str, Any], key: str) -> int:
    """Read a non-negative integer field of a state dict."""
    value = state[key]
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise StateMismatchError(f"state field {key!r} must be a non-negative integer")
    return value


#: Signature of an objective used by :func:`run_optimizer`: genomes ``(n, dim)`` ->
#: fitness ``(n,)``, higher is better.
Objective = Callable[[np.ndarray], np.ndarray]


def run_optimizer(
    opt: Optimizer, objective: Objective, max_evaluations: int | None = None
) -> OptimizerResult:
    """Drive ``opt`` with a vectorised objective until it stops or the budget is spent.

    A convenience for tests, benchmarks and tuning scripts; the training run loop drives
    the protocol itself so that it can checkpoint between generations.

    Args:
        opt: Any optimizer.
        objective: Maps a batch of genomes to their fitness (higher is better).
        max_evaluations: Stop before a batch would exceed this many evaluations.

    Returns:
        The optimizer's result when it stopped.
    """
    while not opt.stop():
        genomes = opt.ask()
        if max_evaluations is not None and opt.result.evaluations + len(genomes) > max_evaluations:
            break
        opt.tell(genomes, np.asarray(objective(genomes), dtype=np.float64))
    return opt.result
