"""`marta bench` returns its figures, and the optimised hot path is bit-identical.

No timing assertions here: speed is measured by `marta bench` and benchmarks/, not by tests.
The hot-path tests compare the optimised code with a straightforward re-implementation of
the original per-step code (vectorised numpy Euler angles, per-step noise draws, np.take in
the controller), so they hold on any CPU.
"""

import importlib.util
import math
import sys

import mujoco
import numpy as np
import pytest

from marta import robot
from marta.bench import (
    BENCH_GENOME,
    STANDING_GENOME,
    THESIS_GENOMES,
    WORKLOADS,
    BenchResult,
    _home,
    _solver_iterations,
    _workload,
    check_backends,
    run_bench,
)
from marta.control.decoupled import _DST, _SIGN, _SRC
from marta.control.tfs import LOWER, UPPER, genome_from_dict
from marta.errors import MartaInputError
from marta.experiments import get_experiment
from marta.optim import make_optimizer
from marta.rollout import make_controller, run_trial, trial_seed
from marta.sim import (
    ENCODER_RESOLUTION_RAD,
    ROBUST_PERTURBATION,
    RobotState,
    SimConfig,
    Simulator,
    StateReads,
)
from marta.sim.sensors import ImuEuler

HAS_RAY = importlib.util.find_spec("ray") is not None


# ------------------------------------------------------------------ run_bench
@pytest.fixture(scope="module")
def bench():
    res = run_bench(quick=True, max_workers=2, backends="process,ray" if HAS_RAY else "process")
    return res.to_dict()


def _positive(x) -> bool:
    return isinstance(x, int | float) and math.isfinite(x) and x > 0


@pytest.mark.slow
def test_run_bench_quick_reports_positive_figures(bench):
    for k in (
        "raw_steps_per_s",
        "closed_loop_steps_per_s",
        "closed_loop_ratio",
        "raw_steps_per_cpu_s",
        "closed_loop_steps_per_cpu_s",
        "closed_loop_physics_ratio",
        "stepping_steps_per_s",
        "stepping_ratio_same_trajectory",
        "stepping_ratio_to_raw",
        "stepping_physics_ratio_to_raw",
    ):
        assert _positive(bench[k]), k
    # A difference of two timings (closed loop minus its physics): noise in a quick bench
    # can make it negative (-0.29 once in CI), so only a number is asked of it here.
    assert math.isfinite(bench["python_fraction_of_physics"])
    assert bench["fell"] is False
    assert set(bench["workloads"]) == set(WORKLOADS)
    for w in bench["workloads"].values():
        assert _positive(w["ratio_same_trajectory"]) and _positive(w["solver_iterations_per_step"])
    backends = ["process", "ray"] if HAS_RAY else ["process"]
    for b in backends:
        assert set(bench["evals_per_s"][b]) == {"1", "2"}
        assert all(_positive(v) for v in bench["evals_per_s"][b].values())
        assert bench["scaling_efficiency"][b]["1"] == pytest.approx(1.0)
        assert _positive(bench["scaling_efficiency"][b]["2"])
        assert bench["scaling_efficiency_at_2"][b] == bench["scaling_efficiency"][b]["2"]
        assert bench["scaling"][b]["fell"] == 0
        if sys.platform.startswith("linux"):  # worker CPU time from /proc
            assert all(_positive(v) for v in bench["cpu_efficiency"][b].values())
    proj = bench["projected_thesis"]
    assert proj["genomes"] == 6500 and proj["trials"] == 3 and proj["seconds"] == 35.0
    for n in ("1", "2"):
        w = proj["workers"][n]
        assert _positive(w["no_early_stop_s"]) and _positive(w["early_stop_s"])
        assert w["early_stop_s"] < w["no_early_stop_s"]
    assert 0.0 < proj["early_stop_fraction"] <= 1.0
    assert bench["machine"]["cpu_count"] >= 1
    assert bench["versions"]["mujoco"] == mujoco.__version__


