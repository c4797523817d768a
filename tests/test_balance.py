from dataclasses import replace

import numpy as np
import pytest

import marta
from marta.control.balance import GAIN_BOUNDS, SWAY_BINS, SWAY_COLUMNS, BalanceConfig
from marta.errors import MartaInputError
from marta.experiments import experiment_from_dict
from marta.rollout import nominal_sway, run_trial


def _with(gait, **gains):
    exp = gait.experiment
    return replace(exp, controller=replace(exp.controller, balance=BalanceConfig(**gains)))


def test_zero_gains_change_nothing():
    g = marta.load_gait("robust")
    a = run_trial(g.experiment, g.genome, 5, 3.0)
    b = run_trial(_with(g), g.genome, 5, 3.0)
    assert (a.dx_m, a.dy_m, a.time_s) == (b.dx_m, b.dy_m, b.time_s)
    assert "balance" not in g.experiment.to_dict()["controller"]  # old hashes hold


def test_feedback_changes_the_walk_and_round_trips():
    g = marta.load_gait("robust")
    exp = _with(g, kp_pitch=-1.0, kp_roll=1.0, ki_pitch=-1.0)
    a = run_trial(g.experiment, g.genome, 5, 4.0)
    b = run_trial(exp, g.genome, 5, 4.0)
    assert (a.dx_m, a.dy_m) != (b.dx_m, b.dy_m)
    assert experiment_from_dict(exp.to_dict()) == exp
    c = run_trial(experiment_from_dict(exp.to_dict()), g.genome, 5, 4.0)
    assert (c.dx_m, c.dy_m) == (b.dx_m, b.dy_m)


def test_nominal_sway_is_the_gaits_own_and_deterministic():
    g = marta.load_gait("robust")
    s1 = nominal_sway(g.experiment.controller, g.genome)
    from marta import rollout

    rollout._SWAY_CACHE.clear()
    s2 = nominal_sway(g.experiment.controller, g.genome)
    assert s1.shape == (SWAY_BINS, SWAY_COLUMNS) and np.array_equal(s1, s2)
    # the pelvis rolls from side to side every cycle: a few degrees, zero-mean-ish
    roll = np.degrees(s1[:, 1])
    assert 1.0 < roll.max() - roll.min() < 30.0


def test_bad_gains_are_named():
    with pytest.raises(MartaInputError, match="kp_pitch"):
        BalanceConfig(kp_pitch=float("nan"))
    with pytest.raises(MartaInputError, match="limit_rad"):
        BalanceConfig(limit_rad=2.0)
    on = BalanceConfig(floor_pitch=0.1, swing_lift=0.1, terrain_roll=0.1, heading_yaw=0.1)
    assert set(GAIN_BOUNDS) <= set(on.to_dict())


def _standing_state(foot_pitch: float, load: tuple[float, float]):
    from marta import robot
    from marta.types import RobotState

    rpy = np.zeros((len(robot.IMUS), 3))
    rpy[robot.IMU_INDEX["left_foot"], 1] = rpy[robot.IMU_INDEX["right_foot"], 1] = foot_pitch
    force = np.zeros((2, robot.FOOT_FORCE_SENSORS_PER_FOOT))
    force[0, 0], force[1, 0] = load
    z4 = np.zeros((len(robot.IMUS), 4))
    z3 = np.zeros((len(robot.IMUS), 3))
    return RobotState(np.zeros(()), np.zeros(robot.DOF), np.zeros(robot.DOF), rpy, z4, z3, z3,
                      force)  # fmt: skip


def test_floor_feed_forward_tilts_the_ankles_by_the_loaded_soles_tilt():
    from marta import robot
    from marta.control.balance import BalanceController

    cfg = BalanceConfig(floor_pitch=-0.5, floor_tau_s=0.5)
    ctl = BalanceController(cfg, 0.5, np.zeros((SWAY_BINS, SWAY_COLUMNS)), 0.01)
    ank = [robot.JOINT_INDEX[f"{s}_ankle_pitch"] for s in ("left", "right")]
    out = np.zeros(robot.DOF)
    ctl.act(_standing_state(-0.05, (20.0, 20.0)), out, 0.0, 1.0)
    assert np.allclose(out[ank], 0.5 * -0.05)  # the first reading sets the estimate
    for _ in range(100):  # unloaded feet: the estimate holds
        out[:] = 0.0
        ctl.act(_standing_state(0.3, (0.0, 0.0)), out, 0.0, 1.0)
    assert np.allclose(out[ank], 0.5 * -0.05)
    for _ in range(300):  # loaded on a new tilt: it follows, low-pass (3 s >> 0.5 s)
        out[:] = 0.0
        ctl.act(_standing_state(0.02, (20.0, 20.0)), out, 0.0, 1.0)
    assert np.allclose(out[ank], 0.5 * 0.02, atol=1e-4)
    ctl.reset()
    out[:] = 0.0
    ctl.act(_standing_state(0.0, (20.0, 20.0)), out, 0.0, 1.0)
    assert np.allclose(out[ank], 0.0)


