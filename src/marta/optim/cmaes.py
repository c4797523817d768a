"""CMA-ES through pycma (``cma.CMAEvolutionStrategy``) behind the ask/tell protocol.

Design choices:

* cma works in bound-normalised coordinates ``x`` in ``[0, 1]^dim`` with its own
  ``bounds=[0, 1]`` option (the default ``BoundTransform`` handler), and a genome is
  ``lower + x * (upper - lower)``; so one ``sigma0`` fits genes of any unit and range.
* ``x0`` is uniform in ``[0, 1]^dim`` from the seed (``x0="random"``), or the centre of
  the box (``x0="center"``).
* Randomness: cma's ``seed`` option only seeds NumPy's *global* generator, which two
  optimizers in one process (or any other library) would share. Instead cma's ``randn``
  option is bound to this optimizer's own ``numpy.random.Generator`` and ``seed`` is NaN,
  which tells cma to leave the global state alone; the same seed then gives the same run.
* Fitness is maximised by the protocol; it is negated here because cma minimises.
* Checkpoints must be JSON, and cma's internals are not. The state stores every asked
  batch and its fitness; loading replays them through a fresh cma instance and checks
  that each replayed ask is bit-identical to the stored one (and that the generator ends
  in the stored state), raising :class:`~marta.optim.base.StateMismatchError` otherwise.
* :meth:`CMAES.stop` reports only the generation budget unless ``early_stop=True``: cma's
  own criteria fire on flat fitness, e.g. ``tolfun`` after one generation in which every
  gait fell (FF1 = 0), which would end a walking run before it started.
"""

from __future__ import annotations

import contextlib
import math
import warnings
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import cma
import numpy as np

from marta.errors import MartaInputError
from marta.optim.base import (
    Optimizer,
    StateMismatchError,
    check_choice,
    check_float,
    check_int,
    matrix_from_json,
    register_optimizer,
    same_bits,
)

X0_MODES = ("random", "center")


def default_population(dim: int) -> int:
    """The popsize pycma picks for ``dim`` genes, ``4 + floor(3 ln dim)`` (10 for 9 genes).

    Args:
        dim: Number of genes, >= 1.

    Returns:
        The popsize ``cma.CMAEvolutionStrategy`` picks when given none.
    """
    return 4 + math.floor(3.0 * math.log(dim))