def test_unknown_backend_is_refused_before_any_measurement(monkeypatch):
    import marta.bench as bench_mod

    def boom(*args, **kwargs):
        raise AssertionError("measured before validating --backends")

    monkeypatch.setattr(bench_mod, "hot_path", boom)
    with pytest.raises(MartaInputError, match="'gpu'; allowed: process, ray, serial"):
        run_bench(quick=True, backends="process,gpu")
    with pytest.raises(MartaInputError, match="workers"):
        run_bench(quick=True, max_workers=0, backends="")
    assert check_backends(" process, ,ray") == ["process", "ray"]


def test_thesis_budget_comes_from_the_optimizer():
    ga = make_optimizer("ga", LOWER, UPPER, seed=0, population=100, generations=80)
    assert THESIS_GENOMES == ga.planned_evaluations == 6500


def test_bench_result_to_dict_keeps_the_json_layout():
    sc = {
        "process": {
            "evals_per_s": {"1": 2.0, "2": 3.6},
            "scaling_efficiency": {"1": 1.0, "2": 0.9},
            "cpu_efficiency": {"1": 1.0, "2": 0.95},
        },
        "ray": {"skipped": "install the ray extra"},
    }
    res = BenchResult(
        quick=True,
        experiment="EXP-05",
        hot_path={"raw_steps_per_s": 1.0, "closed_loop_ratio": 0.97},
        scaling=sc,
        eval_spec={"trials": 1, "seconds": 3.0},
        projected_thesis={"genomes": THESIS_GENOMES},
        machine={"cpu_count": 2},
        versions={"mujoco": mujoco.__version__},
        wall_s=1.5,
    )
    d = res.to_dict()
    assert list(d) == [
        "quick",
        "experiment",
        "raw_steps_per_s",
        "closed_loop_ratio",
        "evals_per_s",
        "scaling_efficiency",
        "scaling_efficiency_at_2",
        "cpu_efficiency",
        "scaling",
        "eval_spec",
        "projected_thesis",
        "machine",
        "versions",
        "wall_s",
    ]
    assert d["evals_per_s"] == {"process": {"1": 2.0, "2": 3.6}}
    assert d["scaling_efficiency_at_2"] == {"process": 0.9}
    assert res.closed_loop_ratio == 0.97
    with pytest.raises(AttributeError):
        res.quick = False


def test_bench_genomes_are_inside_table6():
    genome_from_dict(BENCH_GENOME)  # raises if out of bounds
    genome_from_dict(STANDING_GENOME)


def test_headline_workload_has_the_raw_physics():
    """`closed_loop_ratio` compares like with like: the standing robot with clean sensors
    asks MuJoCo's solver for what the idle scene does, the stepping one for far more."""
    raw = Simulator()
    _home(raw)
    n = 300
    idle = _solver_iterations(raw, n, None)
    iters = {}
    for name in WORKLOADS:
        exp, genome, sim = _workload(name)
        seed = trial_seed(1, 0, 0)
        r = run_trial(exp, genome, seed, n * sim.config.ctrl_dt, sim=sim, log=True)
        assert not r.fell, name
        sim.reset(seed)
        iters[name] = _solver_iterations(sim, n, r.log["targets"])
    assert iters["standing"] == pytest.approx(idle, rel=0.15)
    assert iters["stepping"] > 1.5 * idle
    assert iters["standing_noisy"] > 1.5 * idle  # IMU noise moves the waist PIDs


# ------------------------------------------------------------------ hot path
def _reference_rpy(quat: np.ndarray) -> np.ndarray:
    """The original vectorised arithmetic, operation for operation, and libm's atan2/asin."""
    w, x, y, z = quat[:, 0], quat[:, 1], quat[:, 2], quat[:, 3]
    atan2 = np.frompyfunc(math.atan2, 2, 1)
    asin = np.frompyfunc(math.asin, 1, 1)
    out = np.zeros((len(quat), 3))
    a = w * x
    a += y * z
    a *= 2.0
    b = x * x
    b += y * y
    b *= -2.0
    b += 1.0
    out[:, 0] = atan2(a, b)
    a = w * y
    a -= z * x
    a *= 2.0
    np.clip(a, -1.0, 1.0, out=a)
    out[:, 1] = asin(a)
    a = w * z
    a += x * y
    a *= 2.0
    b = y * y
    b += z * z
    b *= -2.0
    b += 1.0
    out[:, 2] = atan2(a, b)
    return out


