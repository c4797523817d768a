"""Steady-state genetic algorithm with GALib's ``GASteadyStateGA`` semantics (thesis §5.2).

One generation (GALib's ``step()``), with ``n = round(p_replacement * population)``:

1. scale the population's raw fitness (sigma truncation, eq. 72, by default);
2. pick ``2 * ceil(n / 2)`` parents by roulette wheel on the scaled fitness;
3. each pair crosses over with probability ``p_crossover`` (one-point: the cut ``c`` is
   uniform in ``1..dim-1``; children are ``a[:c] + b[c:]`` and ``b[:c] + a[c:]``), else
   the children are copies of the parents; with an odd ``n`` the last pair yields only
   its first child;
4. every child is mutated (uniform mutation: a mutated gene gets a new value uniform in
   that gene's bounds);
5. the children are evaluated (``ask``/``tell``), join the population, and the
   ``population`` best of the union survive, so the best genome is never lost.

Generation 0 is the initial population: uniform in the bounds, or seeded from
``initial_population``. With the thesis's defaults (§6.4.1) a run evaluates
``100 + 80 * 80 = 6500`` genomes.

Not in the thesis, as options (the defaults stay the thesis's operators, bit for bit):
real-valued operators after Deb, simulated binary crossover (``crossover="sbx"``,
:func:`sbx_crossover`) and polynomial mutation (``mutation="polynomial"``,
:func:`polynomial_mutation`), and ``dedupe``, which changes children that are exact
copies of a population member so that no evaluation is spent on a copy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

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
)

SCALINGS = ("sigma", "linear", "none")
MUTATIONS = ("per_gene", "galib", "polynomial")
CROSSOVERS = ("one_point", "sbx")
#: Probability that SBX crosses a given gene of a crossing pair (Deb's NSGA-II code, pymoo).
SBX_GENE_PROBABILITY = 0.5
#: Parents closer than this in a gene are not crossed there (SBX divides by their distance).
SBX_EPS = 1e-14


def sigma_truncation(fitness: np.ndarray, c: float = 2.0) -> np.ndarray:
    """Sigma truncation scaling, thesis eq. 72 (Goldberg 1989, p. 124).

    ``f' = f - (f_avg - c * f_dev)``, negatives set to 0. ``f_dev`` is the sample standard
    deviation (divisor ``n - 1``; 0 for one individual), as GALib's ``GAPopulation::dev()``.

    Args:
        fitness: Raw fitness of the population, 1-D.
        c: Multiple of the standard deviation below the mean that scales to 0.

    Returns:
        Scaled fitness, non-negative, same shape.
    """
    f = np.asarray(fitness, dtype=np.float64)
    dev = float(np.std(f, ddof=1)) if f.size > 1 else 0.0
    return np.maximum(f - (float(np.mean(f)) - c * dev), 0.0)


def linear_scaling(fitness: np.ndarray, multiplier: float = 1.2) -> np.ndarray:
    """GALib's linear scaling ``f' = a f + b`` (Goldberg's prescale), thesis §3.2.3.6.

    ``a`` and ``b`` keep the average (``f'_avg = f_avg``) and, with ``C = multiplier``:

    * if ``f_avg == f_max``: ``a = 1, b = 0`` (a uniform population stays as it is);
    * elif ``f_min > (C f_avg - f_max) / (C - 1)``: the best gets ``C`` times the average,
      ``a = (C - 1) f_avg / (f_max - f_avg)``, ``b = f_avg (f_max - C f_avg) / (f_max - f_avg)``;
    * else stretch so the worst maps to 0: ``a = f_avg / (f_avg - f_min)``,
      ``b = -f_min f_avg / (f_avg - f_min)``.

    Results below 0 (round-off) become 0. Linear scaling is undefined for negative raw
    fitness; like GALib, any negative value makes every scaled value 0, which the roulette
    wheel treats as uniform selection (use sigma truncation for signed fitness).

    Args:
        fitness: Raw fitness of the population, 1-D.
        multiplier: ``C`` > 1, expected copies of the best individual (GALib default 1.2).

    Returns:
        Scaled fitness, non-negative, same shape.
    """
    f = np.asarray(fitness, dtype=np.float64)
    if f.size == 0 or np.any(f < 0.0):
        return np.zeros_like(f)
    fmin, fmax, favg = float(f.min()), float(f.max()), float(np.mean(f))
    c = float(multiplier)
    if favg == fmax:
        a, b = 1.0, 0.0
    elif fmin > (c * favg - fmax) / (c - 1.0):
        delta = fmax - favg
        a = (c - 1.0) * favg / delta
        b = favg * (fmax - c * favg) / delta
    else:
        delta = favg - fmin
        a = favg / delta
        b = -fmin * favg / delta
    return np.maximum(a * f + b, 0.0)


def scale_fitness(
    fitness: np.ndarray, scaling: str, sigma_c: float = 2.0, linear_multiplier: float = 1.2
) -> np.ndarray:
    """Scale raw fitness for roulette selection.

    Args:
        fitness: Raw fitness, 1-D.
        scaling: ``"sigma"`` (eq. 72), ``"linear"`` (GALib) or ``"none"`` (raw fitness,
            negative values count as 0 because a roulette slot cannot be negative).
        sigma_c: ``c`` of sigma truncation.
        linear_multiplier: ``C`` of linear scaling.

    Returns:
        Non-negative selection weights.
    """
    if scaling == "sigma":
        return sigma_truncation(fitness, sigma_c)
    if scaling == "linear":
        return linear_scaling(fitness, linear_multiplier)
    if scaling == "none":
        return np.maximum(np.asarray(fitness, dtype=np.float64), 0.0)
    raise ValueError(f"unknown scaling {scaling!r}")


def roulette_select(weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Roulette-wheel selection: ``n`` indices drawn with probability ``w_i / sum(w)``.

    A zero weight is never drawn; if every weight is zero (all scaled fitness truncated,
    or a uniform population under sigma truncation) selection is uniform.

    Args:
        weights: Non-negative weights (scaled fitness), 1-D.
        n: Number of draws (with replacement).
        rng: The random generator.

    Returns:
        Integer indices, shape ``(n,)``.
    """
    w = np.asarray(weights, dtype=np.float64)
    cum = np.cumsum(w)
    if not (cum.size and cum[-1] > 0.0 and math.isfinite(cum[-1])):
        return rng.integers(0, w.size, size=n)
    # side="right" skips zero-width slots: cum[i] == cum[i-1] can never be the first > u.
    idx = np.searchsorted(cum, rng.random(n) * cum[-1], side="right")
    return np.minimum(idx, w.size - 1)


def one_point_crossover(
    a: np.ndarray, b: np.ndarray, cuts: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """One-point crossover of parent rows ``a`` and ``b`` at per-pair cut points.

    Args:
        a: First parents, ``(m, dim)``.
        b: Second parents, ``(m, dim)``.
        cuts: Cut point of each pair, ``(m,)``; ``dim`` (or 0) means no crossover.

    Returns:
        ``(a[:c] + b[c:], b[:c] + a[c:])`` row by row.
    """
    head = np.arange(a.shape[1])[None, :] < np.asarray(cuts)[:, None]
    return np.where(head, a, b), np.where(head, b, a)


def _sbx_spread(beta: np.ndarray, u: np.ndarray, eta: float) -> np.ndarray:
    """Deb's bounded spread factor ``beta_q`` for the side whose bound gives ``beta``."""
    alpha = 2.0 - beta ** -(eta + 1.0)
    inv = 1.0 / (eta + 1.0)
    # 2 - u * alpha > 0 because u < 1 and alpha < 2, so neither branch is ever NaN.
    return np.where(u <= 1.0 / alpha, (u * alpha) ** inv, (1.0 / (2.0 - u * alpha)) ** inv)


def sbx_crossover(
    a: np.ndarray,
    b: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    eta: float,
    cross: np.ndarray,
    u: np.ndarray,
    swap: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Simulated binary crossover (SBX) of Deb and Agrawal (1995), bounded variant.

    This is the bounded form of Deb's NSGA-II code (and pymoo's ``SBX``). For each gene
    ``i`` of a pair that crosses there (``cross``) and whose parents differ by more than
    ``SBX_EPS``, let ``y1 <= y2`` be the parents' values, ``d = y2 - y1``, ``[l, h]`` the
    gene's bounds, ``p = eta + 1`` and ``u`` the pair's uniform draw for that gene. For each
    side, with ``beta = 1 + 2 (y1 - l) / d`` (lower child) or ``beta = 1 + 2 (h - y2) / d``
    (upper child) and ``alpha = 2 - beta^(-p)``::

        beta_q = (u alpha)^(1/p)              if u <= 1 / alpha
        beta_q = (1 / (2 - u alpha))^(1/p)    otherwise

        c_low  = (y1 + y2) / 2 - beta_q,low  d / 2
        c_high = (y1 + y2) / 2 + beta_q,high d / 2

    ``beta_q`` follows Deb's polynomial spread distribution ``P(beta) = (p / 2) beta^eta``
    for ``beta <= 1`` and ``(p / 2) beta^-(eta + 2)`` above, truncated so that each child
    stays on its side within the bounds. Far from the bounds ``alpha -> 2``, both sides
    share one ``beta_q`` and the children are symmetric about the parents' mean with
    ``|c_high - c_low| = beta_q d``; a large ``eta`` keeps them close to the parents. The
    first child takes ``c_high`` where ``swap`` is true, else ``c_low``; the second the
    other. Genes not crossed are copied (first child from ``a``, second from ``b``), and
    both children are clipped to the bounds against round-off.

    Every random input is drawn by the caller at a fixed shape, so the random stream does
    not depend on which genes cross.

    Args:
        a: First parents, ``(m, dim)``.
        b: Second parents, ``(m, dim)``.
        lower: Lower gene bounds, ``(dim,)``.
        upper: Upper gene bounds, ``(dim,)``.
        eta: Distribution index ``eta_c`` >= 0.
        cross: Boolean ``(m, dim)``: the genes that cross.
        u: Uniform draws in ``[0, 1)``, ``(m, dim)``.
        swap: Boolean ``(m, dim)``: the first child takes the upper value.

    Returns:
        The two children, each ``(m, dim)``, inside the bounds.
    """
    y1, y2 = np.minimum(a, b), np.maximum(a, b)
    cross = np.asarray(cross, dtype=bool) & (y2 - y1 > SBX_EPS)
    d = np.where(cross, y2 - y1, 1.0)  # 1 where unused: no division by zero
    mid = 0.5 * (y1 + y2)
    low = mid - 0.5 * d * _sbx_spread(1.0 + 2.0 * (y1 - lower) / d, u, eta)
    high = mid + 0.5 * d * _sbx_spread(1.0 + 2.0 * (upper - y2) / d, u, eta)
    first = np.where(cross, np.where(swap, high, low), a)
    second = np.where(cross, np.where(swap, low, high), b)
    return np.clip(first, lower, upper), np.clip(second, lower, upper)


def polynomial_mutation(
    x: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    eta: float,
    mask: np.ndarray,
    u: np.ndarray,
) -> np.ndarray:
    """Deb's bounded polynomial mutation (Deb and Goyal 1996; NSGA-II code, pymoo's ``PM``).

    For each gene where ``mask`` is true, with bounds ``[l, h]``, ``w = h - l``,
    ``d1 = (x - l) / w``, ``d2 = (h - x) / w``, ``p = eta + 1`` and the uniform draw ``u``::

        delta_q = (2 u + (1 - 2 u) (1 - d1)^p)^(1/p) - 1               if u <= 0.5
        delta_q = 1 - (2 (1 - u) + 2 (u - 0.5) (1 - d2)^p)^(1/p)       otherwise

        x' = x + delta_q w

    ``delta_q`` runs from ``-d1`` (at ``u = 0``: the lower bound) through 0 (``u = 0.5``)
    to ``d2`` (``u -> 1``: the upper bound), so the mutant never leaves the bounds; a large
    ``eta`` concentrates it near ``x``. The result is clipped against round-off.

    Args:
        x: Genomes, ``(n, dim)``.
        lower: Lower gene bounds, ``(dim,)``.
        upper: Upper gene bounds, ``(dim,)``.
        eta: Distribution index ``eta_m`` >= 0.
        mask: Boolean ``(n, dim)``: the genes that mutate.
        u: Uniform draws in ``[0, 1)``, ``(n, dim)``.

    Returns:
        The mutated genomes, ``(n, dim)``, inside the bounds.
    """
    width = upper - lower
    p = eta + 1.0
    inv = 1.0 / p
    d1, d2 = (x - lower) / width, (upper - x) / width
    # Both branches are evaluated; each base is >= 0 for every u in [0, 1), so no NaN.
    left = (2.0 * u + (1.0 - 2.0 * u) * (1.0 - d1) ** p) ** inv - 1.0
    right = 1.0 - (2.0 * (1.0 - u) + 2.0 * (u - 0.5) * (1.0 - d2) ** p) ** inv
    moved = np.clip(x + np.where(u <= 0.5, left, right) * width, lower, upper)
    return np.where(mask, moved, x)


@register_optimizer
class GeneticAlgorithm(Optimizer):
    """Steady-state GA (GALib ``GASteadyStateGA``); defaults are the thesis's (§6.4.1).

    Args:
        lower: Lower bound of each gene (gene units, e.g. s or rad).
        upper: Upper bound of each gene.
        seed: Seed of the only random generator (the thesis uses 100).
        population: Individuals kept each generation (>= 2).
        generations: Generations after the initial one before :meth:`stop` says so.
        p_replacement: Fraction of the population bred each generation, in (0, 1]; the
            number of children is ``round(p_replacement * population)`` (half up), >= 1.
        p_crossover: Probability that a parent pair crosses over, in [0, 1].
        p_mutation: Mutation probability, in [0, 1] (see ``mutation``).
        crossover: ``"one_point"`` (the thesis's; the cut is uniform in ``1..dim-1``,
            where GALib's ``OnePointCrossover`` draws it in ``0..dim``) or ``"sbx"`` (not
            in the thesis): simulated binary crossover (Deb and Agrawal 1995), bounded as
            in Deb's NSGA-II code; each gene of a crossing pair crosses with probability
            0.5 (:func:`sbx_crossover`).
        eta_c: SBX distribution index, >= 0 (larger: children closer to their parents).
            Recorded, and unused, with one-point crossover.
        mutation: ``"per_gene"``: each gene of each child mutates with probability
            ``p_mutation`` to a value uniform in its bounds. ``"galib"``: GALib's
            ``FlipMutator``, which does the same when ``p_mutation * dim < 1`` but otherwise
            mutates ``ceil(p_mutation * dim)`` positions drawn with replacement (for 9
            genes and 0.3: 3 draws, so every child changes and each gene mutates with
            probability ``1 - (8/9)^3 ≈ 0.30``). ``"polynomial"`` (not in the thesis):
            each gene mutates with probability ``p_mutation`` by Deb's bounded polynomial
            mutation (:func:`polynomial_mutation`); ``p_mutation = 1 / dim`` is Deb's usual
            rate.
        eta_m: Polynomial-mutation distribution index, >= 0 (larger: smaller steps).
            Recorded, and unused, with the other mutations.
        dedupe: Not in the thesis. When true, a child that after mutation is an exact copy
            of a population member or of an earlier child of its batch gets one gene,
            chosen uniformly, redrawn uniformly in its bounds, so no evaluation is spent on
            a copy. The thesis's GA (false, the default) evaluates copies again
            (about 1 % of its budget).
        scaling: ``"sigma"`` (eq. 72), ``"linear"`` or ``"none"``; see :func:`scale_fitness`.
        sigma_c: ``c`` of sigma truncation, >= 0 (thesis and GALib: 2).
        linear_multiplier: ``C`` of linear scaling, > 1 (GALib: 1.2).
        initial_population: Optional ``(k, dim)`` genomes, ``1 <= k <= population``, inside
            the bounds, that seed generation 0; the remaining rows are drawn uniformly.

    Raises:
        MartaInputError: An option outside its range.
    """

    name = "ga"
    initial_generation = True
    # Checkpoints written before the real-valued operators existed ran the thesis's.
    added_options = {"crossover": "one_point", "eta_c": 15.0, "eta_m": 20.0, "dedupe": False}

    def __init__(
        self,
        lower: Sequence[float] | np.ndarray,
        upper: Sequence[float] | np.ndarray,
        seed: int,
        *,
        population: int = 100,
        generations: int = 80,
        p_replacement: float = 0.8,
        p_crossover: float = 0.9,
        p_mutation: float = 0.3,
        crossover: str = "one_point",
        eta_c: float = 15.0,
        mutation: str = "per_gene",
        eta_m: float = 20.0,
        dedupe: bool = False,
        scaling: str = "sigma",
        sigma_c: float = 2.0,
        linear_multiplier: float = 1.2,
        initial_population: np.ndarray | Sequence[Sequence[float]] | None = None,
    ) -> None:
        super().__init__(lower, upper, seed)
        self._pop_size = check_int("population", population, 2)
        self._generations = check_int("generations", generations, 1)
        self._p_replacement = check_float("p_replacement", p_replacement, 0.0, 1.0, low_open=True)
        self._p_crossover = check_float("p_crossover", p_crossover, 0.0, 1.0)
        self._p_mutation = check_float("p_mutation", p_mutation, 0.0, 1.0)
        self._crossover = check_choice("crossover", crossover, CROSSOVERS)
        self._eta_c = check_float("eta_c", eta_c, 0.0, math.inf, high_open=True)
        self._mutation = check_choice("mutation", mutation, MUTATIONS)
        self._eta_m = check_float("eta_m", eta_m, 0.0, math.inf, high_open=True)
        if not isinstance(dedupe, bool | np.bool_):
            raise MartaInputError(f"dedupe must be true or false; got {dedupe!r}")
        self._dedupe = bool(dedupe)
        self._scaling = check_choice("scaling", scaling, SCALINGS)
        self._sigma_c = check_float("sigma_c", sigma_c, 0.0, math.inf, high_open=True)
        self._linear_multiplier = check_float(
            "linear_multiplier", linear_multiplier, 1.0, math.inf, low_open=True, high_open=True
        )
        # Half up, not Python's banker's rounding, so 0.5 * 5 gives 3 children, not 2.
        self._n_children = int(math.floor(self._p_replacement * self._pop_size + 0.5))
        if self._n_children < 1:
            raise MartaInputError(
                f"p_replacement * population must be >= 0.5 to breed a child; got "
                f"{self._p_replacement} * {self._pop_size}"
            )
        self._initial = self._check_initial(initial_population)
        self._population: np.ndarray | None = None
        self._fitness: np.ndarray | None = None

    def _check_initial(self, initial: Any) -> np.ndarray | None:
        if initial is None:
            return None
        arr = np.array(initial, dtype=np.float64, copy=True)
        if arr.ndim == 1:
            arr = arr[None, :]
        if arr.ndim != 2 or arr.shape[1] != self.dim or not 1 <= arr.shape[0] <= self._pop_size:
            raise MartaInputError(
                f"initial_population must have 1..{self._pop_size} rows of {self.dim} genes; "
                f"got shape {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise MartaInputError("initial_population must contain finite numbers")
        outside = np.flatnonzero(np.any((arr < self.lower) | (arr > self.upper), axis=0))
        if outside.size:
            i = int(outside[0])
            raise MartaInputError(
                f"initial_population gene {i} must lie in [{self.lower[i]}, {self.upper[i]}]"
            )
        arr.flags.writeable = False
        return arr

    # --- properties ----------------------------------------------------------------------

    @property
    def options(self) -> dict[str, Any]:
        """Resolved options, JSON-safe."""
        return {
            "population": self._pop_size,
            "generations": self._generations,
            "p_replacement": self._p_replacement,
            "p_crossover": self._p_crossover,
            "p_mutation": self._p_mutation,
            "crossover": self._crossover,
            "eta_c": self._eta_c,
            "mutation": self._mutation,
            "eta_m": self._eta_m,
            "dedupe": self._dedupe,
            "scaling": self._scaling,
            "sigma_c": self._sigma_c,
            "linear_multiplier": self._linear_multiplier,
            "initial_population": None if self._initial is None else self._initial.tolist(),
        }

    @property
    def planned_evaluations(self) -> int:
        """Initial population + generations x children (thesis §6.4.1: 100 + 80 x 80)."""
        return self._pop_size + self._generations * self._n_children

    @property
    def n_children(self) -> int:
        """Children bred (and evaluated) per generation after the first."""
        return self._n_children

    @property
    def population(self) -> np.ndarray | None:
        """Current population, best first, ``(population, dim)``; None before generation 0."""
        return None if self._population is None else self._population.copy()

    @property
    def population_fitness(self) -> np.ndarray | None:
        """Raw fitness of :attr:`population`, in the same (descending) order."""
        return None if self._fitness is None else self._fitness.copy()

    def stop(self) -> dict[str, object]:
        """``{"generations": G}`` once ``G`` generations followed the initial population."""
        if self._population is not None and self._generation >= self._generations:
            return {"generations": self._generation}
        return {}

    # --- the algorithm -------------------------------------------------------------------

    def _propose(self) -> np.ndarray:
        if self._population is None:
            return self._initial_batch()
        return self._breed()

    def _initial_batch(self) -> np.ndarray:
        n_given = 0 if self._initial is None else self._initial.shape[0]
        fill = self._rng.uniform(self.lower, self.upper, size=(self._pop_size - n_given, self.dim))
        return fill if self._initial is None else np.vstack([self._initial, fill])

    def _breed(self) -> np.ndarray:
        assert self._population is not None and self._fitness is not None
        rng, dim, n = self._rng, self.dim, self._n_children
        n_pairs = (n + 1) // 2
        weights = scale_fitness(
            self._fitness, self._scaling, self._sigma_c, self._linear_multiplier
        )
        parents = roulette_select(weights, 2 * n_pairs, rng).reshape(n_pairs, 2)
        mom, dad = self._population[parents[:, 0]], self._population[parents[:, 1]]
        crosses = rng.random(n_pairs) < self._p_crossover
        if self._crossover == "sbx":
            # Fixed-shape draws, so the random stream does not depend on the coin flips.
            genes = rng.random((n_pairs, dim)) < SBX_GENE_PROBABILITY
            u = rng.random((n_pairs, dim))
            swap = rng.random((n_pairs, dim)) < 0.5
            first, second = sbx_crossover(
                mom, dad, self.lower, self.upper, self._eta_c, genes & crosses[:, None], u, swap
            )
        else:
            # Drawn even when unused so the random stream does not depend on the coin
            # flips; a 1-gene genome has no cut point and is only copied.
            cuts = rng.integers(1, dim, size=n_pairs) if dim > 1 else np.full(n_pairs, dim)
            cuts = np.where(crosses & (dim > 1), cuts, dim)
            first, second = one_point_crossover(mom, dad, cuts)
        children = np.stack([first, second], axis=1).reshape(2 * n_pairs, dim)[:n]
        children = self._mutate(children)
        return self._change_copies(children) if self._dedupe else children

    def _mutate(self, children: np.ndarray) -> np.ndarray:
        rng, dim, n = self._rng, self.dim, children.shape[0]
        n_mut = self._p_mutation * dim
        if self._mutation == "galib" and n_mut >= 1.0:
            k = math.ceil(n_mut)
            cols = rng.integers(0, dim, size=(n, k))
            values = rng.uniform(self.lower[cols], self.upper[cols])
            out = children.copy()
            for j in range(k):  # in draw order, so a repeated position keeps the last value
                out[np.arange(n), cols[:, j]] = values[:, j]
            return out
        mask = rng.random((n, dim)) < self._p_mutation
        if self._mutation == "polynomial":
            u = rng.random((n, dim))
            return polynomial_mutation(children, self.lower, self.upper, self._eta_m, mask, u)
        values = rng.uniform(self.lower, self.upper, size=(n, dim))
        return np.where(mask, values, children)

    def _change_copies(self, children: np.ndarray) -> np.ndarray:
        """``dedupe``: redraw one gene of each child that copies a member or an earlier child.

        The gene and its new value are drawn for every child, copy or not, so the random
        stream does not depend on how many copies there are. A redrawn gene equal to the
        old value (probability 0 for a continuous uniform draw) is not retried.
        """
        assert self._population is not None
        rng, n = self._rng, children.shape[0]
        cols = rng.integers(0, self.dim, size=(n,))
        values = rng.uniform(self.lower[cols], self.upper[cols])
        seen = {row.tobytes() for row in self._population}
        out = children.copy()
        for i in range(n):
            if out[i].tobytes() in seen:
                out[i, cols[i]] = values[i]
            seen.add(out[i].tobytes())
        return out

    def _accept(self, genomes: np.ndarray, fitness: np.ndarray) -> None:
        if self._population is None:
            union_g, union_f = genomes, fitness
        else:
            assert self._fitness is not None
            # Children first: a stable sort then keeps a child over an equally fit parent,
            # so the population can drift across plateaus (e.g. FF1 = 0 while every gait
            # falls) instead of freezing on its oldest members.
            union_g = np.vstack([genomes, self._population])
            union_f = np.concatenate([fitness, self._fitness])
            self._generation += 1
        keep = np.argsort(-union_f, kind="stable")[: self._pop_size]
        self._population = union_g[keep].copy()
        self._fitness = union_f[keep].copy()

    # --- state ---------------------------------------------------------------------------

    def _extra_state(self) -> dict[str, Any]:
        return {
            "population": None if self._population is None else self._population.tolist(),
            "fitness": None if self._fitness is None else self._fitness.tolist(),
        }

    def _load(self, state: Mapping[str, Any]) -> None:
        self._load_common(state)
        if state["population"] is None:
            self._population = self._fitness = None
            return
        pop = matrix_from_json(state["population"], "population", self.dim)
        fit = np.asarray(state["fitness"], dtype=np.float64)
        if pop.shape[0] != self._pop_size or fit.shape != (self._pop_size,):
            raise StateMismatchError(
                f"state population must have {self._pop_size} rows and as many fitness values"
            )
        self._population, self._fitness = pop, fit
