"""Scenes off the flat floor: slopes, bumps, contact variants; terrain-aware placement and falls."""

import math

import numpy as np
import pytest

from marta import scenes
from marta.errors import MartaInputError
from marta.sim import SimConfig, Simulator


@pytest.fixture(scope="module")
def scene_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("scenes")


def _sim(scene_dir, name, text, **kw):
    return Simulator(SimConfig(**kw), scenes.write_scene(text, scene_dir / f"{name}.xml"))


def test_flat_scene_file_equals_the_shipped_floor(scene_dir):
    a, b = Simulator(), _sim(scene_dir, "flat", scenes.flat())
    assert b.terrain.is_flat
    a.reset(3), b.reset(3)
    for _ in range(50):
        sa, sb = a.step(a.home_targets), b.step(b.home_targets)
    assert sa.q.tobytes() == sb.q.tobytes()


@pytest.mark.parametrize("direction, sign", [("up", 1), ("down", -1)])
def test_slope_height_and_placement(scene_dir, direction, sign):
    sim = _sim(scene_dir, f"slope_{direction}", scenes.slope(3.0, direction))
    assert not sim.terrain.is_flat
    assert sim.terrain.height(2.0, 0.0) == pytest.approx(sign * 2.0 * math.tan(math.radians(3)))
    sim.reset(0)
    m, d = sim.model, sim.data
    pads = [i for i in range(m.ngeom) if "_pad_" in m.geom(i).name]
    gaps = [d.geom_xpos[i, 2] - m.geom_size[i, 0] - sim.terrain.height(*d.geom_xpos[i, :2])
            for i in pads]  # fmt: skip
    assert min(gaps) == pytest.approx(0.0, abs=1e-9)  # seated: the lowest pad touches


def test_fall_detection_uses_height_above_the_ground(scene_dir):
    """7 m down a 5 deg slope the pelvis is 0.6 m below z = 0 and still standing."""
    sim = _sim(scene_dir, "down5", scenes.slope(5.0, "down"))
    sim.reset(0)
    sim.data.qpos[0] = 7.0
    sim.data.qpos[2] -= 7.0 * math.tan(math.radians(5))
    sim.step(sim.home_targets)
    assert sim.data.xpos[sim._pelvis, 2] < 0 and not sim.fallen
    assert sim.pelvis_height() == pytest.approx(sim.standing_pelvis_height, abs=0.05)


def test_bumps_are_seeded_and_measured(scene_dir):
    a, b = scenes.bumps(5.0, seed=4), scenes.bumps(5.0, seed=4)
    assert a == b and a != scenes.bumps(5.0, seed=5)
    sim = _sim(scene_dir, "bumps", a)
    assert sim.terrain.max_top == pytest.approx(0.005)
    hits = [sim.terrain.height(x, y) for x in np.linspace(0.5, 9.5, 40)
            for y in np.linspace(-1.4, 1.4, 40)]  # fmt: skip
    covered = np.mean(np.isclose(hits, 0.005))
    assert 0.12 < covered < 0.25  # ~20 % by summed area, less where boxes overlap
    assert set(np.round(hits, 6)) <= {0.0, 0.005}


def test_contact_variant_sets_the_options(scene_dir):
    sim = _sim(scene_dir, "ell", scenes.contact("elliptic", 10.0, 2.0))
    import mujoco

    assert sim.model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert sim.model.opt.impratio == 10.0
    assert sim.model.opt.o_solref[0] == pytest.approx(0.04)


def test_latency_delays_the_targets_exactly(scene_dir):
    """With 20 ms of latency the robot does at step k what it was told at step k - 2."""
    rng = np.random.default_rng(0)
    fast, late = Simulator(), Simulator(SimConfig(latency_s=0.02))
    fast.reset(1), late.reset(1)
    cmds = [fast.home_targets + rng.normal(0, 0.02, 25) for _ in range(30)]
    for c in [fast.home_targets, fast.home_targets, *cmds[:-2]]:
        fast.step(np.array(c))
    for c in cmds:
        late.step(np.array(c))
    assert fast.data.qpos.tobytes() == late.data.qpos.tobytes()


def test_odd_latency_is_split_inside_a_period():
    sim = Simulator(SimConfig(latency_s=0.014))  # one period + 2 physics steps
    assert (sim._lat_q, sim._lat_r) == (1, 2)
    sim.reset(0)
    sim.step(sim.home_targets + 0.01)
    assert sim.diverged is None
    with pytest.raises(MartaInputError, match="multiple"):
        SimConfig(latency_s=0.003)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: scenes.slope(45, "up"), "slope"),
        (lambda: scenes.slope(3, "sideways"), "direction"),
        (lambda: scenes.bumps(0, 1), "height"),
        (lambda: scenes.bumps(5, -1), "seed"),
        (lambda: scenes.contact("round"), "cone"),
    ],
)
def test_bad_scene_arguments(call, match):
    with pytest.raises(MartaInputError, match=match):
        call()


def test_scene_without_the_robot_is_a_clear_error(tmp_path):
    p = tmp_path / "empty.xml"
    p.write_text("<mujoco><worldbody/></mujoco>")
    with pytest.raises(MartaInputError, match="home|actuators"):
        Simulator(SimConfig(), p)
    p.write_text("<mujoco><worldbody>")
    with pytest.raises(MartaInputError, match="scene"):
        Simulator(SimConfig(), p)


def test_written_scenes_include_the_robot_relatively(tmp_path):
    p = scenes.write_scene(scenes.slope(1.0, "up"), tmp_path / "deep" / "er" / "s.xml")
    include = next(line for line in p.read_text().splitlines() if "<include" in line)
    assert 'file="/' not in include and include.strip().endswith('marta.xml"/>')
    Simulator(SimConfig(), p)  # still loads


def test_contact_variants_are_solved_to_convergence(scene_dir):
    """With the elliptic cone at impratio 10 the shipped 30 iterations let the feet creep."""
    from marta.experiments import get_experiment
    from marta.rollout import run_trial

    e = get_experiment("EXP-01")
    sim = _sim(scene_dir, "ell10", scenes.contact("elliptic", 10.0), perturbation=e.perturbation)
    assert sim.model.opt.iterations == scenes.CONTACT_ITERATIONS
    assert not any(run_trial(e, None, s, 5.0, sim=sim).fell for s in range(4))
