"""Terrain windows: a bump layout stepped in windows gives the whole scene's trials, bit for bit."""

import json
import os
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest

from marta.control.tfs import GENE_NAMES
from marta.experiments import TrialCondition, get_experiment
from marta.rollout import run_trial, trial_seed, trial_stratum
from marta.scenes import bumps, slope, write_scene
from marta.sim import Simulator, windows
from marta.sim.windows import TerrainWindows, robot_reach

DATA = Path(__file__).resolve().parents[1] / "src" / "marta" / "data"


@pytest.fixture(scope="module")
def genes() -> np.ndarray:
    g = json.loads((DATA / "robust_gait.json").read_text())["genome"]
    return np.array([g[k] for k in GENE_NAMES])


@pytest.fixture(scope="module")
def layout(tmp_path_factory) -> Path:
    return write_scene(bumps(5.0, 503), tmp_path_factory.mktemp("scenes") / "b503.xml")


def _same(a, b) -> bool:
    return a.to_dict() == b.to_dict() and all(np.array_equal(a.log[k], b.log[k]) for k in a.log)


def test_reach_bounds_every_robot_geom_in_any_pose(layout):
    sim = Simulator(model_path=layout)
    m, d = sim.model, mujoco.MjData(sim.model)
    root = sim._windows.root_body
    reach = robot_reach(m, root)
    assert 0.4 < reach < 1.0  # a 0.956 m robot, measured from its pelvis
    rng = np.random.default_rng(0)
    robot = np.flatnonzero(m.geom_bodyid != 0)
    lo, hi = m.jnt_range[1:, 0], m.jnt_range[1:, 1]
    for _ in range(50):
        d.qpos[7:] = rng.uniform(lo, hi)
        mujoco.mj_kinematics(m, d)
        far = np.linalg.norm(d.geom_xpos[robot] - d.xpos[root], axis=1) + m.geom_rbound[robot]
        assert far.max() <= reach


def test_a_window_keeps_exactly_the_geoms_within_reach_of_its_tile(layout):
    sim = Simulator(model_path=layout)
    w = sim._windows
    x0, x1, y0, y1 = w.bounds((2, -1))
    kept = w.kept((2, -1))
    assert 0 < kept.sum() < len(kept) / 3
    gap = np.hypot(np.clip(w._xy[:, 0], x0, x1) - w._xy[:, 0],
                   np.clip(w._xy[:, 1], y0, y1) - w._xy[:, 1])  # fmt: skip
    assert np.all(gap[kept] <= w.margin + w._r[kept])
    assert np.all(gap[~kept] > w.margin + w._r[~kept])
    model = w.window((2, -1)).model
    assert model.ngeom == sim.model.ngeom - int((~kept).sum())
    assert model.nbody == sim.model.nbody and model.nq == sim.model.nq


def test_scenes_without_many_static_geoms_are_stepped_whole(tmp_path):
    assert Simulator()._windows is None
    assert Simulator(model_path=write_scene(slope(3.0), tmp_path / "s.xml"))._windows is None
    assert Simulator(model_path=write_scene(bumps(5.0, 1), tmp_path / "b.xml"),
                     windows=False)._windows is None  # fmt: skip


@pytest.mark.parametrize(
    "condition",
    [
        TrialCondition.make({"kind": "bumps", "height_mm": 5.0, "seed": 503}),
        TrialCondition.make({"kind": "bumps", "height_mm": 5.0, "seed": 505}, latency_ms=20.0),
        TrialCondition.make(
            {"kind": "bumps", "height_mm": 5.0, "seed": 502},
            push={"force_n": 10.0, "direction": "+y", "at_s": 3.0},
        ),
    ],
    ids=["bumps", "bumps+latency", "bumps+push"],
)
def test_windowed_trials_are_the_whole_scenes_bit_for_bit(tmp_path, genes, condition):
    exp = get_experiment("ROBUST-O")
    path = write_scene(condition.scene_text(), tmp_path / "scene.xml")
    cfg = exp.sim_config(condition.latency_ms / 1000.0)
    whole, win = Simulator(cfg, path, windows=False), Simulator(cfg, path)
    tiles = set()
    for g in range(3):  # back to back on one simulator: the windows' data are reused
        seed, st = trial_seed(5, g, 0), trial_stratum(5, g, 0, 3)
        kw = dict(sim=None, stratum=st, log=True, push=condition.push_tuple())
        a = run_trial(exp, genes, seed, 8.0, **{**kw, "sim": whole})
        b = run_trial(exp, genes, seed, 8.0, **{**kw, "sim": win})
        assert _same(a, b), f"trial {g} differs"
        tiles |= set(win._windows._cache)
    assert len(tiles) >= 3  # the trials crossed tiles


def test_a_window_that_cannot_be_built_falls_back_to_the_whole_scene(
    tmp_path, genes, layout, monkeypatch
):
    exp = get_experiment("ROBUST-O")
    whole, win = Simulator(model_path=layout, windows=False), Simulator(model_path=layout)
    built = TerrainWindows.window

    def only_cached(self, tile):
        if tile not in self._cache:
            raise OSError("no space left on device")
        return built(self, tile)

    monkeypatch.setattr(TerrainWindows, "window", only_cached)
    a = run_trial(exp, genes, 17, 8.0, sim=whole, log=True)
    b = run_trial(exp, genes, 17, 8.0, sim=win, log=True)
    assert _same(a, b)
    assert win.model is win._whole[0]  # it left tile (0, 0) and went on in the whole scene


def test_window_files_are_removed(tmp_path, layout):
    sim = Simulator(model_path=layout)
    for tile in ((0, 0), (3, 1), (-1, -2)):
        sim._windows.window(tile)
    assert [p.name for p in layout.parent.iterdir()] == [layout.name]


def test_a_killed_processs_window_files_are_removed_by_the_next_simulator(tmp_path):
    scene = write_scene(bumps(5.0, 504), tmp_path / "b504.xml")
    stale, fresh = tmp_path / ".window-killed.xml", tmp_path / ".window-compiling.xml"
    for p in (stale, fresh):
        p.write_text("<mujoco/>")
    old = time.time() - windows.STALE_WINDOW_S - 60.0
    os.utime(stale, (old, old))
    Simulator(model_path=scene)
    # The leftover goes; a file as young as one a live process compiles stays, as does
    # anything else in the user's folder.
    assert sorted(p.name for p in tmp_path.iterdir()) == [fresh.name, scene.name]
    assert windows.remove_stale_windows(tmp_path, now=time.time() + 2 * windows.STALE_WINDOW_S) == 1
    assert [p.name for p in tmp_path.iterdir()] == [scene.name]


def test_cache_is_bounded(layout, monkeypatch):
    monkeypatch.setattr(windows, "CACHE_SIZE", 3)
    w = Simulator(model_path=layout)._windows
    for k in range(5):
        w.window((k, 0))
    assert list(w._cache) == [(2, 0), (3, 0), (4, 0)]
