"""One trial: (experiment, genome, seed) -> `TrialResult`.

The trial seed is derived from (run seed, genome id, trial index) by `trial_seed`, never from
the worker, so every backend and worker count reproduces the same trials bit for bit.
"""

from __future__ import annotations

import io
import math
import os
import zipfile
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from marta import robot
from marta.atomic import atomic_write_bytes
from marta.control.decoupled import ControllerConfig, DecoupledController
from marta.experiments import Experiment
from marta.fitness import FITNESS, THESIS_FITNESS, EpisodeSummary
from marta.sim import RobotState, Simulator, Stratum

_WAIST = np.array(robot.joint_indices(robot.WAIST_JOINTS), dtype=np.intp)
_CHEST = robot.IMU_INDEX["chest"]
#: Every trial reports all fitness functions, the thesis's four first.
_FITNESS_ORDER = (*THESIS_FITNESS, *(f for f in FITNESS if f not in THESIS_FITNESS))


#: Arrays of a trial log (`TrialResult.log`, ``best_trial.npz``): time [s], MuJoCo qpos,
#: ankle-site positions [m], mid-ankle reference [m], chest roll/pitch/yaw [rad], trunk tilt
#: [deg], waist angles and targets [rad], all joint angles and targets [rad], joint names.
TRIAL_LOG_KEYS: tuple[str, ...] = (
    "t",
    "qpos",
    "foot_pos",
    "ref_xy",
    "trunk_rpy",
    "tilt_deg",
    "waist_q",
    "waist_target",
    "q",
    "targets",
    "joint_names",
)


def trial_seed(run_seed: int, genome_id: int, trial: int) -> int:
    """The perturbation seed of one trial, a pure function of its coordinates."""
    ss = np.random.SeedSequence([int(run_seed) & 0xFFFFFFFF, int(genome_id), int(trial)])
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def trial_stratum(run_seed: int, genome_id: int, trial: int, trials: int) -> Stratum:
    """The place of trial `trial` of `trials` among one genome's trials (`sim.Stratum`).

    Its permutation seed is trial 0's seed, so it is the same for all of a genome's trials
    and, like `trial_seed`, a pure function of the coordinates.
    """
    return Stratum(int(trial), int(trials), trial_seed(run_seed, genome_id, 0))


@dataclass
class TrialResult:
    """The figures of one trial.

    Attributes:
        seed: Perturbation seed of the trial.
        dx_m: Forward displacement of the mid-ankle reference [m].
        dy_m: Lateral displacement of the mid-ankle reference [m].
        time_s: Time up before the fall, capped at the trial length [s].
        fell: Whether the robot fell (or the simulation diverged).
        fitness: FF1..FF8 of this trial.
        perturbation: The perturbation values drawn for this trial.
        status: "ok" or "diverged".
        error: Why the trial diverged, if it did.
        sim_seconds: Simulated time [s].
        log: Time series for plots and video (only when asked for).
    """

    seed: int
    dx_m: float
    dy_m: float
    time_s: float
    fell: bool
    fitness: dict[str, float]
    perturbation: dict[str, float]
    status: str = "ok"
    error: str | None = None
    sim_seconds: float = 0.0
    log: dict[str, np.ndarray] | None = field(default=None, repr=False)

    def require_log(self) -> dict[str, np.ndarray]:
        """The time series (for a trial run with ``log=True``).

        Raises:
            RuntimeError: the trial was run without a log.
        """
        if self.log is None:
            raise RuntimeError("this trial was run without log=True")
        return self.log

    def to_dict(self) -> dict:
        """JSON-able form without the log (the `trials` entries of `marta walk --json`)."""
        d = asdict(self)
        d.pop("log")
        return d


def make_controller(
    config: ControllerConfig, genome: np.ndarray | None, sim: Simulator
) -> DecoupledController:
    """Build the decoupled controller for a simulator's model."""
    sway = None
    if genome is not None and config.balance.active:
        sway = nominal_sway(config, genome)
    return DecoupledController(
        config, genome, sim.home_targets, sim.config.ctrl_dt, sim.ctrl_low, sim.ctrl_high, sway
    )


_SWAY_CACHE: dict[tuple, np.ndarray] = {}
_FLAT_SIM: list[Simulator] = []
#: Cycles of the nominal run after the ramp whose pelvis sway is averaged.
SWAY_CYCLES = 3


