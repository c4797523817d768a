"""Tests of marta.optim: the ask/tell protocol, the steady-state GA and the CMA-ES adapter."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from marta.errors import MartaInputError
from marta.optim import (
    CMAES,
    OPTIMIZERS,
    GeneticAlgorithm,
    OptimizerResult,
    StateMismatchError,
    make_optimizer,
    optimizer_from_state,
    run_optimizer,
)
from marta.optim.ga import (
    linear_scaling,
    one_point_crossover,
    roulette_select,
    scale_fitness,
    sigma_truncation,
)

DIM = 9
LOWER = np.full(DIM, -5.12)
UPPER = np.full(DIM, 5.12)
# Table 6 of the thesis: the real genome's bounds (mixed units and ranges).
TABLE6_LOWER = [0.1, -0.7, -0.7, -0.7, -0.7, -1.0, -1.0, -1.0, -1.0]
TABLE6_UPPER = [2.0, 0.7, 0.7, 0.7, 0.7, 1.0, 1.0, 0.026, 1.0]


def sphere(g: np.ndarray) -> np.ndarray:
    return -np.sum(g**2, axis=1)


def rastrigin(g: np.ndarray) -> np.ndarray:
    return -(10.0 * g.shape[1] + np.sum(g**2 - 10.0 * np.cos(2.0 * np.pi * g), axis=1))


def small(name: str, seed: int = 7, **options: object):
    """A cheap optimizer for protocol tests."""
    defaults: dict[str, object] = {"population": 12, "generations": 50}
    return make_optimizer(name, LOWER, UPPER, seed, **(defaults | options))


def drive(opt, objective=rastrigin, generations: int = 1) -> list[np.ndarray]:
    """Run ``generations`` ask/tell rounds; return every batch asked."""
    asks = []
    for _ in range(generations):
        g = opt.ask()
        asks.append(g)
        opt.tell(g, objective(g))
    return asks


# --- registry and factory ----------------------------------------------------------------


def test_registry_names_the_two_optimizers():
    assert OPTIMIZERS == {"ga": GeneticAlgorithm, "cma": CMAES}


@pytest.mark.parametrize(
    ("name", "option", "value"),
    [
        ("ga", "population", 1),
        ("ga", "population", 2.5),
        ("ga", "generations", 0),
        ("ga", "p_replacement", 0.0),
        ("ga", "p_replacement", 1.1),
        ("ga", "p_crossover", 1.5),
        ("ga", "p_crossover", -0.1),
        ("ga", "p_mutation", 2.0),
        ("ga", "p_mutation", float("nan")),
        ("ga", "scaling", "rank"),
        ("ga", "mutation", "gaussian"),
        ("ga", "sigma_c", -1.0),
        ("ga", "linear_multiplier", 1.0),
        ("ga", "initial_population", np.zeros((3, 4))),
        ("ga", "initial_population", np.full((2, DIM), 6.0)),
        ("ga", "bogus", 1),
        ("cma", "population", 1),
        ("cma", "generations", 0),
        ("cma", "sigma0", 0.0),
        ("cma", "sigma0", 2.0),
        ("cma", "x0", "corner"),
        ("cma", "early_stop", "yes"),
        ("cma", "p_crossover", 0.5),
    ],
)
def test_bad_option_raises_input_error_naming_it(name, option, value):
    with pytest.raises(MartaInputError, match=option) as info:
        make_optimizer(name, LOWER, UPPER, 1, **{option: value})
    assert "\n" not in str(info.value)


def test_p_replacement_too_small_for_any_child():
    with pytest.raises(MartaInputError, match="p_replacement"):
        make_optimizer("ga", LOWER, UPPER, 1, population=2, p_replacement=0.2)


def test_unknown_optimizer_name():
    with pytest.raises(MartaInputError, match="optimizer must be one of ga, cma"):
        make_optimizer("pso", LOWER, UPPER, 1)


@pytest.mark.parametrize("name", OPTIMIZERS)
@pytest.mark.parametrize(
    ("lower", "upper", "seed", "field"),
    [
        ([0.0, 1.0], [1.0, 1.0], 1, "bounds"),
        ([0.0, 0.0], [1.0], 1, "bounds"),
        ([0.0, math.inf], [1.0, 2.0], 1, "bounds"),
        ([0.0, 0.0], [1.0, 1.0], -1, "seed"),
        ([0.0, 0.0], [1.0, 1.0], 1.5, "seed"),
    ],
)
def test_bad_bounds_or_seed(name, lower, upper, seed, field):
    with pytest.raises(MartaInputError, match=field):
        make_optimizer(name, lower, upper, seed)


def test_none_options_mean_defaults():
    opt = make_optimizer("ga", LOWER, UPPER, 1, population=None, generations=None)
    assert opt.options["population"] == 100 and opt.options["generations"] == 80


def test_ga_defaults_are_the_thesis_values():
    opt = GeneticAlgorithm(TABLE6_LOWER, TABLE6_UPPER, 100)
    o = opt.options
    assert (o["population"], o["generations"]) == (100, 80)
    assert (o["p_replacement"], o["p_crossover"], o["p_mutation"]) == (0.8, 0.9, 0.3)
    assert (o["scaling"], o["sigma_c"]) == ("sigma", 2.0)
    assert opt.n_children == 80


# --- the protocol, for every optimizer ----------------------------------------------------


@pytest.mark.parametrize("name", OPTIMIZERS)
@pytest.mark.parametrize(
    ("objective", "ratio"), [(sphere, 0.15), (rastrigin, 0.35)], ids=["sphere", "rastrigin"]
)
def test_improves_well_beyond_the_initial_random_best(name, objective, ratio):
    options = {"population": 50} if name == "ga" else {}
    opt = make_optimizer(name, LOWER, UPPER, 100, generations=1000, **options)
    initial_best = float(objective(opt.ask()).max())
    result = run_optimizer(opt, objective, max_evaluations=2000)
    assert 1900 <= result.evaluations <= 2000
    # Costs are -fitness > 0: the final cost must be a small fraction of the initial one.
    assert -result.best_fitness < ratio * -initial_best


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_asks_are_float64_inside_bounds_with_the_right_sizes(name):
    opt = make_optimizer(name, TABLE6_LOWER, TABLE6_UPPER, 3, population=20)
    sizes = []
    for g in drive(opt, objective=lambda g: np.sin(7 * g).sum(axis=1), generations=6):
        assert g.dtype == np.float64 and g.shape[1] == 9
        assert np.all(g >= opt.lower) and np.all(g <= opt.upper)
        sizes.append(len(g))
    assert sizes == ([20] + [16] * 5 if name == "ga" else [20] * 6)


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_same_seed_same_asks_different_seed_different(name):
    a = drive(small(name, seed=5), generations=4)
    b = drive(small(name, seed=5), generations=4)
    c = drive(small(name, seed=6), generations=4)
    assert all(x.tobytes() == y.tobytes() for x, y in zip(a, b, strict=True))
    assert all(not np.array_equal(x, z) for x, z in zip(a, c, strict=True))


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_global_numpy_random_state_is_untouched(name):
    before = np.random.get_state()
    drive(small(name), generations=3)
    after = np.random.get_state()
    assert before[0] == after[0] and np.array_equal(before[1], after[1])
    assert before[2:] == after[2:]


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_ask_is_idempotent_until_tell(name):
    opt = small(name)
    first = opt.ask()
    first[0, 0] = 99.0  # a caller scribbling on its copy must not change the batch
    second = opt.ask()
    assert second[0, 0] != 99.0 and second.tobytes() == opt.ask().tobytes()
    opt.tell(second, rastrigin(second))
    assert not np.array_equal(opt.ask(), second)


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_tell_rejects_misuse(name):
    opt = small(name)
    with pytest.raises(RuntimeError, match="without an outstanding ask"):
        opt.tell(np.zeros((12, DIM)), np.zeros(12))
    g = opt.ask()
    with pytest.raises(ValueError, match="differ"):
        opt.tell(g[::-1], rastrigin(g))
    with pytest.raises(ValueError, match="shape"):
        opt.tell(g, rastrigin(g)[:-1])
    bad = rastrigin(g)
    bad[3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        opt.tell(g, bad)
    opt.tell(g.tolist(), rastrigin(g).tolist())  # plain lists are fine
    assert opt.result.evaluations == 12


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_result_tracks_the_best_and_the_counters(name):
    opt = small(name)
    assert opt.result.evaluations == 0 and opt.result.best_fitness == -math.inf
    best, evaluations = -math.inf, 0
    for _ in range(5):
        g = opt.ask()
        f = rastrigin(g)
        opt.tell(g, f)
        evaluations += len(g)
        if f.max() > best:
            best, best_g = float(f.max()), g[int(np.argmax(f))]
        r = opt.result
        assert isinstance(r, OptimizerResult)
        assert r.evaluations == evaluations and r.best_fitness == best
        assert np.array_equal(r.best_genome, best_g)
    assert opt.result.generation == (4 if name == "ga" else 5)


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_stop_after_the_generation_budget(name):
    opt = small(name, generations=3)
    rounds = 0
    while not opt.stop():
        drive(opt)
        rounds += 1
    # The GA's initial population is generation 0, so it runs one round more.
    assert rounds == (4 if name == "ga" else 3)
    assert opt.stop() == {"generations": 3}
    json.dumps(opt.stop())


# --- checkpoints --------------------------------------------------------------------------


@pytest.mark.parametrize("name", OPTIMIZERS)
@pytest.mark.parametrize("k", [0, 1, 4])
@pytest.mark.parametrize("mid_ask", [False, True], ids=["after-tell", "between-ask-and-tell"])
def test_state_dict_through_json_continues_bit_identically(name, k, mid_ask):
    reference = small(name, seed=11)
    expected = drive(reference, generations=k + 6)

    first = small(name, seed=11)
    drive(first, generations=k)
    if mid_ask:
        first.ask()
    text = json.dumps(first.state_dict(), allow_nan=False)  # strict JSON: no NaN/Infinity
    resumed = small(name, seed=11)
    resumed.load_state_dict(json.loads(text))

    assert resumed.result.evaluations == first.result.evaluations
    assert resumed.result.best_fitness == first.result.best_fitness
    later = drive(resumed, generations=6)
    for want, got in zip(expected[k:], later, strict=True):
        assert want.tobytes() == got.tobytes()
    assert resumed.result.best_fitness == reference.result.best_fitness
    assert resumed.result.best_genome.tobytes() == reference.result.best_genome.tobytes()
    assert resumed.state_dict() == reference.state_dict()


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_optimizer_from_state_allows_more_generations_only(name):
    opt = small(name, generations=2)
    while not opt.stop():
        drive(opt)
    state = json.loads(json.dumps(opt.state_dict()))
    resumed = optimizer_from_state(state, generations=5)
    assert not resumed.stop() and resumed.options["generations"] == 5
    drive(resumed)
    with pytest.raises(MartaInputError, match="population"):
        optimizer_from_state(state, population=30)


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_load_state_rejects_a_foreign_state(name):
    opt = small(name, seed=1)
    drive(opt, generations=2)
    state = opt.state_dict()
    other = "cma" if name == "ga" else "ga"
    with pytest.raises(StateMismatchError, match="state is for"):
        small(other, seed=1).load_state_dict(state)
    with pytest.raises(StateMismatchError, match="seed"):
        small(name, seed=2).load_state_dict(state)
    with pytest.raises(StateMismatchError, match="population"):
        small(name, seed=1, population=14).load_state_dict(state)
    with pytest.raises(StateMismatchError, match="bounds"):
        make_optimizer(name, LOWER * 2, UPPER, 1, population=12).load_state_dict(state)


def test_cma_replay_that_does_not_reproduce_raises():
    opt = small("cma")
    drive(opt, generations=3)
    state = json.loads(json.dumps(opt.state_dict()))
    state["history"][0]["fitness"][0] += 1000.0  # changes generation 1's sample
    with pytest.raises(StateMismatchError, match="bit for bit"):
        small("cma").load_state_dict(state)


# --- GA mechanics -------------------------------------------------------------------------


def test_roulette_frequencies_are_proportional_to_the_weights():
    weights = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 10.0])
    n = 60_000
    idx = roulette_select(weights, n, np.random.default_rng(2024))
    counts = np.bincount(idx, minlength=weights.size)
    assert counts[0] == 0  # a zero slot is never drawn
    expected = n * weights[1:] / weights.sum()
    assert stats.chisquare(counts[1:], expected).pvalue > 1e-3


def test_roulette_with_all_zero_weights_is_uniform():
    idx = roulette_select(np.zeros(8), 40_000, np.random.default_rng(5))
    counts = np.bincount(idx, minlength=8)
    assert stats.chisquare(counts).pvalue > 1e-3


def test_ga_selection_follows_scaled_fitness():
    # All parents are distinct and the children are unmutated copies, so every child
    # names its parent: its frequency must follow the sigma-truncated fitness.
    pop = np.linspace(-1.0, 1.0, 10)[:, None] * np.ones((1, 2))
    ga = GeneticAlgorithm(
        [-1.0, -1.0],
        [1.0, 1.0],
        9,
        population=10,
        p_replacement=1.0,
        p_crossover=0.0,
        p_mutation=0.0,
        initial_population=pop,
    )
    fitness = np.arange(10.0)
    ga.tell(ga.ask(), fitness)
    parents = ga.population
    weights = sigma_truncation(ga.population_fitness)
    counts = np.zeros(10)
    for _ in range(600):
        children = ga.ask()
        hits = (children[:, None, :] == parents[None, :, :]).all(axis=2)
        assert np.all(hits.sum(axis=1) == 1)
        counts += hits.sum(axis=0)
        ga.tell(children, np.full(len(children), -1e9))  # too weak to survive
    expected = counts.sum() * weights / weights.sum()
    keep = expected > 0
    assert np.all(counts[~keep] == 0)
    assert stats.chisquare(counts[keep], expected[keep]).pvalue > 1e-3


def test_sigma_truncation_is_eq_72():
    f = np.array([-6.0, 0.0, 2.0, 4.0])
    dev = math.sqrt((36 + 0 + 4 + 16) / 3)  # sample std (n - 1), mean 0
    np.testing.assert_allclose(sigma_truncation(f, c=1.0), [0.0, dev, 2 + dev, 4 + dev])
    np.testing.assert_allclose(sigma_truncation(f), np.maximum(f + 2 * dev, 0.0))
    np.testing.assert_allclose(sigma_truncation(f, c=0.0), [0.0, 0.0, 2.0, 4.0])
    assert np.all(sigma_truncation(np.full(5, -3.0)) == 0.0)  # uniform -> uniform selection
    assert np.all(sigma_truncation(np.array([7.0])) == 0.0)


def test_linear_scaling_is_galibs_prescale():
    f = np.array([4.0, 5.0, 6.0, 9.0])  # f_min above the threshold: max -> C * avg
    s = linear_scaling(f, 1.2)
    assert s.mean() == pytest.approx(f.mean()) and s.max() == pytest.approx(1.2 * f.mean())
    f = np.array([0.5, 10.0, 10.0, 10.0])  # would go negative: stretch so min -> 0
    s = linear_scaling(f, 2.0)
    assert s.mean() == pytest.approx(f.mean()) and s.min() == pytest.approx(0.0)
    np.testing.assert_array_equal(linear_scaling(np.full(3, 2.0)), np.full(3, 2.0))
    np.testing.assert_array_equal(linear_scaling(np.array([-1.0, 2.0])), [0.0, 0.0])
    np.testing.assert_array_equal(scale_fitness(np.array([-1.0, 2.0]), "none"), [0.0, 2.0])


def test_one_point_crossover_function():
    a = np.arange(5.0)[None, :].repeat(2, axis=0)
    b = -a
    c1, c2 = one_point_crossover(a, b, np.array([2, 5]))
    np.testing.assert_array_equal(c1, [[0, 1, -2, -3, -4], [0, 1, 2, 3, 4]])
    np.testing.assert_array_equal(c2, [[0, -1, 2, 3, 4], [0, -1, -2, -3, -4]])


def test_ga_children_are_head_of_one_parent_and_tail_of_another():
    pop_size, dim = 20, 6
    rng = np.random.default_rng(0)
    init = rng.uniform(-1, 1, size=(pop_size, dim))  # all genes distinct
    ga = GeneticAlgorithm(
        -np.ones(dim),
        np.ones(dim),
        4,
        population=pop_size,
        p_replacement=1.0,
        p_crossover=1.0,
        p_mutation=0.0,
        initial_population=init,
    )
    ga.tell(ga.ask(), rng.random(pop_size))
    parents = ga.population
    cuts_seen = set()
    for _ in range(20):
        children = ga.ask()
        for first, second in children.reshape(-1, 2, dim):
            # Gene i of a child comes from gene i of some parent (order is preserved).
            src1 = [(parents[:, i] == first[i]).nonzero()[0] for i in range(dim)]
            assert all(len(s) == 1 for s in src1)
            src1 = [int(s[0]) for s in src1]
            a, b = src1[0], src1[-1]
            cut = next(i for i in range(dim) if src1[i] != a) if a != b else None
            if cut is None:  # both parents were the same individual
                np.testing.assert_array_equal(first, second)
                continue
            assert 1 <= cut <= dim - 1
            assert src1 == [a] * cut + [b] * (dim - cut)
            np.testing.assert_array_equal(second, np.r_[parents[b, :cut], parents[a, cut:]])
            cuts_seen.add(cut)
        ga.tell(children, np.full(len(children), -1e9))  # parents stay the population
    assert cuts_seen == set(range(1, dim))


def test_ga_without_crossover_copies_parents():
    ga = GeneticAlgorithm(LOWER, UPPER, 3, population=10, p_crossover=0.0, p_mutation=0.0)
    drive(ga)
    children = ga.ask()
    assert (children[:, None, :] == ga.population[None, :, :]).all(axis=2).any(axis=1).all()


@pytest.mark.parametrize(("mutation", "rate"), [("per_gene", 0.3), ("galib", 1 - (8 / 9) ** 3)])
def test_mutation_rate_per_gene(mutation, rate):
    # An all-identical population with no crossover: a gene differs from 0 iff it mutated.
    pop = 500
    ga = GeneticAlgorithm(
        LOWER,
        UPPER,
        21,
        population=pop,
        p_crossover=0.0,
        p_mutation=0.3,
        mutation=mutation,
        initial_population=np.zeros((pop, DIM)),
    )
    ga.tell(ga.ask(), np.zeros(pop))
    mutated = ga.ask() != 0.0
    n = mutated.size
    assert stats.binomtest(int(mutated.sum()), n, rate).pvalue > 1e-3
    assert abs(mutated.mean() - rate) < 4 * math.sqrt(rate * (1 - rate) / n)
    if mutation == "galib":
        per_child = mutated.sum(axis=1)
        assert per_child.min() >= 1 and per_child.max() <= 3


def test_ga_replacement_keeps_the_best_of_parents_and_children():
    ga = GeneticAlgorithm(LOWER, UPPER, 8, population=30)
    drive(ga)
    best_so_far = ga.population_fitness.max()
    for _ in range(25):
        old_f = ga.population_fitness
        g = ga.ask()
        f = rastrigin(g)
        ga.tell(g, f)
        union = np.sort(np.concatenate([old_f, f]))[::-1][:30]
        np.testing.assert_array_equal(ga.population_fitness, union)
        assert ga.population_fitness.max() >= best_so_far  # elitism
        best_so_far = ga.population_fitness.max()
        assert ga.result.best_fitness == best_so_far
        assert np.array_equal(rastrigin(ga.population), ga.population_fitness)


def test_ga_children_count_rounds_half_up():
    ga = GeneticAlgorithm(LOWER, UPPER, 1, population=5, p_replacement=0.5)
    assert ga.n_children == 3
    drive(ga)
    assert ga.ask().shape == (3, DIM)


def test_ga_initial_population_seeds_generation_zero():
    seeds = np.array([TABLE6_LOWER, TABLE6_UPPER])
    ga = GeneticAlgorithm(TABLE6_LOWER, TABLE6_UPPER, 1, population=10, initial_population=seeds)
    first = ga.ask()
    np.testing.assert_array_equal(first[:2], seeds)
    assert first.shape == (10, 9) and len(np.unique(first[2:, 0])) == 8


@settings(max_examples=30, deadline=None)
@given(
    dim=st.integers(1, 6),
    data=st.data(),
    scaling=st.sampled_from(["sigma", "linear", "none"]),
    mutation=st.sampled_from(["per_gene", "galib"]),
    p_crossover=st.floats(0.0, 1.0),
    p_mutation=st.floats(0.0, 1.0),
    seed=st.integers(0, 2**32),
)
def test_ga_genes_always_stay_in_bounds(
    dim, data, scaling, mutation, p_crossover, p_mutation, seed
):
    lower = np.array(data.draw(st.lists(st.floats(-1e3, 1e3), min_size=dim, max_size=dim)))
    width = np.array(data.draw(st.lists(st.floats(1e-3, 1e3), min_size=dim, max_size=dim)))
    upper = lower + width
    ga = GeneticAlgorithm(
        lower,
        upper,
        seed,
        population=7,
        scaling=scaling,
        mutation=mutation,
        p_crossover=p_crossover,
        p_mutation=p_mutation,
    )
    fit_rng = np.random.default_rng(seed)
    for _ in range(4):
        g = ga.ask()
        assert np.all(g >= lower) and np.all(g <= upper)
        ga.tell(g, fit_rng.normal(size=len(g)))


# --- CMA-ES specifics ---------------------------------------------------------------------


def test_cma_default_popsize_and_silence(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    opt = CMAES(LOWER, UPPER, 1)
    assert opt.options["population"] == 4 + int(3 * math.log(DIM))
    drive(opt, objective=lambda g: np.zeros(len(g)), generations=5)  # flat fitness too
    out = capsys.readouterr()
    assert out.out == "" and out.err == ""
    assert list(tmp_path.iterdir()) == []  # no outcmaes/ files


def test_cma_works_in_normalised_coordinates():
    # Genes of very different ranges are explored in proportion to their width.
    lower, upper = np.array([0.0, -1e-3]), np.array([100.0, 1e-3])
    opt = CMAES(lower, upper, 2, population=400, x0="center")
    g = opt.ask()
    spread = g.std(axis=0) / (upper - lower)
    assert spread[0] == pytest.approx(spread[1], rel=0.25)
    np.testing.assert_allclose(g.mean(axis=0) / (upper - lower), [0.5, 0.0], atol=0.05)


def test_cma_flat_fitness_stops_only_with_early_stop():
    flat = lambda g: np.zeros(len(g))  # noqa: E731
    default = small("cma", generations=10)
    early = small("cma", generations=10, early_stop=True)
    drive(default, flat, 2)
    drive(early, flat, 2)
    assert default.stop() == {}
    assert early.stop() and "generations" not in early.stop()
    json.dumps(early.stop())


def test_cma_state_replays_with_stop_calls_in_between():
    # stop() is called every generation by the run loop but never during a replay.
    a = small("cma", seed=3, early_stop=True)
    for _ in range(4):
        a.stop()
        drive(a)
    b = small("cma", seed=3, early_stop=True)
    b.load_state_dict(json.loads(json.dumps(a.state_dict())))
    assert a.ask().tobytes() == b.ask().tobytes()
