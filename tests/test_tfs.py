import csv
import io
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from marta.control.tfs import (
    ANGLE_INDEX,
    ANGLE_NAMES,
    GENE_NAMES,
    GENES,
    LOWER,
    TRAJECTORY_COLUMNS,
    UPPER,
    TFSGenerator,
    as_genome,
    damping_factor,
    genome_from_dict,
    genome_to_dict,
    load_genome,
    thesis_angles,
    trajectory_table,
    write_trajectory_csv,
)
from marta.errors import MartaInputError

GENOME = {
    "T": 0.4,
    "D_plus": 0.3,
    "A_plvP": 0.25,
    "O_plvP": -0.1,
    "A_plvR": 0.08,
    "t2_plvR": 0.07,
    "C_knP": 0.6,
    "O_knP": -0.35,
    "t2_knP": -0.05,
}
HEADER = "t,d_f,RplvP,LplvP,RknP,LknP,RplvR,LplvR,shP,RankP,LankP,RankR,LankR"


def reference(t: float, g: dict, region: str, cycle: int, ramp: int = 4) -> dict:
    """The thesis equations written out plainly, one branch per region.

    The caller states the region ("R1"/"R2") and the cycle index, so this oracle does not
    share the implementation's floor/phase arithmetic.
    """
    T = g["T"]
    if ramp == 0:
        df = 1.0
    elif cycle < 0:
        df = 0.0
    elif cycle >= ramp:
        df = 1.0
    else:
        df = cycle / ramp
    rplvp = g["O_plvP"] + df * g["A_plvP"] * math.sin(2 * math.pi * t / T)  # eq. 96
    lplvp = g["O_plvP"] - df * g["A_plvP"] * math.sin(2 * math.pi * t / T)  # eq. 97
    knee_sine = math.sin(2 * math.pi * (t - g["t2_knP"]) / T)
    if region == "R1":
        rknp = g["O_knP"]  # eq. 98, first case
        lknp = g["O_knP"] + df * g["C_knP"] * knee_sine  # eq. 99, first case
        shp = df * g["D_plus"] * math.sin(2 * math.pi * t / T)  # eq. 104, D+
    elif region == "R2":
        rknp = g["O_knP"] - df * g["C_knP"] * knee_sine  # eq. 98, second case
        lknp = g["O_knP"]  # eq. 99, second case
        d_minus = g["D_plus"]  # D- = D+ (Table 6 evolves only D+)
        shp = df * d_minus * math.sin(2 * math.pi * t / T)  # eq. 104, D-
    else:
        raise AssertionError(region)
    rplvr = df * (g["A_plvR"] * math.sin(2 * math.pi * (t - g["t2_plvR"]) / T))  # eq. 102
    lplvr = df * (g["A_plvR"] * math.sin(2 * math.pi * (t - g["t2_plvR"]) / T))  # eq. 103
    return {
        "d_f": df,
        "RplvP": rplvp,
        "LplvP": lplvp,
        "RknP": rknp,
        "LknP": lknp,
        "RplvR": rplvr,
        "LplvR": lplvr,
        "shP": shp,
        "RankP": -(rplvp + rknp),  # eq. 105
        "LankP": -(lplvp + lknp),  # eq. 106
        "RankR": -rplvr,  # eq. 108
        "LankR": -lplvr,  # eq. 109
    }


def region_by_ticks(k: int, t_centis: int) -> tuple[str, int]:
    """Region and cycle of t = k/100 s for T = t_centis/100 s, in exact integer arithmetic."""
    cycle = k // t_centis
    region = "R1" if (2 * k) % (2 * t_centis) < t_centis else "R2"
    return region, cycle


def assert_matches(got: dict, want: dict, tol: float = 1e-12) -> None:
    for name in ANGLE_NAMES:
        assert float(got[name]) == pytest.approx(want[name], abs=tol), name


# ---------------------------------------------------------------- genome


def test_gene_table_matches_design():
    assert GENE_NAMES == (
        "T",
        "D_plus",
        "A_plvP",
        "O_plvP",
        "A_plvR",
        "t2_plvR",
        "C_knP",
        "O_knP",
        "t2_knP",
    )
    bounds = {g.name: (g.lower, g.upper, g.unit) for g in GENES}
    assert bounds["T"] == (0.1, 2.0, "s")
    assert bounds["O_knP"] == (-1.0, 0.026, "rad")
    assert bounds["t2_plvR"] == (-1.0, 1.0, "s")
    assert bounds["C_knP"] == (-1.0, 1.0, "rad")
    for name in ("D_plus", "A_plvP", "O_plvP", "A_plvR"):
        assert bounds[name] == (-0.7, 0.7, "rad")
    np.testing.assert_array_equal(LOWER, [g.lower for g in GENES])
    np.testing.assert_array_equal(UPPER, [g.upper for g in GENES])
    with pytest.raises(ValueError):
        LOWER[0] = 0.0  # shared bounds are read-only