def nominal_sway(config: ControllerConfig, genome: np.ndarray) -> np.ndarray:
    """The gait's own pelvis sway per phase, for the balance feedback to leave alone.

    Runs the gait without balance feedback on the shipped flat floor, without perturbations,
    through its ramp and `SWAY_CYCLES` more cycles, and averages the pelvis IMU pitch, roll
    and their rates, and each foot IMU's pitch and roll, per phase bin over those last
    cycles. Deterministic (no randomness), so it is a pure function of (controller, genome)
    and cached per process.

    Returns:
        Shape (`balance.SWAY_BINS`, `balance.SWAY_COLUMNS`): the pelvis's pitch, roll [rad],
        pitch rate, roll rate [rad/s], then the left foot's pitch, roll and the right foot's
        [rad]. All zeros if the nominal gait falls before the end.
    """
    from dataclasses import replace

    from marta.control.balance import SWAY_BINS, SWAY_COLUMNS, BalanceConfig

    g = np.asarray(genome, dtype=np.float64)
    key = (repr(config.waist), repr(config.ankle), config.ramp_cycles, config.posture_blend_s,
           g.tobytes())  # fmt: skip
    hit = _SWAY_CACHE.get(key)
    if hit is not None:
        return hit
    if not _FLAT_SIM:
        _FLAT_SIM.append(Simulator())
    sim = _FLAT_SIM[0]
    plain = replace(config, balance=BalanceConfig())
    ctrl = make_controller(plain, g, sim)
    state = sim.reset(0)
    ctrl.reset(state)
    T = float(g[0])
    n = round((config.ramp_cycles + SWAY_CYCLES) * T / sim.config.ctrl_dt)
    start = config.ramp_cycles * T
    sums = np.zeros((SWAY_BINS, SWAY_COLUMNS))
    counts = np.zeros(SWAY_BINS)
    pelvis = robot.IMU_INDEX["pelvis"]
    lf, rf = robot.IMU_INDEX["left_foot"], robot.IMU_INDEX["right_foot"]
    for _ in range(n):
        state = sim.step(ctrl.act(state))
        if sim.fallen:
            break
        t = float(state.t)
        if t >= start:
            u = t / T + 1e-9
            k = int((u - math.floor(u)) * SWAY_BINS) % SWAY_BINS
            rpy, w = state.imu_rpy, state.imu_gyro[pelvis]
            r, fl, fr = rpy[pelvis], rpy[lf], rpy[rf]
            sums[k] += (r[1], r[0], w[1], w[0], fl[1], fl[0], fr[1], fr[0])
            counts[k] += 1
    if sim.fallen or counts.min() == 0:
        out = np.zeros((SWAY_BINS, SWAY_COLUMNS))
    else:
        out = sums / counts[:, None]
    out.flags.writeable = False
    if len(_SWAY_CACHE) > 64:
        _SWAY_CACHE.clear()
    _SWAY_CACHE[key] = out
    return out


def run_trial(
    experiment: Experiment,
    genome: np.ndarray | None,
    seed: int,
    seconds: float | None = None,
    sim: Simulator | None = None,
    log: bool = False,
    push: tuple[float, tuple[float, float, float], float] | None = None,
    stratum: Stratum | None = None,
) -> TrialResult:
    """Run one trial of `experiment` with `genome`, stopping the moment the robot falls.

    Args:
        experiment: The arm (controller, perturbation ranges).
        genome: The 9 TFS parameters, or None to stand at `home`.
        seed: Perturbation seed (see `trial_seed`).
        seconds: Trial length [s]; default the experiment's.
        sim: A Simulator to reuse (its perturbation config must be the experiment's); a new
            one is built when None.
        log: Record the time series (`TrialResult.log`).
        push: Optional (start time [s], force [N], duration [s]) applied at the chest.
        stratum: The trial's place among its genome's trials (used when the experiment's
            perturbations are stratified; see `trial_stratum`).

    Returns:
        The trial's figures.
    """
    seconds = experiment.seconds if seconds is None else float(seconds)
    if sim is None:
        sim = Simulator(experiment.sim_config())
    ctrl = make_controller(experiment.controller, genome, sim)
    state = sim.reset(seed, stratum)
    ctrl.reset(state)
    n = round(seconds / sim.config.ctrl_dt)
    push_step = -1 if push is None else round(push[0] / sim.config.ctrl_dt)
    rec = _Recorder(sim, n) if log else None
    act = ctrl.act
    k = 0
    if rec is None and push is None:
        # The training loop: nothing but control and physics per step, and only the part of
        # the state the controller reads refreshed (all of it again when the loop ends).
        step = sim.step
        with sim.reading_only(ctrl.reads):
            while k < n:
                state = step(act(state))
                k += 1
                if sim.fallen:
                    break
    else:
        k = _run_logged(sim, act, state, n, push, push_step, rec)
    fell = sim.fallen
    time_s = min(k * sim.config.ctrl_dt, seconds) if fell else seconds
    d = sim.reference_xy() - sim.ref_start
    dx, dy = float(d[0]), float(d[1])
    summary = EpisodeSummary(dx_m=dx, dy_m=dy, time_s=time_s, fell=fell, duration_s=seconds,
                             flat_floor=sim.flat_floor)  # fmt: skip
    return TrialResult(
        seed=int(seed),
        dx_m=dx,
        dy_m=dy,
        time_s=time_s,
        fell=bool(fell),
        fitness={f: float(FITNESS[f](summary)) for f in _FITNESS_ORDER},
        perturbation=sim.perturbation.to_dict(),
        status="diverged" if sim.diverged else "ok",
        error=sim.diverged,
        sim_seconds=sim.time,
        log=None if rec is None else rec.arrays(k),
    )


