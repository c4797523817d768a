"""The robustness suite: its data, the quick suite end to end, worker independence, refusals."""

import json

import pytest

import marta
from marta import robustness
from marta.cli import main
from marta.errors import MartaInputError
from marta.robustness import FACTORS, SUITE, Context, plan, run_suite


def test_suite_has_the_promised_factors_and_magnitudes():
    assert [f.name for f in SUITE] == ["push", "slope", "bumps", "latency", "contact", "long"]
    assert FACTORS["push"].magnitudes == (2.5, 5.0, 10.0, 15.0, 20.0)
    assert FACTORS["push"].variants == ("+x", "-x", "+y", "-y")
    assert len(FACTORS["push"].phases) >= 3
    assert FACTORS["slope"].magnitudes == (0.5, 1.0, 2.0, 3.0, 4.0, 5.0)
    assert FACTORS["slope"].variants == ("up", "down", "left", "right")
    assert FACTORS["bumps"].magnitudes == (1.0, 2.0, 3.0, 5.0, 7.0, 10.0)
    assert FACTORS["latency"].magnitudes == (0.0, 10.0, 20.0, 30.0, 40.0)
    assert set(FACTORS["contact"].magnitudes) >= {
        "elliptic, impratio 1",
        "elliptic, impratio 10",
        "time constant x2",
    }
    assert FACTORS["long"].magnitudes[0] >= 120.0
    assert robustness.BUMP_LAYOUT_SEED >= 1000
    # Every acceptance item names a cell of the full suite.
    for a in robustness.ACCEPTANCE:
        assert a.magnitude in FACTORS[a.factor].magnitudes


def test_full_plan_pushes_at_three_phases_of_the_gait_period():
    gait = marta.load_gait()
    period = float(gait.genome[0])
    cells = plan(list(FACTORS), Context(period, 20.0, False), seconds=20.0, quick=False)
    assert len(cells["push"]) == 4 * 3 * 5
    starts = sorted({c.trial.push[2] for c in cells["push"] if c.trial.push})
    assert starts == pytest.approx([8.0, 8.0 + period / 3, 8.0 + 2 * period / 3])
    assert {c.trial.push[3] for c in cells["push"] if c.trial.push} == {0.1}
    assert len(cells["slope"]) == 24 and len(cells["bumps"]) == 6
    assert [c.trial.latency_ms for c in cells["latency"]] == [0, 10, 20, 30, 40]
    assert cells["long"][0].seconds >= 120.0


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("robustness")
    res = run_suite(out_dir=out, quick=True, workers=2, progress=False)
    return out, res, (out / "robustness.json").read_text()


@pytest.mark.slow
def test_quick_suite_writes_its_files(quick):
    out, res, text = quick
    data = json.loads(text)
    assert data == json.loads(json.dumps(res.to_dict()))
    assert data["format"] == robustness.FORMAT
    assert data["settings"]["trials"] == robustness.QUICK_TRIALS
    assert list(data["factors"]) == [f.name for f in SUITE]
    for f in SUITE:
        fd = data["factors"][f.name]
        assert fd["magnitudes"] == list(f.quick)
        assert list(fd["summary"]) == list(f.variants)
        assert (out / f"{f.name}.png").stat().st_size > 1000
        for c in fd["cells"]:
            assert c["trials"] == len(c["per_trial"]) == robustness.QUICK_TRIALS
            assert 0.0 <= c["survival"] <= 1.0
            assert c["trials_up"] == sum(not t["fell"] for t in c["per_trial"])
            assert c["command"].startswith("marta walk ")
            if c["conditions"]["scene"]:
                assert (out / c["conditions"]["scene"]).is_file()
    assert set(data["factors"]["push"]["bisection"]) == {"+x", "-x", "+y", "-y"}
    assert len(data["acceptance"]) == len(robustness.ACCEPTANCE)
    page = (out / "robustness.html").read_text()
    assert "<script" not in page and "push.png" in page
    assert sorted(p.name for p in (out / "scenes").iterdir()) == [
        "bumps_5mm_s1000.xml",
        "contact_elliptic_i10.xml",
        *[f"slope_{d}_3deg.xml" for d in ("down", "left", "right", "up")],
    ]
    assert len(res.summary_lines()) == len(SUITE) + 1


@pytest.mark.slow
def test_the_worker_count_never_changes_the_result(quick):
    out, _, text = quick
    run_suite(out_dir=out, quick=True, workers=1, progress=False)
    assert (out / "robustness.json").read_text() == text


@pytest.mark.slow
def test_a_cell_is_its_recorded_walk(quick):
    """A cell's figures are exactly `marta walk` with the suite's seed and its conditions."""
    _, res, _ = quick
    cell = res.factors["latency"]["cells"][0]
    w = marta.walk(trials=2, seconds=4.0, seed=robustness.DEFAULT_SEED, latency_ms=20.0, say=None)
    assert [t["time_s"] for t in w.trials] == [t["time_s"] for t in cell["per_trial"]]
    assert [t["dx_m"] for t in w.trials] == [t["dx_m"] for t in cell["per_trial"]]


