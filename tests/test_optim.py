"""Tests of marta.optim: the ask/tell protocol, the steady-state GA and the CMA-ES adapter."""

from __future__ import annotations

import hashlib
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
    MapElites,
    OptimizerResult,
    StateMismatchError,
    make_optimizer,
    optimizer_from_state,
    run_optimizer,
)
from marta.optim.ga import (
    linear_scaling,
    one_point_crossover,
    polynomial_mutation,
    roulette_select,
    sbx_crossover,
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


# The GA with Deb's real-valued operators (not the thesis's), and with dedupe.
GA_SBX = {"crossover": "sbx", "mutation": "polynomial", "p_mutation": 1 / DIM}
#: Optimizer configurations that the protocol tests cover besides the registry defaults.
VARIANTS: dict[str, tuple[str, dict[str, object]]] = {
    "ga-sbx": ("ga", GA_SBX),
    "ga-sbx-dedupe": ("ga", GA_SBX | {"dedupe": True}),
    "ga-dedupe": ("ga", {"dedupe": True}),
}


def small(name: str, seed: int = 7, **options: object):
    """A cheap optimizer for protocol tests; ``name`` is a registry name or a VARIANTS key."""
    name, variant = VARIANTS.get(name, (name, {}))
    defaults: dict[str, object] = {"population": 12, "generations": 50}
    return make_optimizer(name, LOWER, UPPER, seed, **(defaults | variant | options))


def drive(opt, objective=rastrigin, generations: int = 1) -> list[np.ndarray]:
    """Run ``generations`` ask/tell rounds; return every batch asked."""
    asks = []
    for _ in range(generations):
        g = opt.ask()
        asks.append(g)
        opt.tell(g, objective(g))
    return asks


# --- registry and factory ----------------------------------------------------------------


def test_registry_names_the_three_optimizers():
    assert OPTIMIZERS == {"ga": GeneticAlgorithm, "cma": CMAES, "map-elites": MapElites}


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


@pytest.mark.parametrize("name", [*OPTIMIZERS, "ga-sbx"])
@pytest.mark.parametrize(
    ("objective", "ratio"), [(sphere, 0.15), (rastrigin, 0.35)], ids=["sphere", "rastrigin"]
)
def test_improves_well_beyond_the_initial_random_best(name, objective, ratio):
    name, options = VARIANTS.get(name, (name, {}))
    options = options | ({"population": 50} if name == "ga" else {})
    opt = make_optimizer(name, LOWER, UPPER, 100, generations=1000, **options)
    initial_best = float(objective(opt.ask()).max())
    result = run_optimizer(opt, objective, max_evaluations=2000)
    assert 1900 <= result.evaluations <= 2000
    # Costs are -fitness > 0: the final cost must be a small fraction of the initial one.
    # MAP-Elites spreads its budget over its 144 cells by design (diversity, not one
    # optimum), so on Rastrigin it gets a looser bar (it reaches about 0.39).
    if name == "map-elites" and objective is rastrigin:
        ratio = 0.5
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


@pytest.mark.parametrize("name", [*OPTIMIZERS, *VARIANTS])
def test_same_seed_same_asks_different_seed_different(name):
    a = drive(small(name, seed=5), generations=4)
    b = drive(small(name, seed=5), generations=4)
    c = drive(small(name, seed=6), generations=4)
    assert all(x.tobytes() == y.tobytes() for x, y in zip(a, b, strict=True))
    assert all(not np.array_equal(x, z) for x, z in zip(a, c, strict=True))


@pytest.mark.parametrize("name", [*OPTIMIZERS, *VARIANTS])
def test_global_numpy_random_state_is_untouched(name):
    before = np.random.get_state()
    drive(small(name), generations=3)
    after = np.random.get_state()
    assert before[0] == after[0] and np.array_equal(before[1], after[1])
    assert before[2:] == after[2:]


@pytest.mark.parametrize("name", [*OPTIMIZERS, *VARIANTS])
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
    assert opt.result.generation == (4 if OPTIMIZERS[name].initial_generation else 5)


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_stop_after_the_generation_budget(name):
    opt = small(name, generations=3)
    rounds = 0
    while not opt.stop():
        drive(opt)
        rounds += 1
    # The GA's (MAP-Elites') initial batch is generation 0, so it runs one round more.
    assert rounds == (4 if OPTIMIZERS[name].initial_generation else 3)
    assert opt.stop() == {"generations": 3}
    json.dumps(opt.stop())


# --- checkpoints --------------------------------------------------------------------------


@pytest.mark.parametrize("name", [*OPTIMIZERS, *VARIANTS])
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


def test_ga_thesis_stream_is_unchanged():
    # Golden values: the thesis GA's asks, from before the real-valued operators existed.
    # The thesis arms' committed runs rely on this stream; if a numpy upgrade changes it,
    # say so in docs/RESULTS.md rather than updating the hashes silently.
    want = {"per_gene": "11287b61868e80d6", "galib": "90483ad359ad6a9b"}
    for mutation, digest in want.items():
        opt = make_optimizer("ga", LOWER, UPPER, 100, population=30, mutation=mutation)
        h = hashlib.sha256()
        for _ in range(10):
            g = opt.ask()
            h.update(g.tobytes())
            opt.tell(g, g[:, 0])
        assert h.hexdigest()[:16] == digest, mutation


# --- GA: Deb's real-valued operators and dedupe (not the thesis's) ---------------------------


def test_ga_new_options_default_to_the_thesis_operators():
    o = GeneticAlgorithm(TABLE6_LOWER, TABLE6_UPPER, 100).options
    assert (o["crossover"], o["mutation"], o["dedupe"]) == ("one_point", "per_gene", False)
    assert (o["eta_c"], o["eta_m"]) == (15.0, 20.0)
    json.dumps(o)


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("crossover", "two_point"),
        ("crossover", "SBX"),
        ("eta_c", -1.0),
        ("eta_c", math.inf),
        ("eta_c", "15"),
        ("eta_m", float("nan")),
        ("eta_m", -0.5),
        ("mutation", "gauss"),
        ("dedupe", "yes"),
        ("dedupe", 1),
    ],
)
def test_bad_real_operator_option_is_named(option, value):
    with pytest.raises(MartaInputError, match=option) as info:
        make_optimizer("ga", LOWER, UPPER, 1, **{option: value})
    assert "\n" not in str(info.value)