def test_genome_dict_round_trip():
    g = genome_from_dict(GENOME)
    assert g.dtype == np.float64 and g.shape == (9,)
    assert genome_to_dict(g) == GENOME
    assert list(genome_to_dict(g)) == list(GENE_NAMES)


def test_out_of_bounds_message_names_gene_and_range():
    with pytest.raises(MartaInputError) as exc:
        genome_from_dict({**GENOME, "T": 5.0})
    msg = str(exc.value)
    assert msg == "genome: T = 5.0 is outside [0.1, 2.0] s"
    assert "\n" not in msg
    with pytest.raises(MartaInputError, match=r"O_knP = 0\.03 is outside \[-1\.0, 0\.026\] rad"):
        genome_from_dict({**GENOME, "O_knP": 0.03})


def test_bounds_are_inclusive():
    genome_from_dict({**GENOME, "T": 0.1, "O_knP": 0.026, "A_plvP": -0.7})


def test_missing_unknown_nan_and_type_errors():
    d = dict(GENOME)
    del d["C_knP"]
    with pytest.raises(MartaInputError, match="missing gene.*C_knP"):
        genome_from_dict(d)
    with pytest.raises(MartaInputError, match="unknown gene.*'B_plvP'"):
        genome_from_dict({**GENOME, "B_plvP": 0.1})
    with pytest.raises(MartaInputError, match="T = nan is not a finite number"):
        genome_from_dict({**GENOME, "T": float("nan")})
    with pytest.raises(MartaInputError, match="A_plvR = inf"):
        genome_from_dict({**GENOME, "A_plvR": float("inf")})
    with pytest.raises(MartaInputError, match="T = '0.4' is not a number"):
        genome_from_dict({**GENOME, "T": "0.4"})
    with pytest.raises(MartaInputError, match="is not a number"):
        genome_from_dict({**GENOME, "T": True})
    with pytest.raises(MartaInputError, match="expected a JSON object"):
        genome_from_dict([0.4] * 9)  # type: ignore[arg-type]


def test_as_genome_vector_checks():
    v = as_genome(list(GENOME.values()))
    np.testing.assert_array_equal(v, genome_from_dict(GENOME))
    with pytest.raises(MartaInputError, match="expected 9 genes"):
        as_genome([0.4] * 8)
    with pytest.raises(MartaInputError, match="T = 0.05 is outside"):
        as_genome([0.05, *list(GENOME.values())[1:]])


def test_load_genome_plain_and_best_json(tmp_path):
    plain = tmp_path / "g.json"
    plain.write_text(json.dumps(GENOME))
    best = tmp_path / "best.json"
    best.write_text(json.dumps({"genome": GENOME, "fitness": 12.5, "experiment": "EXP-05"}))
    np.testing.assert_array_equal(load_genome(plain), genome_from_dict(GENOME))
    np.testing.assert_array_equal(load_genome(str(best)), genome_from_dict(GENOME))


def test_load_genome_errors(tmp_path):
    with pytest.raises(MartaInputError, match="file not found"):
        load_genome(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"T": 0.4,,}')
    with pytest.raises(MartaInputError, match="not valid JSON") as exc:
        load_genome(bad)
    assert "\n" not in str(exc.value)
    out = tmp_path / "out.json"
    out.write_text(json.dumps({"genome": {**GENOME, "T": 5.0}}))
    with pytest.raises(MartaInputError, match=r"T = 5\.0 is outside \[0\.1, 2\.0\] s.*out\.json"):
        load_genome(out)
    lst = tmp_path / "list.json"
    lst.write_text("[1, 2]")
    with pytest.raises(MartaInputError, match="expected a JSON object"):
        load_genome(lst)
    with pytest.raises(MartaInputError, match="cannot read"):
        load_genome(tmp_path)  # a directory


# ---------------------------------------------------------------- damping factor


def test_damping_factor_steps_over_first_five_cycles():
    T = GENOME["T"]
    mids = (np.arange(7) + 0.5) * T
    np.testing.assert_allclose(damping_factor(mids, T), [0, 0.25, 0.5, 0.75, 1, 1, 1])
    # Cycle starts: exactly k*T belongs to cycle k (and the first tick of it as the loop sees it).
    starts = np.array([k * 0.01 for k in (0, 40, 80, 120, 160, 200)])
    np.testing.assert_allclose(damping_factor(starts, T), [0, 0.25, 0.5, 0.75, 1, 1])
    assert damping_factor(T - 1e-6, T) == 0.0
    assert damping_factor(0.8, 0.4) == 0.5
    assert damping_factor(-0.1, 0.4) == 0.0