def _run_logged(
    sim: Simulator,
    act: Callable[[RobotState], np.ndarray],
    state: RobotState,
    n: int,
    push: tuple[float, tuple[float, float, float], float] | None,
    push_step: int,
    rec: _Recorder | None,
) -> int:
    """The control loop with a push and/or a recorder; returns the control steps taken."""
    step = sim.step
    k = 0
    while k < n:
        if k == push_step and push is not None:
            sim.push(push[1], push[2])
        targets = act(state)
        if rec is not None:
            rec.before(k, targets)
        state = step(targets)
        k += 1
        if rec is not None:
            rec.after(k - 1)
        if sim.fallen:
            break
    return k


class _Recorder:
    """Time series of one trial, preallocated for the whole trial."""

    def __init__(self, sim: Simulator, n: int):
        self.sim = sim
        self.t = np.zeros(n)
        self.qpos = np.zeros((n, sim.model.nq))
        self.foot = np.zeros((n, 2, 3))
        self.ref = np.zeros((n, 2))
        self.rpy = np.zeros((n, 3))
        self.tilt = np.zeros(n)
        self.q = np.zeros((n, robot.DOF))
        self.targets = np.zeros((n, robot.DOF))

    def before(self, k: int, targets: np.ndarray) -> None:
        self.targets[k] = targets

    def after(self, k: int) -> None:
        s = self.sim
        self.t[k] = s.time
        self.qpos[k] = s.data.qpos
        self.foot[k] = s.foot_positions()
        self.ref[k] = s.reference_xy()
        self.rpy[k] = s.state.imu_rpy[_CHEST]
        self.tilt[k] = s.trunk_tilt_deg()
        self.q[k] = s.state.q

    def arrays(self, k: int) -> dict[str, np.ndarray]:
        log = {
            "t": self.t[:k],
            "qpos": self.qpos[:k],
            "foot_pos": self.foot[:k],
            "ref_xy": self.ref[:k],
            "trunk_rpy": self.rpy[:k],
            "tilt_deg": self.tilt[:k],
            "waist_q": self.q[:k][:, _WAIST],
            "waist_target": self.targets[:k][:, _WAIST],
            "q": self.q[:k],
            "targets": self.targets[:k],
            "joint_names": np.array(robot.JOINTS),
        }
        assert tuple(log) == TRIAL_LOG_KEYS
        return log


def aggregate_trials(trials: list[dict]) -> dict:
    """Means over trials (`TrialResult.to_dict` rows).

    Returns:
        dx_m, dy_m, abs_dy_m [m], time_s [s], fell (fraction), trials_up (count) and the
        mean of each fitness function.
    """
    return {
        "dx_m": float(np.mean([t["dx_m"] for t in trials])),
        "dy_m": float(np.mean([t["dy_m"] for t in trials])),
        "abs_dy_m": float(np.mean([abs(t["dy_m"]) for t in trials])),
        "time_s": float(np.mean([t["time_s"] for t in trials])),
        "fell": float(np.mean([t["fell"] for t in trials])),
        "trials_up": int(sum(not t["fell"] for t in trials)),
        "fitness": {
            k: float(np.mean([t["fitness"][k] for t in trials])) for k in trials[0]["fitness"]
        },
    }


def save_log(log: dict[str, np.ndarray], path: str | os.PathLike[str]) -> None:
    """Write a trial log as a plain .npz (no pickled objects), atomically."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **log)  # type: ignore[arg-type]
    atomic_write_bytes(path, buf.getvalue())


def is_trial_log(path: str | os.PathLike[str]) -> bool:
    """Whether `path` is a trial log that marta wrote (an npz holding `TRIAL_LOG_KEYS`)."""
    try:
        with np.load(path, allow_pickle=False) as npz:
            return set(TRIAL_LOG_KEYS) <= set(npz.files)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile):
        return False