def _sbx(a, b, lower, upper, eta, seed=0, p_gene=1.0):
    rng = np.random.default_rng(seed)
    shape = np.broadcast_shapes(np.shape(a), np.shape(b))
    cross = rng.random(shape) < p_gene
    return sbx_crossover(
        np.broadcast_to(a, shape),
        np.broadcast_to(b, shape),
        np.asarray(lower, dtype=float),
        np.asarray(upper, dtype=float),
        eta,
        cross,
        rng.random(shape),
        rng.random(shape) < 0.5,
    )


def test_sbx_children_are_symmetric_about_the_parents_mean_far_from_the_bounds():
    rng = np.random.default_rng(1)
    a, b = rng.uniform(-1, 1, (2000, 3)), rng.uniform(-1, 1, (2000, 3))
    c1, c2 = _sbx(a, b, [-1e6] * 3, [1e6] * 3, 15.0)
    np.testing.assert_allclose(c1 + c2, a + b, rtol=0, atol=1e-12)
    # Each child takes the lower or the upper value with probability 1/2.
    first_low = np.mean(c1 < c2)
    assert stats.binomtest(int(first_low * c1.size), c1.size, 0.5).pvalue > 1e-3


@pytest.mark.parametrize("eta", [0.0, 2.0, 15.0])
def test_sbx_spread_factor_follows_debs_distribution(eta):
    # beta = |c1 - c2| / |a - b| has CDF 0.5 beta^(eta+1) below 1, 1 - 0.5 beta^-(eta+1)
    # above (Deb and Agrawal 1995), when the bounds are far away.
    rng = np.random.default_rng(2)
    a, b = rng.uniform(-1, 1, 4000), rng.uniform(-1, 1, 4000)
    c1, c2 = _sbx(a[:, None], b[:, None], [-1e6], [1e6], eta, seed=3)
    beta = (np.abs(c1 - c2) / np.abs(a - b)[:, None]).ravel()
    p = eta + 1.0

    def cdf(x):
        x = np.asarray(x)
        return np.where(x <= 1.0, 0.5 * x**p, 1.0 - 0.5 * np.maximum(x, 1.0) ** -p)

    assert stats.kstest(beta, cdf).pvalue > 1e-3
    assert np.mean(beta <= 1.0) == pytest.approx(0.5, abs=0.03)  # contracting half the time


