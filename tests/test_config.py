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


# --- CMA-ES population: pycma's default unless given ------------------------------------


def test_cma_population_defaults_to_pycmas_own():
    import math

    from marta.control.tfs import LOWER
    from marta.optim import CMAES

    cfg = resolve("EXP-05", optimizer="cma")
    assert cfg.population == 4 + math.floor(3 * math.log(len(LOWER))) == 10
    opt = cfg.make_optimizer()
    assert opt.options["population"] == cfg.population
    assert CMAES(LOWER, [v + 1.0 for v in LOWER], 1).options["population"] == cfg.population


@pytest.mark.parametrize("preset", list(PRESETS))
def test_a_presets_population_is_the_gas_only(preset):
    p = PRESETS[preset]
    cma = resolve("EXP-05", optimizer="cma", preset=preset)
    assert cma.population == 10
    # the rest of the preset applies to CMA-ES as well
    assert (cma.generations, cma.trials, cma.seconds) == (p.generations, p.trials, p.seconds)
    assert resolve("EXP-05", preset=preset).population == p.population


def test_an_explicit_population_wins_for_cma():
    assert resolve("EXP-05", optimizer="cma", population=100).population == 100
    assert resolve("EXP-05", optimizer="cma", preset="thesis", population=16).population == 16
    with pytest.raises(MartaInputError, match="population"):
        resolve("EXP-05", optimizer="cma", population=1)


def test_cma_config_stores_and_reloads_the_resolved_population():
    cfg = resolve("EXP-05", optimizer="cma", seed=2)
    d = json.loads(json.dumps(cfg.to_dict()))
    assert d["population"] == 10
    assert TrainConfig.from_dict(d) == cfg


def test_committed_cma_runs_keep_their_stored_population():
    """results/cost/cma_s*: population 16 was given explicitly and is read back, unchanged."""
    raw = json.loads(open("results/cost/cma_s1/config.json").read())
    cfg = TrainConfig.from_dict(raw)
    assert cfg.population == raw["population"] == 16
    assert cfg.make_optimizer().options["population"] == 16


def test_ga_options_reach_the_optimizer():
    opts = {"crossover": "sbx", "mutation": "polynomial", "p_mutation": 1 / 9, "eta_c": 10}
    cfg = resolve("EXP-05", optimizer_options=opts)
    o = cfg.make_optimizer().options
    assert (o["crossover"], o["mutation"], o["p_mutation"], o["eta_c"]) == (
        "sbx", "polynomial", 1 / 9, 10.0)  # fmt: skip
    assert cfg.result_hash() != resolve("EXP-05").result_hash()
    with pytest.raises(MartaInputError, match="crossover"):
        resolve("EXP-05", optimizer_options={"crossover": "uniform"}).make_optimizer()


def test_a_bounds_option_narrows_the_search_box_and_the_first_population():
    import numpy as np

    from marta.control.tfs import GENE_NAMES, LOWER, UPPER

    box = {"T": [0.4, 0.7], "O_knP": [-1.0, -0.3]}
    cfg = resolve("ROBUST-B", optimizer="ga", population=40, optimizer_options={"bounds": box})
    lo, hi = cfg.search_bounds()
    t, kn = GENE_NAMES.index("T"), GENE_NAMES.index("O_knP")
    assert (lo[t], hi[t], lo[kn], hi[kn]) == (0.4, 0.7, -1.0, -0.3)
    assert np.array_equal(np.delete(lo, [t, kn]), np.delete(LOWER, [t, kn]))
    assert np.array_equal(np.delete(hi, [t, kn]), np.delete(UPPER, [t, kn]))
    first = cfg.make_optimizer().ask()
    assert first.shape == (40, 9) and first[:, t].min() >= 0.4 and first[:, t].max() <= 0.7
    assert first[:, kn].max() <= -0.3
    # Recorded in config.json, in the hash, read back; no bounds: the box is Table 6's.
    again = TrainConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert again == cfg and cfg.result_hash() != resolve("ROBUST-B", optimizer="ga",
                                                         population=40).result_hash()  # fmt: skip
    assert np.array_equal(resolve("ROBUST-B").search_bounds()[1], UPPER)
    for bad, msg in (
        ({"P": [0, 1]}, "bounds names 'P'; allowed: T, D_plus"),
        ({"T": [0.7, 0.4]}, r"bounds 'T' = \[0.7, 0.4\]; allowed: \[low, high\] with 0.1 <= low"),
        ({"T": [0.05, 0.4]}, "0.1 <= low < high <= 2"),
        ({"T": [0.4]}, "allowed: .low, high."),
        ({"T": "0.4"}, "allowed: .low, high."),
        ([0.4, 0.7], "bounds must be a JSON object"),
    ):
        with pytest.raises(MartaInputError, match=msg):
            resolve("ROBUST-B", optimizer_options={"bounds": bad})


def test_versions_name_the_cpu_kernels_that_can_change_a_cma_run():
    """OpenBLAS's kernel is recorded, and OPENBLAS_CORETYPE (read at load) changes it."""
    import json
    import os
    import subprocess
    import sys

    from marta.config import numerics, versions

    here = numerics()
    assert set(here) == {"numpy_simd", "openblas_core"} and here.items() <= versions().items()
    code = "import json; from marta.config import numerics; print(json.dumps(numerics()))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={**os.environ, "OPENBLAS_CORETYPE": "Haswell"}, check=True)  # fmt: skip
    pinned = json.loads(r.stdout)
    assert pinned["openblas_core"] in ("Haswell", "unknown")  # unknown: not numpy's OpenBLAS


def test_a_resume_on_other_kernels_says_so():
    from marta.config import kernels_changed, numerics

    here = numerics()
    assert kernels_changed(None) is None and kernels_changed({"mujoco": "4.0.1"}) is None
    assert kernels_changed({**here, "numpy": "0"}) is None  # versions are not kernels
    other = {**here, "openblas_core": "Prescott"}
    warn = kernels_changed(other)
    assert warn is not None and "openblas_core Prescott ->" in warn and "\n" not in warn