def test_floor_settings_stay_out_of_old_experiments_json():
    assert "floor_pitch" not in BalanceConfig(kp_pitch=1.0).to_dict()
    d = BalanceConfig(floor_pitch=-0.6, floor_tau_s=2.0).to_dict()
    assert d["floor_pitch"] == -0.6 and BalanceConfig(**d) == BalanceConfig(**d)
    with pytest.raises(MartaInputError, match="floor_tau_s"):
        BalanceConfig(floor_tau_s=0.0)


def test_swing_clearance_folds_only_the_unloaded_leg_with_its_sole_parallel():
    from marta import robot
    from marta.control.balance import BalanceController

    sway = np.zeros((SWAY_BINS, SWAY_COLUMNS))
    ctl = BalanceController(BalanceConfig(swing_lift=0.1, swing_toe=0.05), 0.5, sway, 0.01)
    j = robot.JOINT_INDEX

    def pitch(out, side):
        return [out[j[f"{side}_{n}_pitch"]] for n in ("hip", "knee", "ankle")]

    out = np.zeros(robot.DOF)
    ctl.act(_standing_state(0.0, (0.0, 30.0)), out, 0.0, 1.0)  # left foot unloaded
    hip, knee, ankle = pitch(out, "left")
    assert knee == pytest.approx(-0.1) and hip == pytest.approx(0.05)
    assert hip + knee + ankle == pytest.approx(0.05)  # the sole keeps its pitch, toe up
    assert pitch(out, "right") == [0.0, 0.0, 0.0]
    out[:] = 0.0
    ctl.act(_standing_state(0.0, (0.0, 30.0)), out, 0.0, 0.5)  # half-way up the ramp
    assert pitch(out, "left")[1] == pytest.approx(-0.05)
    for load in ((15.0, 15.0), (0.0, 0.0)):  # double support, airborne: nothing
        out[:] = 0.0
        ctl.act(_standing_state(0.0, load), out, 0.0, 1.0)
        assert not out.any()
    assert "swing_lift" not in BalanceConfig(kp_pitch=1.0).to_dict()


def _tilted_state(pitch: tuple[float, float], roll: tuple[float, float], load):
    from marta import robot

    s = _standing_state(0.0, load)
    for side, imu in enumerate(("left_foot", "right_foot")):
        s.imu_rpy[robot.IMU_INDEX[imu], :2] = (roll[side], pitch[side])
    return s


def test_terrain_adaptation_keeps_a_bump_tilt_in_the_loaded_ankle():
    from marta import robot
    from marta.control.balance import BalanceController

    sway = np.zeros((SWAY_BINS, SWAY_COLUMNS))
    sway[:, 4:6] = (0.02, -0.01)  # the nominal gait's left foot pitch and roll [rad]
    cfg = BalanceConfig(terrain_pitch=0.5, terrain_roll=0.8)
    ctl = BalanceController(cfg, 0.5, sway, 0.01)
    j = robot.JOINT_INDEX
    out = np.zeros(robot.DOF)
    # left foot loaded alone, pitched toe-down and rolled beyond its own attitude
    ctl.act(_tilted_state((0.02 + 0.04, 0.3), (-0.01 + 0.03, 0.2), (30.0, 0.0)), out, 0.0, 1.0)
    # pitch: ankle pitch (about -y) follows the sole toe-down; roll: both about +x
    assert out[j["left_ankle_pitch"]] == pytest.approx(-0.5 * 0.04)
    assert out[j["left_ankle_roll"]] == pytest.approx(0.8 * 0.03)
    # the unloaded right foot is in swing: its tilt is the pattern's, not the ground's
    assert out[j["right_ankle_pitch"]] == 0.0 and out[j["right_ankle_roll"]] == 0.0
    out[:] = 0.0
    ctl.act(_tilted_state((0.3, 0.3), (0.3, 0.3), (0.0, 0.0)), out, 0.0, 1.0)  # airborne
    assert not out.any()
    out[:] = 0.0  # at half ramp the nominal attitude counts half
    ctl.act(_tilted_state((0.02, 0.0), (0.0, 0.0), (30.0, 0.0)), out, 0.0, 0.5)
    assert out[j["left_ankle_pitch"]] == pytest.approx(-0.5 * 0.01)
    assert (
        ctl.reads_feet
        and not BalanceController(BalanceConfig(kp_pitch=1.0), 0.5, sway, 0.01).reads_feet
    )
    assert "terrain_pitch" not in BalanceConfig(kp_pitch=1.0).to_dict()
    assert BalanceConfig(**cfg.to_dict()) == cfg
    with pytest.raises(MartaInputError, match="terrain_roll"):
        BalanceConfig(terrain_roll=30.0)