def test_sbx_large_eta_keeps_children_close_to_their_parents():
    rng = np.random.default_rng(4)
    a, b = rng.uniform(-5, 5, (500, 9)), rng.uniform(-5, 5, (500, 9))
    lo, hi = np.full(9, -5.12), np.full(9, 5.12)
    spreads = []
    for eta in (2.0, 15.0, 1e4):
        c1, c2 = _sbx(a, b, lo, hi, eta, seed=5)
        parents = np.stack([np.minimum(a, b), np.maximum(a, b)])
        nearest = np.min(np.abs(c1[None] - parents), axis=0) / np.abs(a - b)
        spreads.append(float(np.median(nearest)))
    assert spreads[0] > spreads[1] > spreads[2]
    assert spreads[2] < 1e-3


def test_sbx_copies_genes_it_does_not_cross_and_equal_parents():
    a = np.array([[0.1, 0.2, 0.3, 0.4]])
    b = np.array([[0.9, 0.2, 0.7, 0.5]])
    cross = np.array([[True, True, False, True]])
    u, swap = np.full((1, 4), 0.3), np.zeros((1, 4), dtype=bool)
    c1, c2 = sbx_crossover(a, b, np.zeros(4), np.ones(4), 15.0, cross, u, swap)
    assert (c1[0, 1], c2[0, 1]) == (0.2, 0.2)  # equal parents: nothing to cross
    assert (c1[0, 2], c2[0, 2]) == (0.3, 0.7)  # not crossed: copied
    assert c1[0, 0] < c2[0, 0] and c1[0, 3] < c2[0, 3]


@settings(max_examples=40, deadline=None)
@given(
    y=st.lists(st.floats(0.0, 1.0), min_size=2, max_size=2),
    u=st.floats(0.0, 1.0, exclude_max=True),
    eta=st.sampled_from([0.0, 1.0, 15.0, 100.0]),
    low=st.floats(-1e3, 1e3),
    width=st.floats(1e-3, 1e3),
)
def test_sbx_and_polynomial_stay_inside_the_bounds(y, u, eta, low, width):
    lo, hi = np.array([low]), np.array([low + width])
    a, b = lo + np.array([[y[0]]]) * width, lo + np.array([[y[1]]]) * width
    a, b = np.clip(a, lo, hi), np.clip(b, lo, hi)
    uu = np.array([[u]])
    for swap in (False, True):
        c1, c2 = sbx_crossover(a, b, lo, hi, eta, np.array([[True]]), uu, np.array([[swap]]))
        for c in (c1, c2):
            assert np.all(np.isfinite(c)) and np.all((c >= lo) & (c <= hi))
    m = polynomial_mutation(a, lo, hi, eta, np.array([[True]]), uu)
    assert np.all(np.isfinite(m)) and np.all((m >= lo) & (m <= hi))


