"""Tests of marta.recipes: staged training from a random population, resume, files."""

from __future__ import annotations

import csv
import json
from dataclasses import replace
from pathlib import Path

import pytest

from conftest import run_cli
from marta.errors import MartaInputError
from marta.recipes import (
    GATE,
    GATE_LAYOUTS,
    POLISH,
    POLISH_LAYOUTS,
    RECIPE,
    RECIPES,
    Recipe,
    Stage,
    StageOutcome,
    chosen_stage,
    gate_score,
    gate_settings,
    get_recipe,
    pick_gait,
    polish_score,
    polish_settings,
    resume_recipe,
    stage_config,
    stage_outcomes,
    stage_seed,
    start_record,
    train_recipe,
)

#: A recipe small enough for CI: MAP-Elites from random, a selection, then CMA-ES.
TINY = Recipe(
    "tiny",
    "test recipe",
    (
        Stage("explore", "from random", "ROBUST-B", "map-elites", generations=1, trials=1,
              seconds=2.0, population=6, select_top=3, select_trials=2),
        Stage("walk", "CMA-ES from the pick", "ROBUST-B", "cma", generations=1, trials=1,
              seconds=2.0, sigma0=0.05),
    ),
    bar=False,
)  # fmt: skip


def _quiet(msg: str) -> None:
    pass


def _files(root: Path) -> dict[str, str]:
    """Every result file's content, wall-clock fields dropped (they differ between runs).

    The reports' files are left out: a recipe may be run with ``report=False``.
    """
    out = {}
    for p in sorted(root.rglob("*")):
        if p.is_dir() or p.name in (".marta.lock", "status.json"):
            continue
        rel = p.relative_to(root).as_posix()
        if rel.startswith("figures/") or "/figures/" in rel:
            continue
        if p.suffix == ".csv":
            rows = list(csv.DictReader(p.open()))
            for r in rows:
                r.pop("wall_seconds", None)
            out[rel] = json.dumps(rows)
        elif p.suffix == ".json":
            d = json.loads(p.read_text())
            for key in ("created", "wall_seconds", "backend", "workers", "ray_address"):
                d.pop(key, None)
            if rel.endswith("recipe.json"):
                d.pop("versions", None)
            out[rel] = json.dumps(d, sort_keys=True).replace(str(root), "ROOT")
    return out


def test_registered_recipes_resolve_every_stage():
    for name, recipe in RECIPES.items():
        assert get_recipe(name) is recipe
        assert Recipe.from_dict(json.loads(json.dumps(recipe.to_dict()))) == recipe
        for i, st in enumerate(recipe.stages):
            cfg = stage_config(st, stage_seed(1, i), None if i == 0 else [0.5] + [0.0] * 8)
            assert cfg.experiment.name == st.experiment
        first = stage_config(recipe.stages[0], 1, None)
        # The first stage starts at random: no genome among its options.
        assert not {"x0", "initial_population"} & set(first.optimizer_options)


def test_unknown_recipe_is_one_clear_error():
    with pytest.raises(MartaInputError, match="allowed: robust, robust-qd, quick"):
        get_recipe("fast")


def test_stage_seeds_are_distinct_deterministic_and_in_range():
    seeds = {stage_seed(s, i, p) for s in (0, 1, 2**63 - 1) for i in range(4) for p in (0, 1)}
    assert len(seeds) == 24
    assert all(0 <= x < 2**63 for x in seeds)
    assert stage_seed(5, 1) == stage_seed(5, 1)


def test_a_stage_that_needs_a_start_gets_the_pick():
    pick = [0.55, 0.1, -0.1, 0.2, 0.1, 0.1, 0.2, -0.4, 0.2]
    cma = stage_config(TINY.stages[1], 3, pick)
    assert cma.optimizer_options["x0"] == pick and cma.optimizer_options["sigma0"] == 0.05
    ga = stage_config(replace(TINY.stages[1], optimizer="ga", sigma0=None), 3, pick)
    assert ga.optimizer_options["initial_population"] == [pick]
    with pytest.raises(MartaInputError, match="cannot start from a pick"):
        stage_config(TINY.stages[0], 3, pick)


@pytest.mark.slow
def test_tiny_recipe_end_to_end_from_random(tmp_path):
    res = train_recipe(TINY, tmp_path / "r", seed=4, backend="serial", progress=False, say=_quiet)
    root = tmp_path / "r"
    doc = json.loads((root / RECIPE).read_text())
    assert doc["start"]["kind"] == "uniform random"
    assert doc["stage_dirs"] == ["stages/01-explore", "stages/02-walk"]
    first_cfg = json.loads((root / "stages/01-explore/config.json").read_text())
    assert first_cfg["optimizer_options"] == {}  # no genome given: the optimizer draws
    assert first_cfg["start"]["kind"] == "uniform random"
    assert first_cfg["seed"] == stage_seed(4, 0)
    second_cfg = json.loads((root / "stages/02-walk/config.json").read_text())
    sel = json.loads((root / "stages/01-explore/selection.json").read_text())
    pick = list(sel["ranking"][0]["genome"].values())
    assert second_cfg["optimizer_options"]["x0"] == pick
    assert res.stages[0].source == "selection.json" and res.stages[0].pick == pick
    # The ranking puts the most trials up first, then the fittest.
    ranks = [(-r["trials_up"], -r["selection_fitness"]) for r in sel["ranking"]]
    assert ranks == sorted(ranks)
    best = json.loads((root / "best.json").read_text())
    assert list(best["genome"].values()) == res.stages[1].pick
    assert best["provenance"]["recipe"] == "tiny" and best["experiment"]["name"] == "ROBUST-B"
    assert json.loads((root / "status.json").read_text())["state"] == "complete"
    assert res.evaluations == (6 + 6) + 3 + 10  # MAP-Elites 2 batches, re-test, CMA-ES 1
    # Read back, the directory gives the same stage outcomes and, from them, best.json.
    recipe, seed, outs = stage_outcomes(root)
    assert recipe == TINY and seed == 4
    assert [(o.pick, o.evaluations, o.learned) for o in outs] == [
        (o.pick, o.evaluations, o.learned) for o in res.stages
    ]
    assert json.loads(json.dumps(pick_gait(recipe, seed, outs, root))) == best
    # The gait file walks.
    r = run_cli("walk", "--genome", str(root / "best.json"), "--trials", "1", "--seconds", "1",
                "--json", check=True)  # fmt: skip
    assert json.loads(r.stdout)["trials"][0]["time_s"] > 0
    # The recipe writes its report (`marta report DIR` rewrites it, with videos).
    page = (root / "report.html").read_text()
    assert "1. explore" in page and "2. walk" in page and "uniform random" in page
    assert "generation 0&#x27;s best" in page or "generation 0's best" in page
    assert (root / "stages/01-explore/report.html").is_file()
    # A stage that has not finished ends the read-back outcomes.
    (root / "stages/02-walk/status.json").write_text('{"state": "running"}')
    assert [o.name for o in stage_outcomes(root)[2]] == ["explore"]
    # A recipe.json edited by hand to drop a stage but not its directory: one clear line.
    doc["recipe"]["stages"] = doc["recipe"]["stages"][:1]
    (root / RECIPE).write_text(json.dumps(doc))
    r = run_cli("report", str(root), "--no-video")
    assert r.returncode == 2 and "stage_dirs has 2 entries for 1 stages" in r.stderr


class _StopAt:
    """A `say` that interrupts the recipe (as Ctrl-C would) at the first matching line."""

    def __init__(self, needle: str):
        self.needle = needle
        self.fired = False

    def __call__(self, msg: str) -> None:
        if not self.fired and self.needle in msg:
            self.fired = True
            raise KeyboardInterrupt


@pytest.mark.slow
@pytest.mark.parametrize(
    "needle",
    ["re-testing", "stage 2/2", "with cma"],
    ids=["before-selection", "before-stage-2", "in-stage-2"],
)
def test_interrupted_recipe_resumes_to_the_identical_result(tmp_path, needle):
    ref = tmp_path / "ref"
    train_recipe(TINY, ref, seed=9, backend="serial", progress=False, report=False, say=_quiet)
    cut = tmp_path / "cut"
    stop = _StopAt(needle)
    with pytest.raises(KeyboardInterrupt):
        train_recipe(
            TINY, cut, seed=9, backend="process", workers=2, progress=False, report=False, say=stop
        )
    assert stop.fired
    assert json.loads((cut / "status.json").read_text())["state"] == "interrupted"
    assert not (cut / "best.json").exists()
    res = resume_recipe(cut, backend="serial", progress=False, report=False, say=_quiet)
    assert res.seed == 9 and not (cut / "report.html").exists()  # report=False
    assert _files(cut) == _files(ref)