def test_terrain_adaptation_reads_the_foot_imus_in_training_too():
    # An unlogged (training) trial refreshes only the IMU rows the controller declares; the
    # terrain adaptation reads the feet's, with the floor feed-forward off.
    from marta.sim import Simulator

    g = marta.load_gait("robust")
    exp = _with(g, kp_roll=1.0, terrain_pitch=0.5, terrain_roll=0.5)
    sim = Simulator(exp.sim_config())
    a = run_trial(exp, g.genome, 5, 3.0, sim=sim)
    b = run_trial(exp, g.genome, 5, 3.0, log=True)
    assert (a.dx_m, a.dy_m, a.time_s) == (b.dx_m, b.dy_m, b.time_s)
    c = run_trial(_with(g, kp_roll=1.0), g.genome, 5, 3.0)
    assert (c.dx_m, c.dy_m) != (a.dx_m, a.dy_m)


def test_nominal_sway_holds_the_feet_attitude_per_phase():
    g = marta.load_gait("robust")
    s = nominal_sway(g.experiment.controller, g.genome)
    # each foot pitches through the stride: toe-off and heel strike differ by degrees
    for col in (4, 6):
        assert 1.0 < np.degrees(np.ptp(s[:, col])) < 60.0


def _yawed_state(yaw: float, load):
    from marta import robot

    s = _standing_state(0.0, load)
    s.imu_rpy[robot.IMU_INDEX["pelvis"], 2] = yaw
    return s


def test_heading_hold_turns_the_loaded_hip_back_towards_the_first_heading():
    from marta import robot
    from marta.control.balance import BalanceController

    sway = np.zeros((SWAY_BINS, SWAY_COLUMNS))
    home = np.zeros(robot.DOF)
    j = robot.JOINT_INDEX
    home[j["left_hip_yaw"]] = 0.01
    T, dt = 0.5, 0.01
    ctl = BalanceController(BalanceConfig(heading_yaw=2.0), T, sway, dt, home=home)
    out = np.full(robot.DOF, 9.0)  # whatever the buffer held last step
    ctl.act(_yawed_state(0.4, (30.0, 0.0)), out, 0.0, 1.0)  # the reference: no error yet
    assert out[j["left_hip_yaw"]] == 0.01 and out[j["right_hip_yaw"]] == 0.0
    # turned 0.05 rad left (+z) of it, left foot loaded: the filter takes dt/T of the step
    ctl.act(_yawed_state(0.45, (30.0, 0.0)), out, 0.01, 1.0)
    assert out[j["left_hip_yaw"]] == pytest.approx(0.01 + 2.0 * 0.05 * dt / T)
    assert out[j["right_hip_yaw"]] == 0.0  # the unloaded leg has nothing to turn against
    for _ in range(1500):  # a held error: the filter converges
        ctl.act(_yawed_state(0.4 + 0.2, (15.0, 15.0)), out, 0.0, 1.0)
    assert out[j["right_hip_yaw"]] == pytest.approx(0.2)  # 2 x 0.2 x half the load
    ctl.act(_yawed_state(0.4 + 0.2, (30.0, 0.0)), out, 0.0, 1.0)
    assert out[j["left_hip_yaw"]] == pytest.approx(0.01 + 0.3)  # 0.4, clipped to limit_rad
    ctl.act(_yawed_state(0.6, (0.0, 0.0)), out, 0.0, 1.0)  # airborne: home
    assert (out[j["left_hip_yaw"]], out[j["right_hip_yaw"]]) == (0.01, 0.0)
    ctl.reset()  # a new trial takes its own first heading
    ctl.act(_yawed_state(-3.1, (30.0, 0.0)), out, 0.0, 1.0)
    ctl.act(_yawed_state(3.1, (30.0, 0.0)), out, 0.0, 1.0)  # across +-pi: 0.083 rad, not 6.2
    assert out[j["left_hip_yaw"]] == pytest.approx(
        0.01 + 2.0 * (6.2 - 2 * np.pi) * dt / T, abs=1e-12
    )
    assert "heading_yaw" not in BalanceConfig(kp_pitch=1.0).to_dict()
    cfg = BalanceConfig(heading_yaw=1.0)
    assert BalanceConfig(**cfg.to_dict()) == cfg
    with pytest.raises(MartaInputError, match="heading_yaw"):
        BalanceConfig(heading_yaw=30.0)


def test_heading_hold_straightens_a_drifting_walk():
    # Seed 2's recipe gait at a 6 % shorter period turns right by 0.27 rad in 15 s (RESULTS
    # §27); the heading hold keeps the pelvis near its first heading.
    from marta.control.tfs import GENE_NAMES

    g = marta.load_gait("results/recipe/terrain/robust_s2/best.json")
    genome = np.array(g.genome, dtype=float)
    genome[GENE_NAMES.index("T")] *= 0.94
    c = g.experiment.controller
    held = replace(g.experiment, controller=replace(c, balance=replace(c.balance, heading_yaw=1.0)))

    def yaw(exp) -> float:  # the pelvis's heading at the end [rad]
        r = run_trial(exp, genome, 7, 15.0, log=True)
        assert not r.fell
        w, x, y, z = r.log["qpos"][-1, 3:7]
        return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))

    free, kept = yaw(g.experiment), yaw(held)
    assert free < -0.2 and abs(kept) < 0.1