@pytest.mark.parametrize("eta", [0.0, 20.0])
def test_polynomial_mutation_follows_debs_distribution_at_the_centre(eta):
    # From the centre of [0, 1] the step delta = x' - 0.5 has CDF, with p = eta + 1 and
    # k = 0.5^p: ((1 + t)^p - k) / (2 (1 - k)) for t <= 0, ((2 - k) - (1 - t)^p) / (2 (1 - k))
    # above; it is symmetric (mean 0) and reaches the bounds exactly.
    rng = np.random.default_rng(6)
    n = 20_000
    x = np.full((n, 1), 0.5)
    m = polynomial_mutation(
        x, np.zeros(1), np.ones(1), eta, np.ones((n, 1), bool), rng.random((n, 1))
    )
    step = (m - 0.5).ravel()
    p, k = eta + 1.0, 0.5 ** (eta + 1.0)

    def cdf(t):
        t = np.clip(np.asarray(t), -0.5, 0.5)
        return np.where(
            t <= 0, ((1 + t) ** p - k) / (2 * (1 - k)), ((2 - k) - (1 - t) ** p) / (2 * (1 - k))
        )

    assert stats.kstest(step, cdf).pvalue > 1e-3
    assert abs(step.mean()) < 4 * step.std() / math.sqrt(n)
    np.testing.assert_array_equal(
        polynomial_mutation(
            np.full((1, 1), 0.5),
            np.zeros(1),
            np.ones(1),
            eta,
            np.ones((1, 1), bool),
            np.zeros((1, 1)),
        ),
        [[0.0]],
    )


def test_polynomial_mutation_large_eta_takes_small_steps_and_mask_leaves_genes():
    rng = np.random.default_rng(7)
    x = rng.uniform(-5, 5, (1000, 9))
    lo, hi = np.full(9, -5.12), np.full(9, 5.12)
    u = rng.random(x.shape)
    everything = np.ones(x.shape, bool)
    steps = [
        np.median(np.abs(polynomial_mutation(x, lo, hi, e, everything, u) - x))
        for e in (1, 20, 500)
    ]
    assert steps[0] > steps[1] > steps[2]
    assert steps[2] < 0.01 * 10.24
    mask = rng.random(x.shape) < 0.2
    m = polynomial_mutation(x, lo, hi, 20.0, mask, u)
    np.testing.assert_array_equal(m[~mask], x[~mask])
    assert np.all(m[mask] != x[mask])


def test_ga_polynomial_mutation_rate_per_gene():
    pop = 500
    ga = GeneticAlgorithm(
        LOWER,
        UPPER,
        21,
        population=pop,
        p_crossover=0.0,
        p_mutation=1 / DIM,
        mutation="polynomial",
        initial_population=np.zeros((pop, DIM)),
    )
    ga.tell(ga.ask(), np.zeros(pop))
    mutated = ga.ask() != 0.0
    assert stats.binomtest(int(mutated.sum()), mutated.size, 1 / DIM).pvalue > 1e-3


def test_ga_sbx_crosses_half_the_genes_of_a_crossing_pair():
    # Distinct parent values, no mutation, every pair crosses: a gene is crossed iff it
    # differs from both parents (SBX never returns a parent's value exactly).
    pop_size, dim = 40, 6
    rng = np.random.default_rng(8)
    init = rng.uniform(-1, 1, size=(pop_size, dim))
    ga = GeneticAlgorithm(
        -np.ones(dim), np.ones(dim), 4, population=pop_size, p_replacement=1.0,
        p_crossover=1.0, p_mutation=0.0, crossover="sbx", initial_population=init,
    )  # fmt: skip
    ga.tell(ga.ask(), rng.random(pop_size))
    members = ga.population
    children = ga.ask()
    inherited = (children[:, None, :] == members[None, :, :]).any(axis=1)
    # Pairs of one individual with itself never cross; they are rare with 40 members.
    assert stats.binomtest(int((~inherited).sum()), inherited.size, 0.5).pvalue > 1e-4
    assert np.all((children >= -1) & (children <= 1))


@settings(max_examples=20, deadline=None)
@given(
    dim=st.integers(1, 6),
    p_crossover=st.floats(0.0, 1.0),
    p_mutation=st.floats(0.0, 1.0),
    dedupe=st.booleans(),
    seed=st.integers(0, 2**32),
)
def test_ga_real_operators_stay_in_bounds(dim, p_crossover, p_mutation, dedupe, seed):
    lower, upper = np.zeros(dim), np.linspace(1e-3, 10.0, dim)
    ga = GeneticAlgorithm(
        lower, upper, seed, population=7, crossover="sbx", mutation="polynomial",
        p_crossover=p_crossover, p_mutation=p_mutation, dedupe=dedupe,
    )  # fmt: skip
    fit_rng = np.random.default_rng(seed)
    for _ in range(4):
        g = ga.ask()
        assert np.all(g >= lower) and np.all(g <= upper)
        ga.tell(g, fit_rng.normal(size=len(g)))


