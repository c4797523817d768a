"""Tests of marta.optim.qd: MAP-Elites's grid, its archive and its operator."""

from __future__ import annotations

import numpy as np
import pytest

from marta.control.tfs import LOWER, UPPER
from marta.errors import MartaInputError
from marta.optim import MapElites, make_optimizer


def me(**options: object) -> MapElites:
    opt = make_optimizer("map-elites", LOWER, UPPER, 3, **options)
    assert isinstance(opt, MapElites)
    return opt


def test_cells_bin_the_period_and_the_hip_pitch_amplitude():
    opt = me(bins=4)
    g = np.tile((LOWER + UPPER) / 2, (4, 1))
    g[:, 0] = [0.1, 0.6, 1.5, 2.0]  # T over [0.1, 2.0]: bins 0, 1, 2, 3
    g[:, 2] = [-0.7, -0.1, 0.1, 0.7]  # A_plvP over [-0.7, 0.7]: bins 0, 1, 2, 3
    assert opt.cell_of(g).tolist() == [0, 5, 10, 15]


def test_an_elite_is_replaced_only_by_a_strictly_fitter_genome_of_its_cell():
    opt = me(population=4, bins=2)
    g = opt.ask()
    cells = opt.cell_of(g)
    opt.tell(g, np.arange(4.0))
    # Per cell, the fittest of the batch (a later, fitter one replaces an earlier one).
    for c in set(cells.tolist()):
        members = np.flatnonzero(cells == c)
        assert opt.population_fitness is not None
        assert float(members.max()) in opt.population_fitness.tolist()
    before = opt.population_fitness.copy()
    g2 = opt.ask()
    opt.tell(g2, np.full(4, -1.0))  # worse everywhere it lands on an elite
    assert set(before.tolist()) <= set(opt.population_fitness.tolist())
    assert 0 < opt.coverage <= 1


def test_children_come_from_elites_and_stay_in_bounds():
    opt = me(population=50, iso_sigma=0.0, line_sigma=0.0)
    g = opt.ask()
    opt.tell(g, -np.sum(g**2, axis=1))
    elites = {tuple(e) for e in opt.population}
    kids = opt.ask()
    # With no mutation step every child is a copy of an elite.
    assert all(tuple(k) in elites for k in kids)
    opt2 = me(population=50, iso_sigma=1.0, line_sigma=5.0)
    g = opt2.ask()
    opt2.tell(g, np.zeros(50))
    kids = opt2.ask()
    assert np.all(kids >= LOWER) and np.all(kids <= UPPER)


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("bins", 0, "bins must be an integer >= 1"),
        ("iso_sigma", 2.0, "iso_sigma must be a number in"),
        ("descriptor_genes", (0, 0), "two different gene indices"),
        ("descriptor_genes", (0, 9), "two different gene indices"),
    ],
)
def test_bad_options_are_named(option, value, message):
    with pytest.raises(MartaInputError, match=message):
        me(**{option: value})