def test_imu_euler_bit_identical_to_vectorised_reference():
    rng = np.random.default_rng(0)
    quat = np.zeros((4, 4))
    out = np.zeros((4, 3))
    euler = ImuEuler(quat, out)
    s = math.sqrt(0.5)
    special = np.array([[1, 0, 0, 0], [s, 0, s, 0], [s, 0, -s, 0], [0, 1, 0, 0]], float)
    for k in range(3000):
        q = rng.normal(size=(4, 4))
        if k % 3 == 0:
            q[:, 1:] *= 0.02  # near upright, the usual case
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        quat[:] = special if k == 0 else q
        euler()
        assert out.tobytes() == _reference_rpy(quat).tobytes()


def test_noise_blocks_equal_per_step_draws():
    """An int seed draws the IMU noise in blocks, a caller's generator per step: same values."""
    a = Simulator(SimConfig(perturbation=ROBUST_PERTURBATION))
    b = Simulator(SimConfig(perturbation=ROBUST_PERTURBATION))
    sa = a.reset(11)
    gen = np.random.default_rng(11)
    sb = b.reset(gen)
    for _ in range(200):  # > one block of 64 steps
        assert sa.imu_rpy.tobytes() == sb.imu_rpy.tobytes()
        sa = a.step(a.home_targets)
        sb = b.step(b.home_targets)
    # the caller's generator advanced exactly by what the trial used: 3 draws + 201 x 12
    ref = np.random.default_rng(11)
    ref.uniform(), ref.uniform(), ref.normal(0.0, 1.0, robot.DOF)
    ref.standard_normal(201 * 12)
    assert gen.bit_generator.state == ref.bit_generator.state


class _ReferenceLoop:
    """The original hot path: Simulator.step + _read_sensors + DecoupledController.act."""

    def __init__(self, exp, genome, seed):
        self.sim = sim = Simulator(exp.sim_config())
        sim.reset(seed)  # the reset itself is unchanged code: same model state, same draws
        self.rng = np.random.default_rng(seed)
        pc = exp.perturbation
        self.rng.uniform(*pc.friction_range), self.rng.uniform(*pc.servo_gain_range)
        self.rng.normal(0.0, 1.0, robot.DOF)
        self.sigma = math.radians(pc.imu_noise_deg)
        self.q = np.zeros(robot.DOF)
        self.rpy = np.zeros((4, 3))
        self.force = np.zeros((2, 7))
        self.t = np.zeros(())
        self.state = RobotState(
            self.t, self.q, sim._vel, self.rpy, sim._quat, sim._gyro, sim._acc, self.force
        )
        self.read()
        self.ctrl = make_controller(exp.controller, genome, sim)
        self.ctrl.reset(self.state)

    def read(self):
        d, sim = self.sim.data, self.sim
        self.t[...] = d.time
        np.multiply(sim._enc, 1.0 / ENCODER_RESOLUTION_RAD, out=self.q)
        np.rint(self.q, out=self.q)
        self.q *= ENCODER_RESOLUTION_RAD
        np.minimum(sim._fsr, robot.FOOT_FORCE_RANGE_N, out=self.force)
        self.rpy[:] = _reference_rpy(sim._quat)
        if self.sigma > 0.0:
            self.rpy += self.rng.standard_normal((4, 3)) * self.sigma

    def act(self):
        c, out = self.ctrl, self.ctrl._targets
        if c.tfs is not None:
            t = float(self.state.t)
            c.tfs.angles(t, c._angles)
            g = np.take(c._angles, _SRC)
            g *= _SIGN
            if t < c._blend:
                s = t / c._blend
                s = s * s * (3.0 - 2.0 * s)
                g -= c._home_gait
                g *= s
                g += c._home_gait
            out[_DST] = g
            c.ankle.act(self.state, out)
        rpy, gyro = self.state.imu_rpy[0], self.state.imu_gyro[0]
        for idx, axis, home, pid in c.waist._loops:
            sp = c.waist._yaw0 if axis == 2 else 0.0
            out[idx] = home + pid.update(sp, float(rpy[axis]), float(gyro[axis]))
        return out

    def run(self, n):
        sim, d = self.sim, self.sim.data
        qpos, targets = [], []
        for _ in range(n):
            tg = self.act()
            targets.append(tg.copy())
            d.ctrl[:] = tg
            mujoco.mj_step(sim.model, d, nstep=sim.config.substeps)
            self.read()
            qpos.append(d.qpos.copy())
            xm = d.xmat[sim._chest]
            fallen = xm[8] < sim._cos_fall or d.xpos[sim._pelvis, 2] < (
                robot.FALL_HEIGHT_FRACTION * sim.standing_pelvis_height
            )
            if fallen:
                break
        return np.array(qpos), np.array(targets), self.q.copy(), self.rpy.copy()