class _GeneratorRandn:
    """cma's ``randn(*shape)`` option, drawing from a caller-owned Generator."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


@register_optimizer
class CMAES(Optimizer):
    """CMA-ES over the bound-normalised genome (see the module docstring).

    Args:
        lower: Lower bound of each gene (gene units, e.g. s or rad).
        upper: Upper bound of each gene.
        seed: Seed of the only random generator.
        population: Samples per generation (cma's ``popsize``, >= 2); None for cma's
            default ``4 + floor(3 ln dim)`` (:func:`default_population`).
        generations: Generations (ask/tell rounds) before :meth:`stop` says so.
        sigma0: Initial step size in normalised coordinates, in (0, 1] (0.3: about a
            third of every gene's range).
        x0: ``"random"`` (uniform in the bounds, from the seed), ``"center"``, or a start
            genome in gene units (e.g. a known gait to refine, with a small ``sigma0``).
        early_stop: Also stop on cma's own termination criteria (tolfun, tolx, ...).

    Raises:
        MartaInputError: An option outside its range.
    """

    name = "cma"

    def __init__(
        self,
        lower: Sequence[float] | np.ndarray,
        upper: Sequence[float] | np.ndarray,
        seed: int,
        *,
        population: int | None = None,
        generations: int = 80,
        sigma0: float = 0.3,
        x0: str | Sequence[float] = "random",
        early_stop: bool = False,
    ) -> None:
        super().__init__(lower, upper, seed)
        self._popsize = None if population is None else check_int("population", population, 2)
        self._generations = check_int("generations", generations, 1)
        self._sigma0 = check_float("sigma0", sigma0, 0.0, 1.0, low_open=True)
        if isinstance(x0, str):
            self._x0_mode: str | list[float] = check_choice("x0", x0, X0_MODES)
        else:
            g = np.asarray(x0, dtype=np.float64)
            if g.shape != (self.dim,) or not np.all(np.isfinite(g)):
                raise MartaInputError(f"x0 must be {self.dim} finite genes; got {x0!r}")
            if np.any(g < self.lower) or np.any(g > self.upper):
                raise MartaInputError("x0 has genes outside their bounds")
            self._x0_mode = [float(v) for v in g]
        if not isinstance(early_stop, bool):
            raise MartaInputError(f"early_stop must be true or false; got {early_stop!r}")
        self._early_stop = early_stop
        self._history: list[tuple[np.ndarray, np.ndarray]] = []
        self._pending_x: list[np.ndarray] | None = None
        self._es = self._new_strategy()

    def _new_strategy(self) -> cma.CMAEvolutionStrategy:
        """A cma instance in its initial state, drawing from ``self._rng`` (reset first)."""
        self._rng = np.random.default_rng(self._seed)
        if self._x0_mode == "random":
            x0 = self._rng.random(self.dim)
        elif self._x0_mode == "center":
            x0 = np.full(self.dim, 0.5)
        else:
            x0 = (np.asarray(self._x0_mode) - self.lower) / (self.upper - self.lower)
        opts: dict[str, Any] = {
            "bounds": [0.0, 1.0],
            "seed": math.nan,
            "randn": _GeneratorRandn(self._rng),
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
            # The run loop owns the budget; cma's default maxiter must never end a run.
            "maxiter": math.inf,
            "maxfevals": math.inf,
        }
        if self._popsize is not None:
            opts["popsize"] = self._popsize
        with _quiet():
            return cma.CMAEvolutionStrategy(x0, self._sigma0, opts)

    # --- properties ----------------------------------------------------------------------

    @property
    def options(self) -> dict[str, Any]:
        """Resolved options, JSON-safe (``population`` is the actual popsize)."""
        return {
            "population": int(self._es.popsize),
            "generations": self._generations,
            "sigma0": self._sigma0,
            "x0": self._x0_mode,
            "early_stop": self._early_stop,
        }

    @property
    def sigma(self) -> float:
        """Current overall step size in normalised coordinates."""
        return float(self._es.sigma)

    @property
    def planned_evaluations(self) -> int:
        """Popsize x generations."""
        return int(self._es.popsize) * self._generations

    def stop(self) -> dict[str, object]:
        """``{"generations": G}`` when the budget is spent, plus cma's if ``early_stop``."""
        reasons: dict[str, object] = {}
        if self._generation >= self._generations:
            reasons["generations"] = self._generation
        if self._early_stop and self._generation > 0:
            with _quiet():
                for key, value in self._es.stop().items():
                    reasons[str(key)] = _json_scalar(value)
        return reasons

    # --- ask/tell ------------------------------------------------------------------------

    def _propose(self) -> np.ndarray:
        with _quiet():
            xs = self._es.ask()
        self._pending_x = xs
        return self._to_genomes(np.asarray(xs, dtype=np.float64))

    def _to_genomes(self, x: np.ndarray) -> np.ndarray:
        return np.clip(self.lower + x * (self.upper - self.lower), self.lower, self.upper)

    def _accept(self, genomes: np.ndarray, fitness: np.ndarray) -> None:
        assert self._pending_x is not None
        with _quiet():
            self._es.tell(self._pending_x, (-fitness).tolist())
        self._pending_x = None
        self._history.append((genomes.copy(), fitness.copy()))
        self._generation += 1

    # --- state ---------------------------------------------------------------------------

    def _extra_state(self) -> dict[str, Any]:
        return {
            "history": [{"genomes": g.tolist(), "fitness": f.tolist()} for g, f in self._history]
        }

    def _load(self, state: Mapping[str, Any]) -> None:
        history = [
            (
                matrix_from_json(entry["genomes"], "history.genomes", self.dim),
                np.asarray(entry["fitness"], dtype=np.float64),
            )
            for entry in state["history"]
        ]
        self._es = self._new_strategy()
        self._history = []
        self._pending = None
        self._pending_x = None
        self._generation = 0
        for i, (genomes, fitness) in enumerate(history):
            if fitness.shape != (genomes.shape[0],) or not np.all(np.isfinite(fitness)):
                raise StateMismatchError(f"cma state: bad fitness in generation {i}")
            self._accept(self._replay_ask(genomes, f"generation {i}"), fitness)
            self._pending = None
        if state["pending"] is not None:
            pending = matrix_from_json(state["pending"], "pending", self.dim)
            self._replay_ask(pending, "the outstanding ask")
        if self._rng.bit_generator.state != dict(state["rng"]):
            raise StateMismatchError("cma replay left the random generator in another state")
        pending_x = self._pending_x
        self._load_common(state)
        self._pending_x = pending_x
        if self._generation != len(history):
            raise StateMismatchError("cma state: generation does not match its history")

    def _replay_ask(self, expected: np.ndarray, what: str) -> np.ndarray:
        """Ask the fresh cma instance again and insist on the stored batch."""
        self._pending = None
        asked = self.ask()
        if not same_bits(asked, expected):
            raise StateMismatchError(
                f"cma replay of {what} did not reproduce the stored genomes bit for bit "
                "(different cma/numpy version or platform?); cannot resume exactly"
            )
        return asked


def _json_scalar(value: Any) -> object:
    """Make the values of cma's stop dict (numpy scalars, lists) JSON-safe."""
    if isinstance(value, bool | int | float | str) or value is None:
        return value
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, list | tuple):
        return [_json_scalar(v) for v in value]
    return str(value)


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """Silence cma's own warnings (its console output is off via ``verbose=-9``)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", module=r"cma(\..*)?$")
        yield
