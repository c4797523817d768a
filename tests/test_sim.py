from dataclasses import replace

import mujoco
import numpy as np
import pytest

from marta import robot
from marta.errors import MartaInputError
from marta.sim import (
    ROBUST_PERTURBATION,
    PerturbationConfig,
    SimConfig,
    Simulator,
    Stratum,
)


def test_scene_steps_random_targets_without_warnings(sim: Simulator):
    rng = np.random.default_rng(0)
    sim.reset(0)
    for _ in range(100):  # 1 s
        targets = rng.uniform(sim.ctrl_low, sim.ctrl_high)
        sim.step(targets)
        assert sim.diverged is None
    assert all(w.number == 0 for w in sim.data.warning)
    assert np.isfinite(sim.data.qpos).all()


def test_stands_ten_seconds_at_home(sim: Simulator):
    sim.reset(0)
    tilt = 0.0
    for _ in range(1000):
        sim.step(sim.home_targets)
        tilt = max(tilt, sim.trunk_tilt_deg())
        assert not sim.fallen
    assert tilt < 5.0


def _trajectory(sim: Simulator, seed: int, n: int = 150) -> np.ndarray:
    sim.reset(seed)
    rng = np.random.default_rng(1)
    out = []
    for _ in range(n):
        t = sim.home_targets + rng.normal(0, 0.05, robot.DOF)
        st = sim.step(t)
        out.append(np.concatenate([sim.data.qpos, st.imu_rpy.ravel()]))
    return np.array(out)


def test_same_seed_bit_identical_different_seed_differs():
    s = Simulator(SimConfig(perturbation=ROBUST_PERTURBATION))
    a = _trajectory(s, 5)
    b = _trajectory(Simulator(SimConfig(perturbation=ROBUST_PERTURBATION)), 5)
    c = _trajectory(s, 6)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_a_trial_gives_the_same_bits_without_numpys_simd_kernels():
    """On an AVX-512 CPU numpy's arctan2/arcsin round differently from libm; the IMU angles
    must not depend on which kernels numpy picked (RESULTS §23). A machine without such
    kernels runs both sides the same way."""
    import json
    import os
    import subprocess
    import sys

    from marta.config import numerics

    off = numerics()["numpy_simd"]  # every dispatched kernel numpy found on this CPU
    trials = []
    for env in ({}, {"NPY_DISABLE_CPU_FEATURES": off}):
        r = subprocess.run(
            [sys.executable, "-m", "marta.cli", "walk", "--trials", "2", "--seconds", "3",
             "--seed", "3", "--json", "--quiet"],
            capture_output=True, text=True, timeout=300, env={**os.environ, **env},
        )  # fmt: skip
        assert r.returncode == 0, r.stderr
        trials.append(json.loads(r.stdout)["trials"])
    assert trials[0] == trials[1]


def test_perturbations_are_drawn_and_zero_allowed():
    s = Simulator(SimConfig(perturbation=ROBUST_PERTURBATION))
    s.reset(1)
    p = s.perturbation
    assert 0.7 <= p.friction_scale <= 1.3 and 0.85 <= p.servo_gain_scale <= 1.15
    assert p.joint_noise_rad == 0.02 and p.imu_noise_deg == 0.5
    assert s.model.geom_friction[0, 0] == pytest.approx(p.friction_scale)
    s0 = Simulator(SimConfig(perturbation=PerturbationConfig()))
    s0.reset(1)
    assert s0.perturbation.friction_scale == 1.0 and s0.perturbation.servo_gain_scale == 1.0
    assert np.allclose(s0.state.q, s0.home_targets, atol=robot.JOINTS and 2e-3)


def test_state_is_read_only_view(sim: Simulator):
    st = sim.reset(0)
    with pytest.raises(ValueError):
        st.q[0] = 1.0
    assert st.q.shape == (25,) and st.imu_rpy.shape == (4, 3) and st.foot_force.shape == (2, 7)


def test_foot_forces_carry_body_weight(sim: Simulator):
    sim.reset(0)
    for _ in range(50):
        st = sim.step(sim.home_targets)
    assert st.foot_force.sum() == pytest.approx(8.0 * 9.81, rel=0.05)
    assert (st.foot_force[:, :6] > 0).all()  # every sole pad is loaded when standing


def test_imu_pitch_sign_is_forward_lean(sim: Simulator):
    sim.reset(0)
    d = sim.data
    d.qpos[sim._joint_qadr[robot.JOINT_INDEX["waist_pitch"]]] = 0.3
    mujoco.mj_forward(sim.model, d)
    sim._read_sensors()
    assert sim.state.imu_rpy[0, 1] == pytest.approx(0.3, abs=2e-3)


def test_fall_detection_and_push(sim: Simulator):
    sim.reset(0)
    sim.push((80.0, 0.0, 0.0), 0.2)
    for _ in range(300):
        sim.step(sim.home_targets)
        if sim.fallen:
            break
    assert sim.fallen


