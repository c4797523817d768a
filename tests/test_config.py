import json

import pytest

from marta.config import (
    DEFAULT_GENERATIONS,
    DEFAULT_POPULATION,
    PRESETS,
    TrainConfig,
    check_seed,
    resolve,
)
from marta.errors import MartaInputError
from marta.experiments import EXPERIMENTS, get_experiment


@pytest.mark.parametrize("name", list(EXPERIMENTS))
def test_resolve_takes_each_experiments_own_defaults(name):
    exp = get_experiment(name)
    cfg = resolve(name)
    assert cfg.fitness == exp.fitness  # ROBUST trains FF5, not a default FF4
    assert (cfg.trials, cfg.seconds) == (exp.trials, exp.seconds)
    assert (cfg.population, cfg.generations) == (DEFAULT_POPULATION, DEFAULT_GENERATIONS)
    assert cfg.experiment == exp


def test_precedence_explicit_over_preset_over_experiment():
    q = PRESETS["quick"]
    cfg = resolve("ROBUST", preset="quick")
    assert (cfg.population, cfg.generations, cfg.trials, cfg.seconds) == (
        q.population, q.generations, q.trials, q.seconds)  # fmt: skip
    cfg = resolve("ROBUST", preset="quick", trials=5, fitness="ff4")
    assert cfg.trials == 5 and cfg.fitness == "FF4" and cfg.population == q.population


def test_json_round_trip_and_hash_stability():
    cfg = resolve("EXP-05", gains={"waist_pitch": (1.0, 0.5, 0.01)}, seed=3)
    back = TrainConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert back == cfg and back.result_hash() == cfg.result_hash()
    assert cfg.experiment.controller.waist.gain("waist_pitch") == (1.0, 0.5, 0.01)
    # the budget is not part of the result hash (resume --generations extends a run)
    assert cfg.with_generations(3).result_hash() == cfg.result_hash()
    assert resolve("EXP-05", seed=4).result_hash() != resolve("EXP-05", seed=3).result_hash()


def test_hash_of_a_committed_run_is_unchanged():
    """config.json written before the refactor resolves to the same result hash."""
    raw = json.loads(open("results/cost/ga_s1/config.json").read())
    cfg = TrainConfig.from_dict(raw)
    legacy = {
        k: v
        for k, v in raw.items()
        if k not in ("workers", "backend", "ray_address", "generations", "versions", "created")
    }
    import hashlib

    want = hashlib.sha256(json.dumps(legacy, sort_keys=True).encode()).hexdigest()[:16]
    assert cfg.result_hash() == want


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"population": 1}, "population"),
        ({"generations": 0}, "generations"),
        ({"generations": 10**12}, "generations"),
        ({"trials": 0}, "trials"),
        ({"seconds": float("nan")}, "seconds"),
        ({"seed": -1}, "seed"),
        ({"seed": 2**64}, "seed"),
        ({"optimizer": "pso"}, "optimizer"),
        ({"fitness": "FF9"}, "FF9"),
        ({"preset": "huge"}, "preset"),
    ],
)
def test_bad_values_are_named(kw, field):
    with pytest.raises(MartaInputError, match=field):
        resolve("EXP-05", **kw)


def test_seed_is_never_folded():
    assert check_seed("seed", 2**63 - 1) == 2**63 - 1
    for bad in (-1, 2**63, True, 1.5):
        with pytest.raises(MartaInputError, match="seed"):
            check_seed("seed", bad)


def test_from_dict_names_missing_and_bad_fields():
    good = resolve("EXP-05").to_dict()
    for key in ("fitness", "population", "experiment"):
        bad = {k: v for k, v in good.items() if k != key}
        with pytest.raises(MartaInputError, match=key):
            TrainConfig.from_dict(bad)
    with pytest.raises(MartaInputError, match="population"):
        TrainConfig.from_dict({**good, "population": "many"})