@pytest.mark.slow
def test_cli_recipe_errors_and_force(tmp_path):
    r = run_cli("train", "--recipe", "quick", "--population", "4", "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "drop --population" in r.stderr
    r = run_cli("train", "--recipe", "robust", "--seed", "7001", "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "held-out seed" in r.stderr
    assert not (tmp_path / "x").exists()
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep")
    r = run_cli("train", "--recipe", "quick", "--out", str(foreign), "--force")
    assert r.returncode == 2 and "not a marta recipe directory" in r.stderr
    assert (foreign / "notes.txt").read_text() == "keep"
    root = tmp_path / "r"
    train_recipe(TINY, root, seed=1, backend="serial", progress=False, report=False, say=_quiet)
    r = run_cli("resume", str(root), "--generations", "5")
    assert r.returncode == 2 and "recipe" in r.stderr
    r = run_cli("resume", str(root), "--json", check=True)  # complete: nothing to redo
    assert json.loads(r.stdout)["recipe"] == "tiny"
    r = run_cli("train", "--recipe", "quick", "--out", str(root))
    assert r.returncode == 2 and "marta resume" in r.stderr


@pytest.mark.slow
def test_a_stage_restarts_from_a_fresh_random_population_until_its_pick_walks(tmp_path):
    explore = replace(TINY.stages[0], max_restarts=2, restart_min_dx_m=100.0, select_by="fitness")
    recipe = replace(TINY, stages=(explore, TINY.stages[1]))
    res = train_recipe(recipe, tmp_path / "r", seed=2, backend="serial", progress=False,
                       report=False, say=_quiet)  # fmt: skip
    root = tmp_path / "r"
    dirs = sorted(p.name for p in (root / "stages").iterdir())
    assert dirs == ["01-explore", "01-explore-r1", "01-explore-r2", "02-walk"]
    seeds = [json.loads((root / "stages" / d / "config.json").read_text())["seed"] for d in dirs]
    assert seeds[:3] == [stage_seed(2, 0), stage_seed(2, 0, 0, 1), stage_seed(2, 0, 0, 2)]
    assert len(set(seeds)) == 4
    restart_cfg = json.loads((root / "stages/01-explore-r1/config.json").read_text())
    assert (
        restart_cfg["start"]["kind"] == "uniform random" and restart_cfg["optimizer_options"] == {}
    )
    assert res.stages[0].attempts == 3
    outs = stage_outcomes(root)[2]  # read back: the same attempts, the last one's pick
    assert outs[0].attempts == 3 and outs[0].pick == res.stages[0].pick and len(outs) == 2
    assert res.stages[0].evaluations == 3 * (12 + 3)
    # The criterion is never met; out of restarts, the nearest attempt's pick goes on.
    verdicts = json.loads((root / "stages/01-explore/attempts.json").read_text())
    assert [a["accepted"] for a in verdicts["attempts"]] == [False] * 3
    chosen = verdicts["chosen"]
    assert chosen == explore.nearest([_attempt_outcome(root / "stages" / d) for d in dirs[:3]])
    sel = json.loads((root / "stages" / dirs[chosen] / "selection.json").read_text())
    assert res.stages[0].pick == list(sel["ranking"][0]["genome"].values())
    fits = [r["selection_fitness"] for r in sel["ranking"]]  # select_by="fitness"
    assert fits == sorted(fits, reverse=True)
    run_cli("report", str(root), "--no-video", check=True)
    page = (root / "report.html").read_text()
    assert "1. explore (restart 2)" in page
    assert page.count("refused, restarted") == 2  # the first two attempts' picks, not the last
    assert page.count("refused, out of restarts") == 1
    assert page.count("the nearest: went on") == 1


def _attempt_outcome(path: Path):
    """An attempt's outcome as the recipe reads it (its re-test's first)."""
    from marta.recipes import StageOutcome

    sel = json.loads((path / "selection.json").read_text())
    top = sel["ranking"][0]
    rt = {k: top[k] for k in ("trials_up", "trials", "mean_dx_m")}
    return StageOutcome(0, "explore", path, list(top["genome"].values()), "selection.json",
                        1, 0.0, 0.0, rt)  # fmt: skip


def test_out_of_restarts_the_farthest_walker_that_stays_up_goes_on():
    from marta.recipes import StageOutcome

    st = replace(TINY.stages[1], max_restarts=2, restart_min_up=0.5, restart_min_dx_m=2.0,
                 restart_min_period_s=0.4)  # fmt: skip

    def out(up: int, dx: float, period: float = 0.6) -> StageOutcome:
        rt = {"trials_up": up, "trials": 10, "mean_dx_m": dx}
        return StageOutcome(1, "walk", Path("."), [period] + [0.0] * 8, "selection.json", 1,
                            0.0, 0.0, rt)  # fmt: skip

    # The second walks farthest of those that stay up; the third falls too often, the
    # first is slower: neither is nearer, whatever the order.
    assert st.nearest([out(7, 1.4), out(8, 1.9), out(4, 3.0)]) == 1
    assert st.nearest([out(4, 3.0), out(7, 1.4)]) == 1
    assert st.nearest([out(9, 1.0, 0.3), out(6, 0.8)]) == 1  # a shuffle is refused too
    assert st.nearest([out(2, 0.5), out(3, 0.9)]) == 1  # none stays up: the farthest


def test_a_later_stage_restarts_from_the_previous_stages_next_candidates(tmp_path):
    # Every explore candidate meets the explore stage's tests but the one with the shortest
    # period; the walk stage is never accepted, so it walks its starts in turn.
    explore = replace(TINY.stages[0], select_top=4, restart_min_up=0.0, restart_min_dx_m=-1e9)
    walk = replace(TINY.stages[1], population=4, seconds=1.0, select_top=1, select_trials=1,
                   max_restarts=3, restart_min_dx_m=100.0, restart_from="next")  # fmt: skip
    recipe = replace(TINY, stages=(explore, walk))
    train_recipe(
        recipe, tmp_path / "r", seed=2, backend="serial", progress=False, report=False, say=_quiet
    )
    root = tmp_path / "r"
    ranking = json.loads((root / "stages/01-explore/selection.json").read_text())["ranking"]
    genomes = [list(e["genome"].values()) for e in ranking]
    assert len({tuple(g) for g in genomes}) == 4
    walks = ["02-walk", "02-walk-r1", "02-walk-r2", "02-walk-r3"]
    cfgs = [json.loads((root / "stages" / d / "config.json").read_text()) for d in walks]
    starts = [c["optimizer_options"]["x0"][:9] for c in cfgs]
    assert starts[:3] == genomes[:3]
    assert starts[3] == genomes[3]
    assert [c["start"].get("rank") for c in cfgs] == [None, 2, 3, 4]
    assert cfgs[1]["start"]["kind"] == "previous stage's candidate"
    verdicts = json.loads((root / "stages/02-walk/attempts.json").read_text())
    assert [a["start_rank"] for a in verdicts["attempts"]] == [1, 2, 3, 4]
    assert len({c["seed"] for c in cfgs}) == 4
    run_cli("report", str(root), "--no-video", check=True)
    page = (root / "report.html").read_text()
    assert "2. walk (restart 2, from the previous stage&#x27;s candidate 3)" in page
    # A candidate the explore stage's tests refuse is skipped; once they run out, the pick.
    period = sorted(g[0] for g in genomes)
    short = replace(explore, restart_min_period_s=(period[0] + period[1]) / 2)
    shortest = min(range(4), key=lambda k: genomes[k][0])
    recipe2 = replace(recipe, stages=(short, walk))
    train_recipe(recipe2, tmp_path / "r2", seed=2, backend="serial", progress=False,
                 report=False, say=_quiet)  # fmt: skip
    cfgs2 = [json.loads((tmp_path / "r2/stages" / d / "config.json").read_text()) for d in walks]
    expect = [genomes[0]] + [g for k, g in enumerate(genomes) if k not in (0, shortest)]
    expect += [genomes[0]] * (4 - len(expect))
    assert [c["optimizer_options"]["x0"][:9] for c in cfgs2] == expect
    with pytest.raises(MartaInputError, match="restart_from = 'last'; allowed: same, next, first"):
        stage_config(replace(walk, restart_from="last"), 1, genomes[0])


def _back_to_first() -> Recipe:
    """TINY whose walk stage, never accepted, restarts ``from "first"`` once; its explore
    stage, never accepted either, restarts once per set."""
    explore = replace(TINY.stages[0], max_restarts=1, restart_min_dx_m=100.0)
    walk = replace(TINY.stages[1], population=4, seconds=1.0, select_top=1, select_trials=1,
                   max_restarts=1, restart_min_dx_m=100.0, restart_from="first")  # fmt: skip
    return replace(TINY, stages=(explore, walk))


@pytest.mark.slow
def test_a_refused_second_stage_sends_the_recipe_back_to_a_fresh_first_stage(tmp_path):
    recipe = _back_to_first()
    lines: list[str] = []
    res = train_recipe(recipe, tmp_path / "r", seed=3, backend="serial", progress=False,
                       report=False, say=lines.append)  # fmt: skip
    root = tmp_path / "r"
    stages = root / "stages"
    assert sorted(p.name for p in stages.iterdir()) == [
        "01-explore", "01-explore-r1", "01-explore-r2", "01-explore-r3", "02-walk", "02-walk-r1"
    ]  # fmt: skip
    cfg = {p.name: json.loads((p / "config.json").read_text()) for p in stages.iterdir()}
    # Every explore attempt from a fresh random population on its own seed.
    assert [cfg[f"01-explore{s}"]["seed"] for s in ("", "-r1", "-r2", "-r3")] == [
        stage_seed(3, 0, 0, a) for a in range(4)
    ]
    assert all(cfg[f"01-explore{s}"]["optimizer_options"] == {} for s in ("", "-r2"))
    explore = recipe.stages[0]
    outs = {d: _attempt_outcome(stages / d) for d in cfg if d.startswith("01-")}
    # Each set's nearest is the start of the walk attempt it was trained for.
    for walk_dir, pair in (("02-walk", ("01-explore", "01-explore-r1")),
                           ("02-walk-r1", ("01-explore-r2", "01-explore-r3"))):  # fmt: skip
        nearest = pair[explore.nearest([outs[d] for d in pair])]
        assert cfg[walk_dir]["optimizer_options"]["x0"][:9] == outs[nearest].pick
    assert cfg["02-walk-r1"]["seed"] == stage_seed(3, 1, 0, 1)
    walks = json.loads((stages / "02-walk/attempts.json").read_text())
    went_on = walks["chosen"]
    starts = [a["start_dir"] for a in walks["attempts"]]
    firsts = json.loads((stages / "01-explore/attempts.json").read_text())
    assert len(firsts["attempts"]) == 4
    assert firsts["attempts"][firsts["chosen"]]["dir"] == starts[went_on]
    # The recipe goes on from the chosen walk attempt's explore pick, at every set's cost.
    assert res.stages[0].path.name == starts[went_on]
    assert res.stages[0].attempts == 4 and res.stages[1].attempts == 2
    assert res.stages[0].evaluations == 4 * (12 + 3)
    assert any("stage 1 again from a fresh random population" in m for m in lines)
    read = stage_outcomes(root)[2]
    assert [(o.path, o.pick, o.evaluations) for o in read] == [
        (o.path, o.pick, o.evaluations) for o in res.stages
    ]
    # The report (written by the run below): where each walk attempt started, and an explore
    # pick accepted by its own tests whose walk attempt did not go on.
    easy = replace(recipe.stages[0], restart_min_dx_m=-1e9, restart_min_up=0.0)
    res2 = train_recipe(replace(recipe, stages=(easy, recipe.stages[1])), tmp_path / "e",
                        seed=3, backend="serial", progress=False, say=_quiet)  # fmt: skip
    firsts2 = json.loads((tmp_path / "e/stages/01-explore/attempts.json").read_text())
    assert [a["dir"] for a in firsts2["attempts"]] == ["01-explore", "01-explore-r1"]
    assert [a["accepted"] for a in firsts2["attempts"]] == [True, True]
    assert res2.stages[0].attempts == 2
    page = (tmp_path / "e/report.html").read_text()
    assert "2. walk (restart 1, from 01-explore-r1)" in page
    assert page.count("accepted, not kept") == 1


@pytest.mark.slow
def test_a_recipe_sent_back_to_its_first_stage_resumes_to_the_identical_result(tmp_path):
    # Interrupted inside the restarted walk attempt: the resume must read both explore sets
    # back and start that attempt from the second set's pick.
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    recipe = _back_to_first()
    train_recipe(recipe, ref, seed=3, backend="serial", progress=False, report=False, say=_quiet)
    stop = _StopAt("stage 2/2: walk, restart 1")
    with pytest.raises(KeyboardInterrupt):
        train_recipe(recipe, cut, seed=3, backend="serial", progress=False, report=False,
                     say=stop)  # fmt: skip
    assert stop.fired
    resume_recipe(cut, backend="serial", progress=False, report=False, say=_quiet)
    assert _files(cut) == _files(ref)


def test_restart_from_first_is_for_the_second_stage_after_a_plain_first(tmp_path):
    recipe = _back_to_first()
    three = replace(recipe, stages=(*recipe.stages, replace(recipe.stages[1], name="more")))
    gated = replace(recipe, stages=(replace(recipe.stages[0], gate=True), recipe.stages[1]))
    for bad in (three, gated):
        with pytest.raises(MartaInputError, match="restart_from = 'first' is allowed for the "
                           "second stage only"):  # fmt: skip
            train_recipe(bad, tmp_path / "x", seed=3, backend="serial", progress=False,
                         report=False, say=_quiet)  # fmt: skip
        assert not (tmp_path / "x").exists()


def test_accepts_needs_a_walking_retest():
    st = replace(TINY.stages[0], max_restarts=1, restart_min_up=0.5, restart_min_dx_m=0.5)
    from marta.recipes import StageOutcome

    def out(up: int, dx: float, period: float = 0.6) -> StageOutcome:
        rt = {"trials_up": up, "trials": 4, "mean_dx_m": dx, "mean_time_s": 1.0}
        pick = [period] + [0.0] * 8  # T is the first gene
        return StageOutcome(0, "explore", Path("."), pick, "selection.json", 1, 0.0, 0.0, rt)

    assert st.accepts(out(2, 0.5)) and not st.accepts(out(1, 2.0)) and not st.accepts(out(4, 0.4))
    assert TINY.stages[0].accepts(out(0, 0.0))  # no restarts allowed: anything goes on
    # A shuffle that walks is refused where a least period is asked for (robust's explore).
    short = replace(st, restart_min_period_s=0.4)
    assert st.accepts(out(4, 1.3, 0.25)) and not short.accepts(out(4, 1.3, 0.25))
    assert short.accepts(out(4, 1.3, 0.4))
    # A gene outside its allowed range is refused the same way.
    bent = replace(st, restart_genes={"O_knP": (-1.0, -0.3)})
    straight, crouched = out(4, 1.3), out(4, 1.3)
    crouched.pick[7] = -0.5  # O_knP, the knee pitch offset
    assert bent.accepts(crouched) and not bent.accepts(straight) and st.accepts(straight)
    assert bent.refusal(straight) == "O_knP 0.000 outside [-1, -0.3]" and not bent.refusal(crouched)
    assert (
        short.refusal(out(1, 0.2, 0.25)) == "up in 1/4 < 0.5; dx 0.20 m < 0.5 m; T 0.25 s < 0.4 s"
    )
    assert Stage.from_dict(bent.to_dict()) == bent
    bad_ranges = (
        ({"O_kn": (-1.0, 0.0)}, "names 'O_kn'; allowed: T, "),
        ({"O_knP": (0.0, -1.0)}, r"= \[0.0, -1.0\]; allowed: \[low, high\]"),
    )
    for bad, msg in bad_ranges:
        with pytest.raises(MartaInputError, match=msg):
            stage_config(replace(st, restart_genes=bad), 1, None)
    robust_explore = get_recipe("robust").stages[0]
    # No period under 0.58 s: seeds 16, 17 and 19's slow basins, seed 20's latency (RESULTS §35).
    assert robust_explore.restart_min_period_s == 0.58
    # Bent knees (RESULTS §24), and no period over 0.7 s: a slow basin's sign (RESULTS §33).
    assert robust_explore.restart_genes == {"O_knP": (-1.0, -0.3), "T": (0.0, 0.7)}
    slow = out(4, 1.3)
    slow.pick[0], slow.pick[7] = 0.766, -0.95  # seed 7's explore pick: T [s], O_knP [rad]
    assert robust_explore.refusal(slow) == "T 0.766 outside [0, 0.7]"
    slow.pick[0] = 0.65  # seed 4's accepted pick's period
    assert not robust_explore.refusal(slow)
    slow.pick[0] = 0.42  # seed 20's explore pick: a fast walk that 20 ms of latency fells
    assert robust_explore.refusal(slow) == "T 0.42 s < 0.58 s"
    slow.pick[0] = 0.590  # seed 2's
    assert not robust_explore.refusal(slow)
    assert Stage.from_dict(robust_explore.to_dict()) == robust_explore


def test_a_stage_learns_balance_gains_and_later_stages_keep_them(tmp_path):
    learn = replace(TINY.stages[1], name="learn", learn=("kp_pitch", "waist_pitch_kp"))
    after = replace(TINY.stages[1], name="after", select_top=2, select_trials=1)
    recipe = replace(TINY, stages=(TINY.stages[0], replace(learn, select_top=3, select_trials=1),
                                   after))  # fmt: skip
    root = tmp_path / "r"
    res = train_recipe(
        recipe, root, seed=5, backend="serial", progress=False, report=False, say=_quiet
    )
    cfg2 = json.loads((root / "stages/02-learn/config.json").read_text())
    x0 = cfg2["optimizer_options"]["x0"]
    assert len(x0) == 11 and cfg2["experiment"]["learn"] == ["kp_pitch", "waist_pitch_kp"]
    with (root / "stages/02-learn/evaluations.csv").open() as f:
        header = next(csv.reader(f))
    assert header[11:13] == ["kp_pitch", "waist_pitch_kp"]
    sel = json.loads((root / "stages/02-learn/selection.json").read_text())
    learned = sel["ranking"][0]["learned"]
    assert res.stages[1].learned == learned and len(sel["ranking"][0]["genome"]) == 9
    # The next stage walks with the learned gains but searches the nine genes only.
    cfg3 = json.loads((root / "stages/03-after/config.json").read_text())
    assert len(cfg3["optimizer_options"]["x0"]) == 9 and "learn" not in cfg3["experiment"]
    assert cfg3["experiment"]["controller"]["balance"]["kp_pitch"] == learned["kp_pitch"]
    assert (
        cfg3["experiment"]["controller"]["waist"]["gains"]["waist_pitch"][0]
        == (learned["waist_pitch_kp"])
    )
    best = json.loads((root / "best.json").read_text())
    assert best["learned"] == learned
    assert best["experiment"]["controller"]["balance"]["kp_pitch"] == learned["kp_pitch"]


def test_a_scan_walks_every_start_value_and_the_fittest_starts_the_stage(tmp_path):
    tune = replace(TINY.stages[1], name="tune", experiment="ROBUST-N", learn=("swing",),
                   scan={"swing_lift": (0.0, 0.05, 0.1)}, scan_trials=2, select_top=2,
                   select_trials=1)  # fmt: skip
    recipe = replace(TINY, stages=(TINY.stages[0], tune))
    root = tmp_path / "r"
    res = train_recipe(recipe, root, seed=6, backend="serial", progress=False, say=_quiet)
    scan = json.loads((root / "stages/02-tune/scan.json").read_text())
    assert [c["values"] for c in scan["candidates"]] == [
        {"swing_lift": v} for v in (0.0, 0.05, 0.1)
    ]
    assert scan["trials"] == 2 and scan["fitness_name"] == "FF5"
    assert scan["seed"] == stage_seed(6, 1, 2)
    fits = [c["fitness"] for c in scan["candidates"]]
    assert scan["chosen"] == scan["candidates"][fits.index(max(fits))]["values"]
    cfg = json.loads((root / "stages/02-tune/config.json").read_text())
    # The search starts from the chosen lift (the last of x0; swing = swing_lift, swing_toe).
    names = cfg["experiment"]["learn"]
    assert (
        cfg["optimizer_options"]["x0"][9 + names.index("swing_lift")]
        == (scan["chosen"]["swing_lift"])
    )
    assert cfg["start"]["scan"] == scan["chosen"]
    # Its evaluations count in the stage's cost.
    n_run = len(list(csv.DictReader((root / "stages/02-tune/evaluations.csv").open())))
    assert res.stages[1].evaluations == n_run + 3 + 2  # training, scan, re-test
    page = (root / "report.html").read_text()  # the report shows the scan and its cost
    assert "scanned 3 starts; started from swing_lift" in page
    assert f'<td class="num">{n_run + 3 + 2}</td>' in page
    # Resumed from before the run, the scan is walked again to the same start.
    again = tmp_path / "again"
    stop = _StopAt("with cma")
    with pytest.raises(KeyboardInterrupt):
        train_recipe(
            recipe, again, seed=6, backend="serial", progress=False, report=False, say=stop
        )
    resume_recipe(again, backend="serial", progress=False, report=False, say=_quiet)
    assert _files(again) == _files(root)


def test_a_scan_must_name_learned_gains_and_follow_a_pick():
    tune = replace(TINY.stages[1], experiment="ROBUST-N", learn=("swing",))
    with pytest.raises(MartaInputError, match="scan names 'kp_pitch'.*allowed: swing_lift"):
        stage_config(replace(tune, scan={"kp_pitch": (1.0,)}), 1, [0.0] * 9)
    with pytest.raises(MartaInputError, match="scan needs a previous stage's pick"):
        stage_config(replace(tune, scan={"swing_lift": (0.1,)}), 1, None)
    st = replace(tune, scan={"swing_lift": (0.0, 0.1)}, scan_trials=4)
    assert Stage.from_dict(json.loads(json.dumps(st.to_dict()))) == st


def _gate_doc(passed: int, flat_dx: float = 3.0) -> dict:
    """A gate's content with `passed` of its five survival items passed, and the flat's."""
    items = [{"item": f"i{k}", "survival": 1.0 if k < passed else 0.5, "passed": k < passed,
              "per_variant": {}} for k in range(5)]  # fmt: skip
    items.append({"item": "flat", "trials_up": 1, "trials": 1, "mean_dx_m": flat_dx,
                  "passed": False})  # fmt: skip
    return {"items": items, "passed": False, "items_passed": passed}


def test_the_chosen_stage_is_the_first_gated_pass_else_the_gate_that_came_nearest():
    def out(k: int, gate: dict | None) -> StageOutcome:
        return StageOutcome(k, f"s{k}", Path(f"s{k}"), [0.5] * 9, "best.json", 1, 1.0, 0.0,
                            gate=gate)  # fmt: skip

    assert chosen_stage([out(0, None), out(1, None)]) == 1  # ungated: the last
    near = [out(0, None), out(1, _gate_doc(4)), out(2, _gate_doc(3)), out(3, None)]
    assert chosen_stage(near) == 1  # more items passed beats a later stage
    tie = [out(0, _gate_doc(4, flat_dx=1.0)), out(1, _gate_doc(4, flat_dx=5.0))]
    assert chosen_stage(tie) == 1  # then the margin (the flat floor's distance here)
    same = [out(0, _gate_doc(4)), out(1, _gate_doc(4))]
    assert chosen_stage(same) == 1  # then the later stage
    passed = {**_gate_doc(6), "passed": True}
    assert chosen_stage([out(0, _gate_doc(5)), out(1, passed), out(2, passed)]) == 1


def test_gate_settings_are_off_the_bar_and_one_per_recipe_seed():
    from marta.robustness import BUMP_LAYOUT_SEED, off_bar_problem

    for seed in (0, 1, 2, 3, 299, 300, 2**63 - 1):
        trial_seed, layouts = gate_settings(seed)
        assert off_bar_problem(trial_seed, layouts) is None and len(set(layouts)) == 3
        for layout in layouts:
            assert layout in GATE_LAYOUTS and layout < BUMP_LAYOUT_SEED
            assert layout not in range(500, 700)  # training's, the probes'
    assert not set(gate_settings(1)[1]) & set(gate_settings(2)[1])
    assert gate_settings(1) == gate_settings(1) and gate_settings(1) != gate_settings(2)


class _FakeBar:
    """`check_bar` stand-in: passes for the gaits whose first gene is in `passing`."""

    def __init__(self, passing: set[float]):
        self.passing, self.calls = passing, []

    def __call__(self, gait, *, out_dir, trials, seed, workers, progress, bump_layouts,
                 stop_below=None):  # fmt: skip
        from marta.robustness import BarResult

        self.calls.append((float(gait.genome[0]), seed, bump_layouts))
        ok = float(gait.genome[0]) in self.passing
        items = [{"item": "slope", "survival": 1.0 if ok else 0.0, "passed": ok,
                  "per_variant": {}}]  # fmt: skip
        return BarResult(items, ok, {"seed": seed, "trials": trials}, Path(out_dir))


@pytest.mark.slow
def test_a_gated_recipe_ends_at_the_first_pick_that_passes_its_gate(tmp_path, monkeypatch):
    from marta import robustness

    gated = replace(TINY, stages=tuple(replace(s, gate=True) for s in TINY.stages))
    fake = _FakeBar(set())
    monkeypatch.setattr(robustness, "check_bar", fake)
    res = train_recipe(gated, tmp_path / "all", seed=4, backend="serial", progress=False,
                       report=False, say=_quiet)  # fmt: skip
    # No pick passed: both stages ran, each gated once on the same off-bar trials.
    assert [c[1:] for c in fake.calls] == [gate_settings(4)] * 2
    assert [o.gate is not None for o in res.stages] == [True, True]
    assert res.chosen == 1  # a tie (none passed, same margin): the later stage
    # Now let the explore pick pass: the walk stage never runs, and its pick is the gait.
    first = res.stages[0].pick[0]
    fake = _FakeBar({first})
    monkeypatch.setattr(robustness, "check_bar", fake)
    lines: list[str] = []
    root = tmp_path / "stop"
    res = train_recipe(
        gated, root, seed=4, backend="serial", progress=False, report=False, say=lines.append
    )
    assert len(fake.calls) == 1 and [o.name for o in res.stages] == ["explore"]
    assert not (root / "stages/02-walk").exists()
    assert any("1 later stages are skipped" in m for m in lines)
    best = json.loads((root / "best.json").read_text())
    assert list(best["genome"].values()) == res.stages[0].pick
    assert best["provenance"]["chosen"] == "explore"
    assert best["provenance"]["stages"][0]["gate_passed"] is True
    gate = json.loads((root / "stages/01-explore" / GATE).read_text())
    assert gate["passed"] and gate["settings"]["seed"] == gate_settings(4)[0]
    # Read back and resumed, the directory says the same and walks no gate again.
    recipe, seed, outs = stage_outcomes(root)
    assert [o.name for o in outs] == ["explore"] and outs[0].gate == gate
    again = resume_recipe(root, backend="serial", progress=False, report=False, say=_quiet)
    assert len(fake.calls) == 1 and again.chosen == 0 and again.best == res.best
    run_cli("report", str(root), "--no-video", check=True)
    assert "gate (bar items)" in (root / "report.html").read_text()


@pytest.mark.slow
def test_a_gate_over_several_candidates_picks_the_first_that_passes(tmp_path, monkeypatch):
    from marta import robustness

    # The explore stage re-tests 3 candidates; its gate walks them in ranking order.
    gated = replace(TINY, stages=(replace(TINY.stages[0], gate=True, gate_top=3),
                                  replace(TINY.stages[1], gate=True)))  # fmt: skip
    fake = _FakeBar(set())
    monkeypatch.setattr(robustness, "check_bar", fake)
    root = tmp_path / "none"
    res = train_recipe(
        gated, root, seed=4, backend="serial", progress=False, report=False, say=_quiet
    )
    ranking = json.loads((root / "stages/01-explore/selection.json").read_text())["ranking"]
    genes = [list(r["genome"].values()) for r in ranking]
    assert len(genes) == 3 and len({g[0] for g in genes}) == 3
    # None passed: all three walked, then the walk stage's one (it has no re-test).
    assert [c[0] for c in fake.calls] == [g[0] for g in genes] + [res.stages[1].pick[0]]
    gate = res.stages[0].gate
    assert gate["candidate"] == 0 and [c["rank"] for c in gate["candidates"]] == [0, 1, 2]
    assert res.stages[0].pick == genes[0]  # a three-way tie: the re-test's first
    # Let the second candidate pass: the third is not walked, the second is the pick, the
    # recipe ends there, and the directory reads back (and resumes) to the same.
    fake = _FakeBar({genes[1][0]})
    monkeypatch.setattr(robustness, "check_bar", fake)
    root = tmp_path / "second"
    res = train_recipe(
        gated, root, seed=4, backend="serial", progress=False, report=False, say=_quiet
    )
    assert [c[0] for c in fake.calls] == [genes[0][0], genes[1][0]]
    assert [o.name for o in res.stages] == ["explore"] and res.stages[0].pick == genes[1]
    assert res.stages[0].retest["trials_up"] == ranking[1]["trials_up"]
    gate = json.loads((root / "stages/01-explore" / GATE).read_text())
    assert gate["passed"] and gate["candidate"] == 1 and len(gate["candidates"]) == 2
    best = json.loads((root / "best.json").read_text())
    assert list(best["genome"].values()) == genes[1]
    _, _, outs = stage_outcomes(root)
    assert outs[0].pick == genes[1] and outs[0].gate == gate
    # A gate cut short keeps each candidate's walk: resumed, it walks only the rest.
    (root / "stages/01-explore" / GATE).unlink()
    (root / "stages/01-explore/gate/c01.json").unlink()
    (root / "best.json").unlink()
    again = resume_recipe(root, backend="serial", progress=False, say=_quiet)
    assert [c[0] for c in fake.calls] == [genes[0][0], genes[1][0], genes[1][0]]
    assert again.best == res.best
    html = (root / "report.html").read_text()
    assert "candidate 2 of 2 walked" in html and f"{ranking[1]['trials_up']}/2 up" in html


def test_a_gated_recipe_refuses_bad_gate_top_before_anything_runs(tmp_path):
    for top in (0, 4, 1.5):
        bad = replace(TINY, stages=(replace(TINY.stages[0], gate=True, gate_top=top),
                                    TINY.stages[1]))  # fmt: skip
        with pytest.raises(MartaInputError, match=r"stage explore: gate_top = .*allowed: 1-3"):
            train_recipe(bad, tmp_path / "r", seed=1, progress=False, report=False, say=_quiet)
        assert not (tmp_path / "r").exists()


class _KdBar:
    """`check_bar` stand-in that passes only for twice the first kd_roll it walks."""

    def __init__(self):
        self.calls: list[tuple[float, int]] = []
        self.stops: list[float | None] = []

    def __call__(self, gait, *, out_dir, trials, seed, workers, progress, bump_layouts,
                 stop_below=None):  # fmt: skip
        from marta.robustness import SURVIVAL_BAR, BarResult

        kd = gait.experiment.controller.balance.kd_roll
        self.calls.append((kd, seed))
        self.stops.append(stop_below)
        ok = abs(kd - 2.0 * self.calls[0][0]) < 1e-12
        survival = 1.0 if ok else 0.5
        settings = {"seed": seed, "trials": trials}
        if stop_below is not None and min(1.0, survival / SURVIVAL_BAR) < stop_below:
            return BarResult([], False, settings, Path(out_dir), stopped_below=stop_below)
        items = [{"item": "bumps", "survival": survival, "passed": ok, "per_variant": {}}]
        return BarResult(items, ok, settings, Path(out_dir))


#: TINY with a walk stage that learns the balance gains, re-tests two and polishes kd_roll.
POLISHED = replace(TINY, stages=(TINY.stages[0], replace(
    TINY.stages[1], learn=("balance",), select_top=2, select_trials=1, gate=True,
    polish={"kd_roll": (1.0, 2.0, 3.0)}, polish_trials=2)))  # fmt: skip


@pytest.mark.slow
def test_polish_walks_each_multiplier_and_hands_the_best_gains_to_the_gate(tmp_path, monkeypatch):
    from marta import robustness

    fake = _KdBar()
    monkeypatch.setattr(robustness, "check_bar", fake)
    root = tmp_path / "r"
    res = train_recipe(
        POLISHED, root, seed=6, backend="serial", progress=False, report=False, say=_quiet
    )
    base = fake.calls[0][0]
    pseed, gseed = polish_settings(6, 1)[0], gate_settings(6)[0]
    # Three combinations on the polish's trials (unchanged first), then the gate on its own.
    assert fake.calls == [(base, pseed), (2 * base, pseed), (3 * base, pseed), (2 * base, gseed)]
    # Each walk after the first may stop below the best weakest margin so far; the third's
    # bumps (0.5 / 0.9) is below the second's (capped at 1), so it stops, and is not chosen.
    assert fake.stops == [None, pytest.approx(0.5 / 0.9), 1.0, None]
    polish = json.loads((root / "stages/02-walk" / POLISH).read_text())
    assert polish["chosen"] == 1 and polish["trials"] == 2
    assert [bool(c.get("pruned")) for c in polish["combinations"]] == [False, False, True]
    assert polish["combinations"][2]["weakest_below"] == 1.0
    assert [c["multipliers"]["kd_roll"] for c in polish["combinations"]] == [1.0, 2.0, 3.0]
    assert res.stages[1].polish == {"kd_roll": 2.0} and res.stages[1].gate["passed"]
    best = json.loads((root / "best.json").read_text())
    assert best["learned"]["kd_roll"] == 2 * base
    assert best["experiment"]["controller"]["balance"]["kd_roll"] == 2 * base
    assert best["provenance"]["stages"][1]["polish"] == {"kd_roll": 2.0}
    _, _, outs = stage_outcomes(root)
    assert outs[1].learned == res.stages[1].learned and outs[1].polish == {"kd_roll": 2.0}
    # Cut short after its second combination, the polish walks only the third on resume.
    for f in (
        "stages/02-walk/polish.json",
        "stages/02-walk/polish/v02.json",
        "stages/02-walk/gate.json",
        "stages/02-walk/gate/c00.json",
        "best.json",
    ):
        (root / f).unlink()  # fmt: skip
    n = len(fake.calls)
    again = resume_recipe(root, backend="serial", progress=False, say=_quiet)
    assert fake.calls[n:] == [(3 * base, pseed), (2 * base, gseed)] and again.best == res.best
    assert fake.stops[n:] == [1.0, None]  # the resumed polish knows the best walked so far
    page = (root / "report.html").read_text()
    assert "polished: 3 combinations on the bar&#x27;s items, 1 stopped once" in page


def _one_item_bar(item: str, ok: bool, seed: int, trials: int, out_dir):
    """A `BarResult` of one item: survival 1 and passed, or 0.5 and failed."""
    from marta.robustness import BarResult

    items = [{"item": item, "survival": 1.0 if ok else 0.5, "passed": ok, "per_variant": {}}]
    return BarResult(items, ok, {"seed": seed, "trials": trials}, Path(out_dir))


class _TerrainBar(_KdBar):
    """`check_bar` stand-in that passes only with the terrain adaptation at 0.3 and kd_roll x1."""

    def __call__(self, gait, *, out_dir, trials, seed, workers, progress, bump_layouts,
                 stop_below=None):  # fmt: skip

        b = gait.experiment.controller.balance
        self.calls.append((b.kd_roll, b.terrain_pitch, b.terrain_roll))
        ok = (b.terrain_pitch, b.terrain_roll) == (0.3, 0.3) and len(self.calls) in (2, 5)
        return _one_item_bar("bumps", ok, seed, trials, out_dir)


@pytest.mark.slow
def test_polish_values_set_a_gain_the_stage_does_not_learn(tmp_path, monkeypatch):
    from marta import robustness

    fake = _TerrainBar()
    monkeypatch.setattr(robustness, "check_bar", fake)
    stage = replace(POLISHED.stages[1], polish={"kd_roll": (1.0, 2.0)},
                    polish_values={"terrain": (0.0, 0.3)})  # fmt: skip
    assert Stage.from_dict(json.loads(json.dumps(stage.to_dict()))) == stage
    root = tmp_path / "r"
    res = train_recipe(replace(POLISHED, stages=(POLISHED.stages[0], stage)), root, seed=6,
                       backend="serial", progress=False, say=_quiet)  # fmt: skip
    kd = fake.calls[0][0]
    # Unchanged first (kd_roll x1, terrain off), then the grid in order; then the gate.
    assert fake.calls == [(kd, 0.0, 0.0), (kd, 0.3, 0.3), (2 * kd, 0.0, 0.0),
                          (2 * kd, 0.3, 0.3), (kd, 0.3, 0.3)]  # fmt: skip
    polish = json.loads((root / "stages/02-walk" / POLISH).read_text())
    assert polish["chosen"] == 1 and polish["combinations"][1]["set"] == {"terrain": 0.3}
    assert res.stages[1].polish == {"kd_roll": 1.0, "terrain": 0.3}
    best = json.loads((root / "best.json").read_text())
    assert best["learned"]["terrain_pitch"] == best["learned"]["terrain_roll"] == 0.3
    assert best["experiment"]["controller"]["balance"]["terrain_roll"] == 0.3
    assert "terrain_pitch" not in best["experiment"]["learn"]  # set, not learned
    page = (root / "report.html").read_text()
    assert "kept kd_roll ×1, terrain 0.3" in page


class _SetTerrainBar(_KdBar):
    """`check_bar` stand-in that passes only with kd_roll x1, whatever the terrain gains."""

    def __call__(self, gait, *, out_dir, trials, seed, workers, progress, bump_layouts,
                 stop_below=None):  # fmt: skip
        b = gait.experiment.controller.balance
        self.calls.append((b.kd_roll, b.terrain_pitch, b.terrain_roll))
        return _one_item_bar("bumps", b.kd_roll == self.calls[0][0], seed, trials, out_dir)


@pytest.mark.slow
def test_a_single_polish_value_sets_the_gain_in_every_combination(tmp_path, monkeypatch):
    from marta import robustness

    fake = _SetTerrainBar()
    monkeypatch.setattr(robustness, "check_bar", fake)
    # Not the experiment's own (0): the pick itself is never walked, terrain 0.3 always is.
    stage = replace(POLISHED.stages[1], polish={"kd_roll": (1.0, 2.0)},
                    polish_values={"terrain": (0.3,)})  # fmt: skip
    root = tmp_path / "r"
    res = train_recipe(replace(POLISHED, stages=(POLISHED.stages[0], stage)), root, seed=6,
                       backend="serial", progress=False, report=False, say=_quiet)  # fmt: skip
    kd = fake.calls[0][0]
    assert fake.calls == [(kd, 0.3, 0.3), (2 * kd, 0.3, 0.3), (kd, 0.3, 0.3)]  # then the gate
    polish = json.loads((root / "stages/02-walk" / POLISH).read_text())
    assert [c["set"] for c in polish["combinations"]] == [{"terrain": 0.3}] * 2
    assert polish["chosen"] == 0 and res.stages[1].polish == {"kd_roll": 1.0, "terrain": 0.3}
    best = json.loads((root / "best.json").read_text())
    assert best["learned"]["terrain_pitch"] == best["learned"]["terrain_roll"] == 0.3


class _FreshTrialsBar(_KdBar):
    """`check_bar` stand-in: on the polish's trials both kd_roll x1 (survival 0.9) and x2 (1.0)
    pass; on the gate's, only x1 does (x2: 0.5), as seed 4's two 6/6 polish combinations."""

    def __call__(self, gait, *, out_dir, trials, seed, workers, progress, bump_layouts,
                 stop_below=None):  # fmt: skip
        from marta.robustness import SURVIVAL_BAR, BarResult

        kd = gait.experiment.controller.balance.kd_roll
        gate = Path(out_dir).parent.name == "gate"
        self.calls.append((kd, "gate" if gate else "polish"))
        doubled = abs(kd - 2.0 * self.calls[0][0]) < 1e-12
        survival = (0.5 if gate else 1.0) if doubled else 0.9
        items = [{"item": "bumps", "survival": survival, "passed": survival >= SURVIVAL_BAR,
                  "per_variant": {}}]  # fmt: skip
        return BarResult(items, items[0]["passed"], {"seed": seed, "trials": trials},
                         Path(out_dir))  # fmt: skip


@pytest.mark.slow
def test_a_polished_pick_that_fails_its_gate_hands_the_gate_the_next_passing_combination(
    tmp_path, monkeypatch
):
    from marta import robustness

    fake = _FreshTrialsBar()
    monkeypatch.setattr(robustness, "check_bar", fake)
    stage = replace(POLISHED.stages[1], polish={"kd_roll": (1.0, 2.0, 3.0)}, gate_top=2)
    root = tmp_path / "r"
    res = train_recipe(replace(POLISHED, stages=(POLISHED.stages[0], stage)), root, seed=6,
                       backend="serial", progress=False, say=_quiet)  # fmt: skip
    kd = fake.calls[0][0]
    # x2 has the most headroom on the polish's trials and is its choice; it fails the gate,
    # so x1 (the other that passed every item there) walks it next; x3 (failed) never does.
    assert fake.calls == [(kd, "polish"), (2 * kd, "polish"), (3 * kd, "polish"),
                          (2 * kd, "gate"), (kd, "gate")]  # fmt: skip
    walk = root / "stages/02-walk"
    assert json.loads((walk / POLISH).read_text())["chosen"] == 1  # the polish's own choice
    gate = json.loads((walk / GATE).read_text())
    assert gate["passed"] and gate["polish_choice"] == 0 and gate["candidate"] == 0
    assert [c["combination"] for c in gate["candidates"]] == [1, 0]
    assert res.stages[1].polish == {"kd_roll": 1.0} and res.stages[1].gate["passed"]
    best = json.loads((root / "best.json").read_text())
    assert best["learned"]["kd_roll"] == kd
    assert (
        "kept kd_roll ×1; the polish&#x27;s first choice failed its gate"
        in (root / "report.html").read_text()
    )
    # Read back, the outcome is the same (the combination the gate kept).
    assert stage_outcomes(root)[2][1].polish == {"kd_roll": 1.0}
    # With gate_top 1 the gate walks the polish's choice only, as before.
    fake1 = _FreshTrialsBar()
    monkeypatch.setattr(robustness, "check_bar", fake1)
    one = train_recipe(POLISHED, tmp_path / "one", seed=6, backend="serial", progress=False,
                       report=False, say=_quiet)  # fmt: skip
    assert [c for c in fake1.calls if c[1] == "gate"] == [(2 * kd, "gate")]
    assert "polish_choice" not in json.loads((tmp_path / "one/stages/02-walk" / GATE).read_text())
    assert one.stages[1].polish == {"kd_roll": 2.0}


class _ScoreBar(_KdBar):
    """`check_bar` stand-in: bumps survival 0.5, +0.2 with the terrain adaptation on, +0.25
    with twice the first kd_roll; it passes at 0.9 and stops below `stop_below` as the real."""

    def __call__(self, gait, *, out_dir, trials, seed, workers, progress, bump_layouts,
                 stop_below=None):  # fmt: skip
        from marta.robustness import SURVIVAL_BAR, BarResult

        b = gait.experiment.controller.balance
        self.calls.append((b.kd_roll, b.terrain_pitch))
        self.stops.append(stop_below)
        kd0 = self.calls[0][0]
        survival = 0.5 + 0.2 * (b.terrain_pitch == 0.3) + 0.25 * (abs(b.kd_roll - 2 * kd0) < 1e-12)
        settings = {"seed": seed, "trials": trials}
        if stop_below is not None and min(1.0, survival / SURVIVAL_BAR) < stop_below:
            return BarResult([], False, settings, Path(out_dir), stopped_below=stop_below)
        ok = survival >= SURVIVAL_BAR
        items = [{"item": "bumps", "survival": survival, "passed": ok, "per_variant": {}}]
        return BarResult(items, ok, settings, Path(out_dir))


@pytest.mark.slow
def test_coordinate_polish_walks_one_dimension_at_a_time_from_the_best_so_far(
    tmp_path, monkeypatch
):
    from marta import robustness

    fake = _ScoreBar()
    monkeypatch.setattr(robustness, "check_bar", fake)
    stage = replace(POLISHED.stages[1], polish={"kd_roll": (1.0, 2.0, 3.0)},
                    polish_values={"terrain": (0.0, 0.3)}, polish_search="coordinate")  # fmt: skip
    assert Stage.from_dict(json.loads(json.dumps(stage.to_dict()))) == stage
    assert "polish_search" not in POLISHED.stages[1].to_dict()  # old recipe.json files
    root = tmp_path / "r"
    res = train_recipe(replace(POLISHED, stages=(POLISHED.stages[0], stage)), root, seed=6,
                       backend="serial", progress=False, report=False, say=_quiet)  # fmt: skip
    kd = fake.calls[0][0]
    # Unchanged; the set dimension (terrain 0.3 is better, kept); then kd_roll's other two
    # with it: 4 walks, not 6; then the gate on the chosen one.
    assert fake.calls == [(kd, 0.0), (kd, 0.3), (2 * kd, 0.3), (3 * kd, 0.3), (2 * kd, 0.3)]
    polish = json.loads((root / "stages/02-walk" / POLISH).read_text())
    assert polish["chosen"] == 2 and len(polish["combinations"]) == 4
    assert polish["combinations"][3].get("pruned")  # 0.7 below the best weakest, 0.95 / 0.9
    assert res.stages[1].polish == {"kd_roll": 2.0, "terrain": 0.3}
    # Resumed with the polish cut short after its second walk, it takes the same path.
    for f in ("polish.json", "polish/v02.json", "polish/v03.json", "gate.json",
              "gate/c00.json"):  # fmt: skip
        (root / "stages/02-walk" / f).unlink()
    (root / "best.json").unlink()
    n = len(fake.calls)
    again = resume_recipe(root, backend="serial", progress=False, say=_quiet)
    assert fake.calls[n:] == [(2 * kd, 0.3), (3 * kd, 0.3), (2 * kd, 0.3)]
    assert again.best == res.best
    with pytest.raises(MartaInputError, match="polish_search = 'random'; allowed: grid, coord"):
        bad = replace(stage, polish_search="random")
        train_recipe(replace(POLISHED, stages=(POLISHED.stages[0], bad)), tmp_path / "x",
                     seed=1, progress=False, report=False, say=_quiet)  # fmt: skip


class _PeriodBar(_KdBar):
    """`check_bar` stand-in that passes only for 0.9 of the first gait period it walks."""

    def __call__(self, gait, *, out_dir, trials, seed, workers, progress, bump_layouts,
                 stop_below=None):  # fmt: skip

        self.calls.append((float(gait.genome[0]), seed))  # T, the first gene [s]
        ok = abs(self.calls[-1][0] - 0.9 * self.calls[0][0]) < 1e-12
        return _one_item_bar("flat", ok, seed, trials, out_dir)


@pytest.mark.slow
def test_polish_multiplies_a_tfs_gene_and_the_gait_keeps_it(tmp_path, monkeypatch):
    from marta import robustness

    fake = _PeriodBar()
    monkeypatch.setattr(robustness, "check_bar", fake)
    stage = replace(POLISHED.stages[1], polish={"T": (1.0, 0.9)})
    root = tmp_path / "r"
    res = train_recipe(replace(POLISHED, stages=(POLISHED.stages[0], stage)), root, seed=6,
                       backend="serial", progress=False, report=False, say=_quiet)  # fmt: skip
    t0, pseed, gseed = fake.calls[0][0], polish_settings(6, 1)[0], gate_settings(6)[0]
    assert fake.calls == [(t0, pseed), (0.9 * t0, pseed), (0.9 * t0, gseed)]  # then the gate
    polish = json.loads((root / "stages/02-walk" / POLISH).read_text())
    assert polish["chosen"] == 1 and polish["combinations"][1]["genes"] == {"T": 0.9 * t0}
    assert polish["combinations"][0]["genes"] == {"T": t0}  # x1: the pick's own
    assert res.stages[1].polish == {"T": 0.9} and res.stages[1].gate["passed"]
    best = json.loads((root / "best.json").read_text())
    assert best["genome"]["T"] == 0.9 * t0
    _, _, outs = stage_outcomes(root)  # read back from the files, the same pick
    assert outs[1].pick == res.stages[1].pick and outs[1].pick[0] == 0.9 * t0


def test_a_polished_gene_stays_in_the_genomes_bounds():
    from marta.control.tfs import LOWER, UPPER
    from marta.recipes import _polish_genes

    pick = list((LOWER + UPPER) / 2)
    assert _polish_genes(pick, {"T": 1.1, "kd_roll": 2.0}) == {"T": pick[0] * 1.1}  # genes only
    assert _polish_genes(pick, {"T": 1e-3}) == {"T": LOWER[0]}
    assert _polish_genes(pick, {"T": 10.0}) == {"T": UPPER[0]}


def test_stage_gains_are_set_in_its_experiment_and_its_gait_only(tmp_path):
    from marta.rundir import CONFIG

    walk = replace(TINY.stages[1], gains={"heading": 1.0, "kd_roll": 0.05})
    assert Stage.from_dict(json.loads(json.dumps(walk.to_dict()))) == walk
    assert "gains" not in TINY.stages[1].to_dict()  # old recipe.json files
    root = tmp_path / "r"
    train_recipe(replace(TINY, stages=(TINY.stages[0], walk)), root, seed=3, backend="serial",
                 progress=False, report=False, say=_quiet)  # fmt: skip
    explore = json.loads((root / "stages/01-explore" / CONFIG).read_text())
    assert "heading_yaw" not in explore["experiment"]["controller"].get("balance", {})
    cfg = json.loads((root / "stages/02-walk" / CONFIG).read_text())
    balance = cfg["experiment"]["controller"]["balance"]
    assert balance["heading_yaw"] == 1.0 and balance["kd_roll"] == 0.05
    best = json.loads((root / "best.json").read_text())
    assert best["experiment"]["controller"]["balance"]["heading_yaw"] == 1.0
    from marta.reporting.recipe import write_recipe_report

    page = write_recipe_report(root, video=False, quiet=True).read_text()
    assert "(with heading 1, kd_roll 0.05)" in page
    learned = replace(walk, learn=("balance",))
    for stage, msg in (
        (replace(walk, gains={"yaw": 1.0}), "gains names 'yaw'; allowed: balance"),
        (replace(walk, gains={"heading": 9.0}), r"gains 'heading' = 9.0; allowed: \[-1, 3\]"),
        (learned, "gains names 'kd_roll', which it learns or polishes"),
        (replace(walk, gains={"waist_pitch_kp": float("nan")}), "allowed: \\[0.3, 6\\]"),
    ):
        with pytest.raises(MartaInputError, match=msg):
            train_recipe(replace(TINY, stages=(TINY.stages[0], stage)), tmp_path / "x",
                         seed=1, progress=False, report=False, say=_quiet)  # fmt: skip
        assert not (tmp_path / "x").exists()


def test_polish_ranks_the_weakest_item_first_not_items_passed():
    def doc(bumps: float, dx: float) -> dict:
        items = [{"item": "bumps", "survival": bumps, "passed": bumps >= 0.9},
                 {"item": "flat", "trials_up": 10, "trials": 10, "mean_dx_m": dx,
                  "passed": dx >= 7.0}]  # fmt: skip
        return {"items": items, "items_passed": sum(i["passed"] for i in items)}

    # Seed 2's harden pick (RESULTS §20): unchanged, bumps 60 % and the flat floor's 7.00 m;
    # kd_roll x2.5, bumps 80 % and 6.98 m. One item passed fewer, but the weakest is nearer.
    unchanged, damped = polish_score(doc(0.6, 7.0)), polish_score(doc(0.8, 6.98))
    assert gate_score(doc(0.6, 7.0)) > gate_score(doc(0.8, 6.98)) and damped > unchanged
    assert unchanged[0] == pytest.approx(0.6 / 0.9) and damped[0] == pytest.approx(0.8 / 0.9)
    assert polish_score(doc(1.0, 9.0))[0] == 1.0  # at most 1 per item


def test_polish_settings_are_off_training_the_gate_and_the_bar():
    from marta.robustness import off_bar_problem

    for seed in (0, 1, 2, 3, 2**63 - 1):
        pseed, layouts = polish_settings(seed, 4)
        assert off_bar_problem(pseed, layouts) is None and len(set(layouts)) == 3
        assert set(layouts) <= set(POLISH_LAYOUTS) and not set(layouts) & set(GATE_LAYOUTS)
        assert not set(layouts) & set(range(500, 700))  # training's, the probes'
        assert pseed != gate_settings(seed)[0]


def test_a_first_stage_with_narrowed_bounds_says_so_in_its_start_record():
    plain = start_record(TINY, 3)
    assert plain["bounds"]["T"] == [0.1, 2.0] and "(Table 6)" in plain["note"]
    box = {"T": [0.4, 0.7], "O_knP": [-1.0, -0.3]}
    first = replace(TINY.stages[0], options={"bounds": box})
    narrowed = start_record(replace(TINY, stages=(first, TINY.stages[1])), 3)
    assert narrowed["bounds"] == plain["bounds"] | box
    assert "narrowed for T, O_knP by the stage's bounds option" in narrowed["note"]
    cfg = stage_config(first, stage_seed(3, 0), None)
    assert cfg.optimizer_options["bounds"] == box and cfg.search_bounds()[1][0] == 0.7


def test_bad_polish_is_refused_before_anything_runs(tmp_path):
    walk = POLISHED.stages[1]
    for bad, msg in (
        ({"polish": {"swing_lift": (2.0,)}}, "polish names 'swing_lift', which is neither a TFS"),
        ({"polish": {"kd_roll": (0.0,)}}, r"polish 'kd_roll' = \[0.0\]; allowed: one or more"),
        ({"polish": {"kd_roll": ()}}, "allowed: one or more multipliers"),
        ({"polish_trials": 0}, "polish_trials = 0; allowed: 1-1000"),
        ({"select_top": 0, "gate": False}, r"polish needs a re-test \(select_top >= 1\)"),
        ({"polish_values": {"ground": (0.0,)}}, "polish_values names 'ground'; allowed: "),
        ({"polish_values": {"kd_roll": (0.0,)}}, "polish_values names 'kd_roll', which it learns"),
        ({"polish_values": {"terrain": (0.0, 2.0)}}, r"allowed: one or more values in \[-1, 1.5\]"),
    ):
        recipe = replace(POLISHED, stages=(POLISHED.stages[0], replace(walk, **bad)))
        with pytest.raises(MartaInputError, match=msg):
            train_recipe(recipe, tmp_path / "r", seed=1, progress=False, report=False, say=_quiet)
        assert not (tmp_path / "r").exists()
    assert Stage.from_dict(json.loads(json.dumps(walk.to_dict()))) == walk


def test_a_gated_recipe_refuses_bad_gate_trials_before_anything_runs(tmp_path):
    gated = replace(TINY, stages=(TINY.stages[0], replace(TINY.stages[1], gate=True)))
    with pytest.raises(MartaInputError, match="gate_trials = 0; allowed: 1-1000"):
        train_recipe(replace(gated, gate_trials=0), tmp_path / "r", seed=1, progress=False,
                     report=False, say=_quiet)  # fmt: skip
    assert not (tmp_path / "r").exists()


@pytest.mark.slow
def test_a_real_gate_walks_the_bars_items_on_the_recipes_own_trials(tmp_path):
    recipe = replace(
        TINY, stages=(TINY.stages[0], replace(TINY.stages[1], gate=True)), gate_trials=1
    )
    res = train_recipe(recipe, tmp_path / "r", seed=5, backend="process", workers=2,
                       progress=False, report=False, say=_quiet)  # fmt: skip
    gate = res.stages[1].gate
    assert gate is not None and res.stages[0].gate is None
    trial_seed, layouts = gate_settings(5)
    assert gate["settings"]["seed"] == trial_seed
    assert gate["settings"]["bump_layouts"] == list(layouts)
    assert gate["settings"]["trials"] == 1 and len(gate["items"]) == 6
    for layout in layouts:
        assert (
            tmp_path / "r/stages/02-walk/gate/c00/scenes" / f"bumps_5mm_s{layout}.xml"
        ).is_file()
    # The bumps item pools its three layouts' trials (one each here), each walked.
    bumps = gate["items"][1]
    assert bumps["item"].startswith("bumps") and bumps["trials"] == 3
    assert bumps["survival"] in (0.0, 1 / 3, 2 / 3, 1.0)
    assert gate["items"][0]["trials"] == 4  # the slope item: four directions, one trial each
    assert res.chosen == 1 and res.best["provenance"]["chosen"] == "walk"