def test_damping_factor_ramp_parameter():
    T = 0.5
    mids = (np.arange(4) + 0.5) * T
    np.testing.assert_allclose(damping_factor(mids, T, ramp_cycles=2), [0, 0.5, 1, 1])
    np.testing.assert_allclose(damping_factor(mids, T, ramp_cycles=0), [1, 1, 1, 1])
    with pytest.raises(MartaInputError):
        damping_factor(0.1, T, ramp_cycles=-1)
    gen = TFSGenerator(GENOME, ramp_cycles=2)
    assert gen.angles(1.5 * GENOME["T"])[0] == 0.5


# ---------------------------------------------------------------- equations


def test_thesis_angles_match_reference_on_every_tick():
    # T = 0.4 s = 40 ticks: covers both regions of seven cycles, boundaries included.
    ks = np.arange(0, 280)
    t = ks * 0.01
    got = thesis_angles(t, GENOME)
    assert set(got) == set(ANGLE_NAMES)
    for i, k in enumerate(ks):
        region, cycle = region_by_ticks(int(k), 40)
        want = reference(float(t[i]), GENOME, region, cycle)
        assert_matches({n: got[n][i] for n in ANGLE_NAMES}, want)


@pytest.mark.parametrize("t_centis", [10, 13, 30, 37, 70, 77, 110, 123, 200])
def test_region_and_cycle_at_exact_ticks(t_centis):
    """Ticks k*0.01 that are exact multiples of T/2 must land in the later interval."""
    g = {**GENOME, "T": t_centis / 100, "C_knP": 0.9, "t2_knP": 0.0013}
    ks = np.arange(0, 6 * t_centis + 1)
    got = thesis_angles(ks * 0.01, g)
    gen = TFSGenerator(g)
    buf = np.empty(len(ANGLE_NAMES))
    for i, k in enumerate(ks):
        region, cycle = region_by_ticks(int(k), t_centis)
        want = reference(k * 0.01, g, region, cycle)
        assert_matches({n: got[n][i] for n in ANGLE_NAMES}, want, tol=1e-9)
        assert_matches(dict(zip(ANGLE_NAMES, gen.angles(k * 0.01, buf), strict=True)), want, 1e-9)


def test_region_boundaries_explicit():
    g = {**GENOME, "T": 0.4}
    T = g["T"]
    gen = TFSGenerator(g)

    def region_of(t):
        a = gen.angles(t)
        r_moves = a[ANGLE_INDEX["RknP"]] != g["O_knP"]
        l_moves = a[ANGLE_INDEX["LknP"]] != g["O_knP"]
        assert not (r_moves and l_moves)
        return "R2" if r_moves else "R1"

    # Use a cycle where d_f > 0 so that the moving knee is distinguishable from the offset.
    base = 5 * T
    assert region_of(base + T / 2 - 1e-6) == "R1"
    assert region_of(base + T / 2) == "R2"
    assert region_of(base + T - 1e-6) == "R2"
    assert region_of(base + T) == "R1"
    # At t = T/2 (cycle 0) and t = T the values equal the reference of the later interval.
    assert_matches(thesis_angles(np.array(0.2), g), reference(0.2, g, "R2", 0))
    assert_matches(thesis_angles(np.array(0.2 - 1e-9 * 10), g), reference(0.2 - 1e-8, g, "R1", 0))
    assert_matches(thesis_angles(np.array(0.4), g), reference(0.4, g, "R1", 1))
    assert_matches(thesis_angles(np.array(0.8), g), reference(0.8, g, "R1", 2))


def test_knee_shift_is_inside_the_sine_and_regions_use_unshifted_t():
    # With a large t2_knP the knee sine is shifted, but R1/R2 still follow t itself.
    g = {**GENOME, "t2_knP": 0.1, "C_knP": 1.0}
    t = 4 * g["T"] + 0.05  # R1 of cycle 4 (d_f = 1); t - t2_knP would fall in cycle 3's R2
    a = thesis_angles(np.array(t), g)
    assert float(a["RknP"]) == g["O_knP"]
    assert float(a["LknP"]) == pytest.approx(
        g["O_knP"] + math.sin(2 * math.pi * (t - 0.1) / g["T"]), abs=1e-12
    )


genome_strategy = st.tuples(
    *[st.floats(g.lower, g.upper, allow_nan=False, allow_infinity=False) for g in GENES]
)


