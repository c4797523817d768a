"""MAP-Elites (Mouret & Clune 2015) over gait descriptors, behind the ask/tell protocol.

Why a quality-diversity optimizer here: from a uniformly random population every TFS gait
falls, the first survivors stand still, and a GA or CMA-ES then converges on standing (the
stand-still trap of `docs/RESULTS.md` §7): gaits that step forward sit on a narrow island
of the genome space (a short period and a small negative hip-pitch amplitude, with a knee
phase tied to the period). MAP-Elites keeps the best genome of every cell of a grid over
descriptors instead of one population, so the cells of short-period, small-amplitude gaits
keep their own elites, and improve, while the stand-still cells win elsewhere.

Descriptors are genes, so the protocol is unchanged (``tell`` needs fitness only):

* the gait period ``T`` [s] (step frequency = 1 / T), and
* the hip-pitch amplitude ``A_plvP`` [rad] (its sign and size set the step length),

binned uniformly over their bounds into ``bins x bins`` cells (genes 0 and 2 of Table 6 by
default; ``descriptor_genes`` chooses others).

One generation: ``population`` children, each from a uniformly drawn elite by the
Iso+LineDD operator (Vassiliades & Mouret 2018), in bound-normalised coordinates
``u = (x - lower) / (upper - lower)``::

    child = u_i + iso_sigma * N(0, I) + line_sigma * N(0, 1) * (u_j - u_i)

with ``u_i``, ``u_j`` two elites drawn with replacement, clipped to [0, 1]. A child
replaces the elite of its cell when it is strictly fitter (or the cell is empty). The
initial batch is uniform in the bounds.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from marta.errors import MartaInputError
from marta.optim.base import (
    Optimizer,
    StateMismatchError,
    check_float,
    check_int,
    matrix_from_json,
    register_optimizer,
)


@register_optimizer
class MapElites(Optimizer):
    """MAP-Elites over a grid of gene descriptors (see the module docstring).

    Args:
        lower: Lower bound of each gene (gene units).
        upper: Upper bound of each gene.
        seed: Seed of the only random generator.
        population: Genomes per generation (the initial batch and each later one), >= 2.
        generations: Generations after the initial batch before :meth:`stop` says so.
        bins: Cells per descriptor axis, >= 1 (``bins ** 2`` cells in all).
        iso_sigma: Isotropic mutation step, in bound-normalised units, in [0, 1].
        line_sigma: Step along the line between two elites, in [0, 10].
        descriptor_genes: Indices of the two genes binned into the grid.

    Raises:
        MartaInputError: An option outside its range.
    """

    name = "map-elites"
    initial_generation = True

    def __init__(
        self,
        lower: Sequence[float] | np.ndarray,
        upper: Sequence[float] | np.ndarray,
        seed: int,
        *,
        population: int = 40,
        generations: int = 30,
        bins: int = 12,
        iso_sigma: float = 0.05,
        line_sigma: float = 0.2,
        descriptor_genes: Sequence[int] = (0, 2),
    ) -> None:
        super().__init__(lower, upper, seed)
        self._batch = check_int("population", population, 2)
        self._generations = check_int("generations", generations, 1)
        self._bins = check_int("bins", bins, 1)
        self._iso = check_float("iso_sigma", iso_sigma, 0.0, 1.0)
        self._line = check_float("line_sigma", line_sigma, 0.0, 10.0)
        genes = [int(g) for g in descriptor_genes]
        if len(genes) != 2 or len(set(genes)) != 2 or not all(0 <= g < self.dim for g in genes):
            raise MartaInputError(
                f"descriptor_genes must be two different gene indices in [0, {self.dim - 1}]; "
                f"got {list(descriptor_genes)!r}"
            )
        self._genes = genes
        n = self._bins**2
        self._elite = np.full((n, self.dim), np.nan)
        self._elite_fit = np.full(n, -np.inf)
        self._started = False

    # --- properties ----------------------------------------------------------------------

    @property
    def options(self) -> dict[str, Any]:
        """Resolved options, JSON-safe."""
        return {
            "population": self._batch,
            "generations": self._generations,
            "bins": self._bins,
            "iso_sigma": self._iso,
            "line_sigma": self._line,
            "descriptor_genes": list(self._genes),
        }

    @property
    def planned_evaluations(self) -> int:
        """The initial batch plus ``generations`` batches."""
        return self._batch * (self._generations + 1)

    @property
    def population(self) -> np.ndarray | None:
        """The archive's elites, fittest first, ``(filled cells, dim)``; None before any."""
        filled = self._filled()
        if filled.size == 0:
            return None
        order = filled[np.argsort(-self._elite_fit[filled], kind="stable")]
        return self._elite[order].copy()

    @property
    def population_fitness(self) -> np.ndarray | None:
        """Fitness of :attr:`population`, in the same (descending) order."""
        filled = self._filled()
        if filled.size == 0:
            return None
        return np.sort(self._elite_fit[filled])[::-1].copy()

    @property
    def coverage(self) -> float:
        """Fraction of the grid's cells holding an elite."""
        return float(self._filled().size) / float(self._elite_fit.size)

    def stop(self) -> dict[str, object]:
        """``{"generations": G}`` once ``G`` generations followed the initial batch."""
        if self._started and self._generation >= self._generations:
            return {"generations": self._generation}
        return {}

    # --- the algorithm -------------------------------------------------------------------

    def _filled(self) -> np.ndarray:
        return np.flatnonzero(np.isfinite(self._elite_fit))

    def cell_of(self, genomes: np.ndarray) -> np.ndarray:
        """The grid cell of each genome (row-major over the two descriptor genes)."""
        g = np.atleast_2d(np.asarray(genomes, dtype=np.float64))
        idx = []
        for k in self._genes:
            u = (g[:, k] - self.lower[k]) / (self.upper[k] - self.lower[k])
            idx.append(np.clip(np.floor(u * self._bins).astype(np.int64), 0, self._bins - 1))
        return idx[0] * self._bins + idx[1]

    def _propose(self) -> np.ndarray:
        if not self._started:
            return self._rng.uniform(self.lower, self.upper, size=(self._batch, self.dim))
        filled = self._filled()
        span = self.upper - self.lower
        u = (self._elite[filled] - self.lower) / span
        i = self._rng.integers(0, filled.size, size=self._batch)
        j = self._rng.integers(0, filled.size, size=self._batch)
        iso = self._rng.standard_normal((self._batch, self.dim))
        line = self._rng.standard_normal((self._batch, 1))
        child = u[i] + self._iso * iso + self._line * line * (u[j] - u[i])
        return self.lower + np.clip(child, 0.0, 1.0) * span

    def _accept(self, genomes: np.ndarray, fitness: np.ndarray) -> None:
        # In batch order: a later child of the same cell must beat the earlier one too.
        for cell, g, f in zip(self.cell_of(genomes), genomes, fitness, strict=True):
            if f > self._elite_fit[cell]:
                self._elite_fit[cell] = f
                self._elite[cell] = g
        if self._started:
            self._generation += 1
        self._started = True

    # --- state ---------------------------------------------------------------------------

    def _extra_state(self) -> dict[str, Any]:
        filled = self._filled()
        return {
            "started": self._started,
            "cells": filled.tolist(),
            "elites": self._elite[filled].tolist(),
            "elite_fitness": self._elite_fit[filled].tolist(),
        }

    def _load(self, state: Mapping[str, Any]) -> None:
        self._load_common(state)
        cells = [int(c) for c in state["cells"]]
        fit = np.asarray(state["elite_fitness"], dtype=np.float64)
        if any(not 0 <= c < self._elite_fit.size for c in cells) or fit.shape != (len(cells),):
            raise StateMismatchError("state cells do not fit this grid")
        self._elite[:] = np.nan
        self._elite_fit[:] = -np.inf
        if cells:
            self._elite[cells] = matrix_from_json(state["elites"], "elites", self.dim)
            self._elite_fit[cells] = fit
        self._started = bool(state["started"])