@pytest.mark.parametrize("crossover", ["one_point", "sbx"])
def test_dedupe_leaves_no_copy_to_evaluate(crossover):
    # No crossover and no mutation: every child is a copy of its parent. With dedupe each
    # one differs from every member and every other child in exactly one gene.
    ga_options = {"population": 20, "p_crossover": 0.0, "p_mutation": 0.0}
    plain = GeneticAlgorithm(LOWER, UPPER, 5, crossover=crossover, **ga_options)
    dedup = GeneticAlgorithm(LOWER, UPPER, 5, crossover=crossover, dedupe=True, **ga_options)
    for ga in (plain, dedup):
        drive(ga)
    assert np.array_equal(plain.population, dedup.population)
    members = dedup.population
    copies = plain.ask()
    assert (copies[:, None, :] == members[None]).all(axis=2).any(axis=1).all()
    children = dedup.ask()
    assert not (children[:, None, :] == members[None]).all(axis=2).any()
    assert len({row.tobytes() for row in children}) == len(children)
    diff = (children[:, None, :] != members[None]).sum(axis=2).min(axis=1)
    assert np.all(diff == 1)


def test_dedupe_changes_only_copies():
    # With the thesis operators most children are new; dedupe leaves those untouched, so
    # the two GAs' batches differ only in the rows that copied a member.
    options = {"population": 30, "p_crossover": 0.5, "p_mutation": 0.05}
    plain = GeneticAlgorithm(LOWER, UPPER, 9, **options)
    dedup = GeneticAlgorithm(LOWER, UPPER, 9, dedupe=True, **options)
    drive(plain)
    drive(dedup)
    a, b = plain.ask(), dedup.ask()
    members = plain.population
    copy = (a[:, None, :] == members[None]).all(axis=2).any(axis=1)
    assert copy.any() and not copy.all()
    np.testing.assert_array_equal(a[~copy], b[~copy])
    assert np.all((a[copy] != b[copy]).sum(axis=1) == 1)


def test_ga_state_without_the_new_options_still_loads():
    # A checkpoint written before the real-valued operators existed lacks their options;
    # it was run with the thesis's operators and must continue bit-identically.
    reference = small("ga", seed=11)
    expected = drive(reference, generations=5)
    first = small("ga", seed=11)
    drive(first, generations=2)
    state = json.loads(json.dumps(first.state_dict()))
    for key in ("crossover", "eta_c", "eta_m", "dedupe"):
        del state["options"][key]
    resumed = small("ga", seed=11)
    resumed.load_state_dict(state)
    for want, got in zip(expected[2:], drive(resumed, generations=3), strict=True):
        assert want.tobytes() == got.tobytes()
    assert optimizer_from_state(state).options == resumed.options
    with pytest.raises(StateMismatchError, match="crossover"):
        small("ga-sbx", seed=11).load_state_dict(state)
    with pytest.raises(StateMismatchError, match="dedupe"):
        small("ga-dedupe", seed=11).load_state_dict(state)


# --- CMA-ES specifics ---------------------------------------------------------------------


def test_cma_default_popsize_and_silence(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    opt = CMAES(LOWER, UPPER, 1)
    assert opt.options["population"] == 4 + int(3 * math.log(DIM))
    drive(opt, objective=lambda g: np.zeros(len(g)), generations=5)  # flat fitness too
    out = capsys.readouterr()
    assert out.out == "" and out.err == ""
    assert list(tmp_path.iterdir()) == []  # no outcmaes/ files


@pytest.mark.parametrize("dim", [1, 2, 9, 30])
def test_cma_default_population_is_pycmas(dim):
    from marta.optim.cmaes import default_population

    opt = CMAES(np.zeros(dim), np.ones(dim), 1)
    assert opt.options["population"] == default_population(dim)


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