# u = t/T in cycles, kept 1e-6 away from region boundaries so the oracle's floor is exact.
cycles_strategy = st.floats(0.0, 12.0).filter(lambda u: abs(u * 2 - round(u * 2)) > 1e-6)


@settings(max_examples=60, deadline=None)
@given(genes=genome_strategy, u=cycles_strategy)
def test_reference_matches_at_random_times(genes, u):
    g = dict(zip(GENE_NAMES, genes, strict=True))
    t = u * g["T"]
    cycle = math.floor(u)
    region = "R1" if u - cycle < 0.5 else "R2"
    want = reference(t, g, region, cycle)
    assert_matches(thesis_angles(np.array(t), g), want, tol=1e-9)
    assert_matches(dict(zip(ANGLE_NAMES, TFSGenerator(g).angles(t), strict=True)), want, 1e-9)


def test_generator_equals_vectorised_and_reuses_buffer():
    rng = np.random.default_rng(7)
    gen = TFSGenerator(GENOME)
    t = np.sort(rng.uniform(0.0, 6.0, 500))
    t = np.concatenate([t, np.arange(600) * 0.01])
    vec = thesis_angles(t, GENOME)
    buf = np.full(len(ANGLE_NAMES), np.nan)
    for i, ti in enumerate(t):
        out = gen.angles(float(ti), buf)
        assert out is buf
        for j, name in enumerate(ANGLE_NAMES):
            assert out[j] == pytest.approx(vec[name][i], abs=1e-12), (name, ti)
    assert gen.period == GENOME["T"]


def test_ankles_follow_eq_105_106_108_109():
    a = thesis_angles(np.linspace(0, 3, 301), GENOME)
    np.testing.assert_allclose(a["RankP"], -(a["RplvP"] + a["RknP"]), atol=1e-15)
    np.testing.assert_allclose(a["LankP"], -(a["LplvP"] + a["LknP"]), atol=1e-15)
    np.testing.assert_array_equal(a["RankR"], -a["RplvR"])
    np.testing.assert_array_equal(a["LankR"], -a["LplvR"])
    np.testing.assert_array_equal(a["RplvR"], a["LplvR"])


def test_first_cycle_is_the_static_offset_pose():
    a = thesis_angles(np.arange(40) * 0.01, GENOME)
    np.testing.assert_array_equal(a["d_f"], 0.0)
    np.testing.assert_allclose(a["RplvP"], GENOME["O_plvP"])
    np.testing.assert_allclose(a["LknP"], GENOME["O_knP"])
    np.testing.assert_allclose(a["shP"], 0.0)


# ---------------------------------------------------------------- table and CSV


def test_trajectory_table_rows_and_times():
    header, table = trajectory_table(GENOME, 2.0)
    assert header == list(TRAJECTORY_COLUMNS) == HEADER.split(",")
    assert table.shape == (200, 13)  # t = 0 ... 1.99: end excluded
    assert table[57, 0] == 57 * 0.01  # k * ctrl_dt, not accumulated
    assert table[0, 0] == 0.0
    vec = thesis_angles(table[:, 0], GENOME)
    for j, name in enumerate(ANGLE_NAMES, start=1):
        np.testing.assert_array_equal(table[:, j], vec[name])
    _, t2 = trajectory_table(GENOME, 1.0, ctrl_dt=0.02)
    assert t2.shape == (50, 13)
    assert trajectory_table(GENOME, 0.0)[1].shape == (0, 13)
    with pytest.raises(MartaInputError, match="ctrl_dt"):
        trajectory_table(GENOME, 1.0, ctrl_dt=0.0)
    with pytest.raises(MartaInputError, match="seconds"):
        trajectory_table(GENOME, -1.0)
    with pytest.raises(MartaInputError, match="at most"):
        trajectory_table(GENOME, 1e9)


def test_csv_round_trip(tmp_path):
    buf = io.StringIO()
    n = write_trajectory_csv(GENOME, 3.0, buf, ctrl_dt=0.01)
    text = buf.getvalue()
    assert n == 300
    assert text.splitlines()[0] == HEADER
    assert "-0," not in text and not any(c == "-0" for c in text.replace("\n", ",").split(","))
    rows = list(csv.reader(io.StringIO(text)))
    assert rows[0] == HEADER.split(",")
    data = np.array(rows[1:], dtype=float)
    _, table = trajectory_table(GENOME, 3.0)
    np.testing.assert_allclose(data, table, rtol=1e-11, atol=1e-12)
    assert rows[58][0] == "0.57"

    path = tmp_path / "traj.csv"
    write_trajectory_csv(GENOME, 3.0, path)
    assert path.read_text() == text