@pytest.mark.parametrize(
    "experiment, genome, seed",
    [
        ("EXP-05", BENCH_GENOME, 3),
        ("ANK-03", BENCH_GENOME, 4),
        ("ROBUST", {**BENCH_GENOME, "A_plvP": -0.3, "C_knP": -0.6, "T": 0.5}, 5),  # falls
        ("EXP-01", None, 6),
    ],
)
def test_run_trial_bit_identical_to_original_hot_path(experiment, genome, seed):
    exp = get_experiment(experiment)
    g = None if genome is None else genome_from_dict(genome)
    r = run_trial(exp, g, seed, 3.0, log=True)
    qpos, targets, q_end, rpy_end = _ReferenceLoop(exp, g, seed).run(len(r.log["t"]))
    assert r.log["qpos"].tobytes() == qpos.tobytes()
    assert r.log["targets"].tobytes() == targets.tobytes()
    # and the unlogged training loop (which refreshes only what the controller reads) ends
    # in the same state, completed on the way out
    sim = Simulator(exp.sim_config())
    r2 = run_trial(exp, g, seed, 3.0, sim=sim)
    assert (r2.dx_m, r2.dy_m, r2.time_s, r2.fell) == (r.dx_m, r.dy_m, r.time_s, r.fell)
    assert sim.data.qpos.tobytes() == qpos[-1].tobytes()
    assert sim.state.q.tobytes() == q_end.tobytes()
    assert sim.state.imu_rpy.tobytes() == rpy_end.tobytes()
    assert sim.state.foot_force.tobytes() == ref_force(sim).tobytes()


def ref_force(sim):
    return np.minimum(sim._fsr, robot.FOOT_FORCE_RANGE_N)


def test_reading_only_refreshes_what_is_read_and_completes_on_exit():
    sim = Simulator(SimConfig(perturbation=ROBUST_PERTURBATION))
    full = Simulator(SimConfig(perturbation=ROBUST_PERTURBATION))
    sim.reset(2)
    full.reset(2)
    targets = sim.home_targets.copy()
    with sim.reading_only(StateReads(imu_rows=1, joints=False, foot_force=False)):
        q0 = sim.state.q.copy()
        for _ in range(30):
            s = sim.step(targets)
            f = full.step(targets)
            assert s.imu_rpy[0].tobytes() == f.imu_rpy[0].tobytes()  # read: current
        assert s.q.tobytes() == q0.tobytes()  # not read: stale inside
    for name in ("q", "imu_rpy", "foot_force", "imu_gyro", "t"):
        assert getattr(s, name).tobytes() == getattr(f, name).tobytes(), name
    for _ in range(3):  # and back to full refreshes, same noise stream
        assert sim.step(targets).imu_rpy.tobytes() == full.step(targets).imu_rpy.tobytes()