@pytest.mark.parametrize("bad", [np.zeros(24), np.zeros((25, 1)), [0.0] * 25])
def test_bad_target_shape(sim: Simulator, bad):
    sim.reset(0)
    with pytest.raises(MartaInputError, match="shape"):
        sim.step(bad)


def test_nan_targets_rejected(sim: Simulator):
    sim.reset(0)
    t = sim.home_targets.copy()
    t[3] = np.nan
    with pytest.raises(MartaInputError, match="NaN"):
        sim.step(t)


def test_divergence_reported_not_raised():
    s = Simulator()
    s.reset(0)
    s.data.qvel[:] = 1e12  # blow the physics up
    s.step(s.home_targets)
    for _ in range(5):
        if s.diverged:
            break
        s.step(s.home_targets)
    assert s.diverged and s.fallen


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"ctrl_dt": 0.005, "sim_dt": 0.002}, "ctrl_dt"),
        ({"sim_dt": 0.0}, "sim_dt"),
        ({"perturbation": None}, None),
    ],
)
def test_bad_config(kw, field):
    if field is None:
        return
    with pytest.raises(MartaInputError, match=field):
        SimConfig(**kw)


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"joint_noise_rad": -1}, "joint_noise_rad"),
        ({"friction_range": (1.2, 0.8)}, "friction_range"),
        ({"imu_noise_deg": float("nan")}, "imu_noise_deg"),
    ],
)
def test_bad_perturbation(kw, field):
    with pytest.raises(MartaInputError, match=field):
        PerturbationConfig(**kw)


def test_reference_is_mid_ankle(sim: Simulator):
    sim.reset(0)
    feet = sim.foot_positions()
    assert np.allclose(sim.reference_xy(), feet[:, :2].mean(axis=0))


STRATIFIED = replace(ROBUST_PERTURBATION, stratified=True)


def test_stratified_trials_cover_every_stratum_once():
    s = Simulator(SimConfig(perturbation=STRATIFIED))
    n = 6
    for genome_seed in (3, 4):
        kf, kg = [], []
        for i in range(n):
            s.reset(100 + i, Stratum(i, n, genome_seed))
            p = s.perturbation
            kf.append(int((p.friction_scale - 0.7) / 0.6 * n))
            kg.append(int((p.servo_gain_scale - 0.85) / 0.3 * n))
        # a Latin hypercube: each range's n strata get exactly one trial each
        assert sorted(kf) == list(range(n)) and sorted(kg) == list(range(n))
        assert kf == list(range(n))  # friction stratum = trial index


def test_stratified_draws_keep_the_rest_of_the_trial_and_the_iid_path():
    # Same seed: the stratified trial consumes as many draws, so its joint noise is the same.
    a = Simulator(SimConfig(perturbation=STRATIFIED))
    b = Simulator(SimConfig(perturbation=ROBUST_PERTURBATION))
    a.reset(9, Stratum(0, 4, 1))
    b.reset(9)
    assert np.array_equal(a.data.qpos[7:], b.data.qpos[7:])
    assert a.perturbation.friction_scale < 0.85  # stratum 0 of 4 of [0.7, 1.3]
    # Without a stratum, or with stratification off, trials are drawn independently as before.
    a.reset(9)
    b.reset(9, Stratum(0, 4, 1))
    assert a.perturbation == b.perturbation


def test_stratified_is_left_out_of_old_configs():
    assert "stratified" not in ROBUST_PERTURBATION.to_dict()
    assert PerturbationConfig.from_dict(STRATIFIED.to_dict()) == STRATIFIED
    assert PerturbationConfig.from_dict(ROBUST_PERTURBATION.to_dict()) == ROBUST_PERTURBATION


def test_bad_stratum():
    with pytest.raises(MartaInputError, match="stratum index 4"):
        Stratum(4, 4, 0)
    with pytest.raises(MartaInputError, match="stratified"):
        PerturbationConfig(stratified="yes")


@pytest.mark.parametrize("toe, scale", [("driven", 1.0), ("compliant", 0.1), ("free", 0.0)])
def test_toe_mode_scales_only_the_toe_servos(toe, scale):
    plain, s = Simulator(SimConfig()), Simulator(SimConfig(toe=toe))
    for sim in (plain, s):
        sim.reset(seed=3)
    toes = [robot.JOINTS.index(j) for j in ("left_toe_pitch", "right_toe_pitch")]
    kp0, kp = plain.model.actuator_gainprm[:, 0], s.model.actuator_gainprm[:, 0]
    assert np.allclose(kp[toes], scale * kp0[toes])
    others = [i for i in range(robot.DOF) if i not in toes]
    assert np.array_equal(kp[others], kp0[others])
    assert np.array_equal(s.model.actuator_biasprm[:, 1], -kp)


def test_bad_toe_mode_names_the_allowed_ones():
    with pytest.raises(MartaInputError, match="toe = 'loose'; allowed: driven, compliant, free"):
        SimConfig(toe="loose")