@pytest.mark.slow
def test_cli_quick_json(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["robustness", "--quick", "--factors", "latency,contact", "--out", str(out),
                 "--workers", "1", "--json"]) == 0  # fmt: skip
    d = json.loads(capsys.readouterr().out)
    assert list(d["factors"]) == ["latency", "contact"]
    assert (out / "latency.png").is_file() and (out / "robustness.html").is_file()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--factors", "push,wind"], "unknown 'wind'"),
        (["--factors", ","], "none given"),
        (["--trials", "0"], "--trials"),
        (["--seconds", "5", "--factors", "push"], "the pushes end at"),
        (["--seed", "4343"], "trained or tested with"),  # the shipped gait's choice seed
        (["no_such_gait.json"], "no_such_gait.json"),
    ],
)
def test_bad_input_exits_2_before_any_trial(tmp_path, capsys, args, message):
    out = tmp_path / "never"
    assert main(["robustness", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and err.count("\n") == 1
    assert not out.exists()


def test_unwritable_out_exits_2(tmp_path, capsys):
    f = tmp_path / "a_file"
    f.write_text("x")
    assert main(["robustness", "--quick", "--out", str(f)]) == 2
    assert main(["robustness", "--quick", "--out", str(f / "sub")]) == 2
    assert "not a" in capsys.readouterr().err


def test_api_refuses_bad_workers(tmp_path):
    with pytest.raises(MartaInputError, match="workers"):
        run_suite(out_dir=tmp_path, quick=True, workers=0, progress=False)


@pytest.mark.slow
def test_plots_and_page_redraw_from_the_json_alone(quick):
    out, _, text = quick
    (out / "slope.png").unlink()
    files = robustness.rewrite_outputs(out)
    assert files["slope"].is_file() and (out / "robustness.json").read_text() == text


@pytest.mark.slow
def test_bar_checks_each_acceptance_item_and_the_flat_floor(tmp_path, capsys):
    res = robustness.check_bar(
        None, out_dir=tmp_path / "bar", trials=1, seconds=8.5, workers=2, progress=False
    )
    items = [i["item"] for i in res.items]
    assert len(items) == len(robustness.ACCEPTANCE) + 1 and items[-1].startswith("flat floor")
    assert res.passed == all(i["passed"] for i in res.items)
    flat = res.items[-1]
    assert flat["trials"] == 1 and flat["passed"] == (
        flat["trials_up"] == 1 and flat["mean_dx_m"] >= 7.0
    )
    # The slope item pools its four directions by their worst.
    slope = res.items[0]
    assert set(slope["per_variant"]) == {"up", "down", "left", "right"}
    assert slope["survival"] == min(slope["per_variant"].values())
    doc = json.loads((tmp_path / "bar" / "bar.json").read_text())
    assert doc["format"] == "marta-bar/1" and doc["items_passed"] == sum(
        bool(i["passed"]) for i in res.items
    )
    assert (tmp_path / "bar" / "scenes" / "slope_up_3deg.xml").is_file()
    # The CLI says the same and exits 1 when the gait misses the bar.
    rc = main(["robustness", "--bar", "--trials", "1", "--seconds", "8.5", "--out",
               str(tmp_path / "cli"), "--json"])  # fmt: skip
    out = json.loads(capsys.readouterr().out)
    assert out["items"] == doc["items"] and rc == (0 if doc["passed"] else 1)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--bar", "--quick"], "drop --quick"),
        (["--bar", "--seconds", "5"], "the bar's pushes end there"),
    ],
)
def test_bar_refuses_what_it_cannot_do(tmp_path, capsys, args, message):
    assert main(["robustness", *args, "--out", str(tmp_path / "b")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "b").exists()


def test_off_bar_problem_names_the_bars_seed_and_layouts():
    from marta.robustness import BUMP_LAYOUT_SEED, DEFAULT_SEED, off_bar_problem

    assert off_bar_problem(DEFAULT_SEED + 1, [501, BUMP_LAYOUT_SEED - 1]) is None
    assert str(DEFAULT_SEED) in (off_bar_problem(DEFAULT_SEED) or "")
    assert off_bar_problem(4242, [BUMP_LAYOUT_SEED]) is not None


@pytest.mark.slow
def test_bar_stops_only_when_an_item_is_certainly_below_stop_below(tmp_path):
    def bar(name: str, workers: int, stop_below: float | None) -> robustness.BarResult:
        return robustness.check_bar(
            None, out_dir=tmp_path / name, trials=1, seconds=8.5, workers=workers,
            progress=False, stop_below=stop_below,
        )  # fmt: skip

    full = bar("full", 2, None)
    weakest = min([1.0, *(robustness.item_margin(i) for i in full.items)])
    # At the weakest margin itself it cannot stop (the bound is exact once all is walked),
    # and the walk is the same walk.
    same = bar("same", 1, weakest)
    assert same.stopped_below is None and same.items == full.items
    # Just above it, it must stop, serially or on the pool, and says so without items.
    for workers in (1, 2):
        cut = bar(f"cut{workers}", workers, weakest + 1e-9)
        assert cut.stopped_below == weakest + 1e-9 and cut.items == [] and not cut.passed
        doc = json.loads((tmp_path / f"cut{workers}" / "bar.json").read_text())
        assert doc["stopped_below"] == weakest + 1e-9 and doc["items"] == []
        assert "stopped" in cut.summary()


@pytest.mark.slow
def test_bar_cells_walked_in_parts_of_any_size_give_the_same_bar(tmp_path, monkeypatch):
    def bar(per_task: int) -> dict:
        monkeypatch.setattr(robustness, "TRIALS_PER_TASK", per_task)
        out = tmp_path / f"p{per_task}"
        robustness.check_bar(None, out_dir=out, trials=3, seconds=8.5, workers=2,
                             progress=False)  # fmt: skip
        return json.loads((out / "bar.json").read_text())

    assert bar(1) == bar(3)  # parts of 1, and whole cells (3 trials)


def test_the_weakest_bound_counts_the_trials_walked_so_far():
    grid, flat = robustness._bar_cells(0.6, 20.0, [1000])
    trials = 10
    lat = next(c for c in grid["latency"])
    up, down = {"fell": False, "dx_m": 3.0, "dy_m": 0.1}, {"fell": True, "dx_m": 1.0, "dy_m": 0.0}
    bound = robustness._weakest_bound
    assert bound(grid, flat, trials, {}) == 1.0
    # Two of the latency cell's first four trials down: at best 8 of 10 up.
    walked = {lat.key: [up, down, up, down]}
    assert bound(grid, flat, trials, walked) == pytest.approx(0.8 / robustness.SURVIVAL_BAR)
    # One flat-floor trial down of three walked: its margin is at most 9/10 up.
    assert bound(grid, flat, trials, {flat.key: [up, down, up]}) == pytest.approx(0.9)
    # All up so far: nothing known of its distance until every trial is walked.
    assert bound(grid, flat, trials, {flat.key: [up] * 9}) == 1.0
    assert bound(grid, flat, trials, {flat.key: [up] * 10}) == pytest.approx(30 / 70)


@pytest.mark.parametrize(
    "layouts", [(-1,), (robustness.BUMP_LAYOUT_SEED + 1,), (True,), (1.5,), (), (701, 701)]
)
def test_bar_refuses_bump_layouts_out_of_range(tmp_path, layouts):
    with pytest.raises(MartaInputError, match=r"bump_layouts = .* integers in \[0, 1000\]"):
        robustness.check_bar(None, out_dir=tmp_path / "b", seed=4242, bump_layouts=layouts)
    assert not (tmp_path / "b").exists()


def test_a_bump_layout_changes_only_the_bumps_scene():
    ctx = Context(0.6, 20.0, quick=False, bump_layout=777)
    t = FACTORS["bumps"].build("random bumps", 5.0, 0.0, ctx)
    assert t.scene is not None and t.scene[0] == "bumps_5mm_s777"
    bar = FACTORS["bumps"].build("random bumps", 5.0, 0.0, Context(0.6, 20.0, quick=False))
    assert bar.scene is not None and bar.scene[0] == f"bumps_5mm_s{robustness.BUMP_LAYOUT_SEED}"
    # Two layouts are two cells: a runner must walk each (it runs a key once).
    cells = [robustness.Cell("bumps", "random bumps", 0.0, 5.0, x, 20.0) for x in (t, bar)]
    assert cells[0].key != cells[1].key
    slope = FACTORS["slope"].build("down", 3.0, 0.0, ctx)
    same = FACTORS["slope"].build("down", 3.0, 0.0, Context(0.6, 20.0, quick=False))
    assert slope.scene is not None and same.scene is not None
    assert slope.scene[0] == same.scene[0] == "slope_down_3deg"


def test_item_margin_sees_the_flat_floors_fall_distance_and_drift():
    from marta.robustness import item_margin

    def flat(up: int, dx: float, ady: float | None = None) -> dict:
        d = {"trials_up": up, "trials": 10, "mean_dx_m": dx}
        return d if ady is None else d | {"mean_abs_dy_m": ady}

    assert item_margin({"survival": 0.81}) == pytest.approx(0.9)
    assert item_margin(flat(9, 8.0, 0.1)) == pytest.approx(0.9)  # one fall: all must stay up
    assert item_margin(flat(10, 7.7)) == pytest.approx(1.1)  # uncapped: the headroom counts
    assert item_margin(flat(10, 7.7, 0.1)) == pytest.approx(1.1)
    # Seed 4's harden pick on its gate: 7.23 m, but 1.16 m of drift (0.15 x 7.23 = 1.08 m)
    assert item_margin(flat(10, 7.23, 1.16)) == pytest.approx(0.15 * 7.23 / 1.16)
    assert item_margin(flat(10, 7.23, 0.0)) == pytest.approx(7.23 / 7.0)
