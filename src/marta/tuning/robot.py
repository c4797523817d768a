"""Waist PID tuning on the simulated robot (thesis §7.1.1–7.1.2) and ``marta tune``.

The plant-agnostic tuners in :mod:`marta.tuning.ziegler_nichols` and
:mod:`marta.tuning.qlearning` get their robot plants here. Every plant is the robot standing
at ``home`` with no gait, perturbations off, and only the tuned waist DOF moving (the other
two held at ``home``, as the thesis tuned one joint at a time); one reused `Simulator` makes
every figure deterministic.

* **Ultimate gain** (Table 2): :meth:`WaistPlant.simulate_p` closes a P-only loop from the
  chest-IMU angle about the joint's axis (`robot.WAIST_IMU_AXIS`) to the joint's target,
  set-point at the home chest angle, excited by a short pulse. Above the critical gain the
  servo saturates into a bounded limit cycle, so the search finds Ku without a fall (a fall
  still counts as "growing"). ``kp = 0.6 Ku``, ``ki = kp/(0.5 Tu)``, ``kd = kp·0.125 Tu``.
* **Step response** (Table 1): :meth:`WaistPlant.simulate_step` steps the joint's target open
  loop. The standard PID row ``kp = 1.2 T/(K L)``, ``ki = kp/(2 L)``, ``kd = kp·0.5 L`` is
  used (the thesis prints 0.9 T/L, a repeat of the PI row), divided by the static plant gain
  K. The underdamped servo makes the response overshoot; overshoots up to
  :data:`STEP_MAX_OVERSHOOT` are accepted and reported (the rule then applies outside its
  assumptions).
* **Q-learning** (§7.1.2): :func:`marta.tuning.qlearning.qlearning_tuning` with the thesis's
  7 actions, ε = 0.6, α = 0.1, γ = 0.9, from this joint's ultimate-gain gains, on the grid
  :data:`ROBOT_STEPS`, scored by :class:`RobotReward`; the answer is the best state seen.
  With Q starting at 0 and every reward negative, the search is a local, exploration-led
  search around the start.

Units: our PID (:class:`marta.control.pid.PID`) is continuous, kp [rad/rad], ki [1/s],
kd [s]; the thesis's gains are per 50 ms V-REP step (see `marta.control.waist`).
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from marta import robot
from marta.atomic import atomic_write_json
from marta.control.decoupled import ControllerConfig
from marta.control.pid import PID
from marta.control.waist import (
    TABLE7_GAINS,
    THESIS_QLEARNING_PITCH,
    WaistConfig,
    from_discrete,
)
from marta.errors import MartaInputError
from marta.progress import progress as progress_bar
from marta.sim import PerturbationConfig, SimConfig, Simulator
from marta.tuning.qlearning import THESIS_START_GAINS, THESIS_STEPS, qlearning_tuning
from marta.tuning.ziegler_nichols import PIDGains, find_ultimate_gain, fit_step_response

__all__ = [
    "METHODS",
    "ROBOT_STEPS",
    "RobotReward",
    "TuneResult",
    "WaistPlant",
    "robot_reward",
    "tune",
]

#: Methods of ``marta tune --method``.
METHODS: tuple[str, ...] = ("zn-ultimate", "zn-step", "qlearning")

# ---- ultimate-gain plant ---------------------------------------------------------------
#: P-gain search range [rad/rad]; its lowest gains decay on every waist DOF.
ULTIMATE_KP_RANGE: tuple[float, float] = (0.5, 50.0)
#: Record length of one P-only run [s]: enough periods for the amplitude-ratio fit.
ULTIMATE_SECONDS = 3.0
#: Excitation: a pulse added to the joint target, small enough that the loop starts in its
#: linear range [rad].
PULSE_RAD = 0.01
#: Pulse length [s].
PULSE_S = 0.05

# ---- step plant --------------------------------------------------------------------------
#: Open-loop target step [rad]. Positive on every DOF: a backward waist-pitch step tips the
#: whole robot slowly backwards, so its response never settles.
STEP_RAD = 0.05
#: Step record length [s]: long enough for the servo and the body lean to settle.
STEP_SECONDS = 1.5
#: Largest overshoot of the step response accepted for the tangent fit (fraction).
STEP_MAX_OVERSHOOT = 0.4


def _rounded(values: Any, digits: int | None = 12) -> tuple[float, float, float]:
    """(kp, ki, kd) as floats, rounded to `digits` decimals (None: not rounded)."""
    kp, ki, kd = (float(v) if digits is None else round(float(v), digits) for v in values)
    return kp, ki, kd


# ---- Q-learning ----------------------------------------------------------------------------
#: Grid steps (kp, ki [1/s], kd [s]): the thesis's (0.1, 0.001, 0.1) per-step steps at its
#: 50 ms control step, i.e. `from_discrete(THESIS_STEPS)` = (0.1, 0.02, 0.005).
ROBOT_STEPS: tuple[float, float, float] = _rounded(from_discrete(THESIS_STEPS))
#: The thesis's start gains in continuous units, used if the ZN start cannot be measured.
THESIS_START_CONTINUOUS: tuple[float, float, float] = _rounded(
    from_discrete(THESIS_START_GAINS.as_tuple())
)
#: Actions per Q-learning episode (the thesis does not give it; the generic default is 10):
#: 20 lets one episode reach kp ± 2 or kd ± 0.1 s from the start.
STEPS_PER_EPISODE = 20
#: Seed of the reward's push sequence. Part of the reward's definition (not the learner's
#: seed), so runs with different learner seeds optimise the same objective.
REWARD_SEED = 0
#: Reward episode length [s]: the last push at ~8.1 s has ~0.9 s to settle.
REWARD_SECONDS = 9.0
#: Number of pushes per reward episode, one a second from t = 1 s (plus a seeded jitter).
#: Eight random-sign pushes contain both easy (alternating) and hard (two the same way in a
#: row) patterns, so the reward does not hinge on one lucky or unlucky pair.
REWARD_PUSHES = 8
#: Push length [s] (the ``marta stand --push-n`` pulse).
PUSH_S = 0.1
#: Per joint: pushed body, unit direction (world frame) and largest force [N]. Each force
#: stays well below the push that tips the standing robot whatever its waist does, so the
#: reward ranks how well the gains hold the trunk, not whole-body balance (which the waist
#: cannot own, and where the outcome flips between "fell" and "stood" with tiny kp changes).
PUSH_SPEC: dict[str, tuple[str, tuple[float, float, float], float]] = {
    "waist_pitch": ("chest", (1.0, 0.0, 0.0), 6.0),  # fore-aft on the chest
    "waist_roll": ("chest", (0.0, 1.0, 0.0), 18.0),  # sideways on the chest
    # A fore-aft push on one forearm, 0.15 m beside the waist axis, twists the trunk.
    "waist_yaw": ("left_forearm", (1.0, 0.0, 0.0), 8.0),
}
#: Error counted for every control step after a fall [deg] (the fall criterion's tilt).
FALL_ERROR_DEG = robot.FALL_TILT_DEG

_UNITS = {"kp": "rad/rad", "ki": "1/s", "kd": "s"}


def _check_joint(joint: str) -> int:
    """The chest-IMU column (`robot.WAIST_IMU_AXIS`) the waist DOF `joint` is tuned on."""
    axes = robot.WAIST_IMU_AXIS
    if joint not in axes:
        raise MartaInputError(f"joint {joint!r} is not a waist DOF; allowed: {', '.join(axes)}")
    return axes[joint]


def _tuning_sim(sim: Simulator | None) -> Simulator:
    if sim is None:
        return Simulator(SimConfig(perturbation=PerturbationConfig()))
    if sim.config.perturbation != PerturbationConfig():
        raise MartaInputError("tuning needs a Simulator with perturbations off")
    return sim


class WaistPlant:
    """Open- and closed-loop experiments on one waist DOF of the standing robot.

    Args:
        joint: ``waist_pitch``, ``waist_roll`` or ``waist_yaw``.
        sim: Simulator to reuse (perturbations must be off); a new one when None.
    """

    def __init__(self, joint: str, sim: Simulator | None = None) -> None:
        self.axis = _check_joint(joint)
        self.joint = joint
        self.sim = _tuning_sim(sim)
        self.idx = robot.JOINT_INDEX[joint]
        self.home = float(self.sim.home_targets[self.idx])
        self.dt = self.sim.config.ctrl_dt
        self.runs = 0

    def simulate_p(
        self,
        kp: float,
        seconds: float = ULTIMATE_SECONDS,
        pulse_rad: float = PULSE_RAD,
        pulse_s: float = PULSE_S,
    ) -> tuple[np.ndarray, np.ndarray]:
        """P-only closed loop after a pulse on the joint target.

        Args:
            kp: Proportional gain [rad of joint target per rad of chest angle].
            seconds: Record length [s].
            pulse_rad: Pulse added to the joint target [rad].
            pulse_s: Pulse length [s].

        Returns:
            ``(t [s], y [rad])``, the chest angle about the joint's axis after each control
            step; a fall or diverged physics ends the record with ``inf`` (read as growing).
        """
        sim = self.sim
        state = sim.reset(0)
        # Set-point = the home chest angle: the loop starts at rest and only the pulse
        # excites it (set-point 0 would add a kp-sized step from the home lean).
        y0 = float(state.imu_rpy[0, self.axis])
        pid = PID(
            kp,
            0.0,
            0.0,
            self.dt,
            float(sim.ctrl_low[self.idx]) - self.home,
            float(sim.ctrl_high[self.idx]) - self.home,
        )
        targets = sim.home_targets.copy()
        n = round(seconds / self.dt)
        n_pulse = round(pulse_s / self.dt)
        t = np.zeros(n)
        y = np.zeros(n)
        self.runs += 1
        for k in range(n):
            u = pid.update(y0, float(state.imu_rpy[0, self.axis]))
            targets[self.idx] = self.home + u + (pulse_rad if k < n_pulse else 0.0)
            state = sim.step(targets)
            t[k] = state.time
            y[k] = state.imu_rpy[0, self.axis]
            if sim.fallen:
                y[k] = math.inf
                return t[: k + 1], y[: k + 1]
        return t, y

    def simulate_step(
        self, u_step: float = STEP_RAD, seconds: float = STEP_SECONDS
    ) -> tuple[np.ndarray, np.ndarray]:
        """Open-loop step of the joint target at t = 0.

        Args:
            u_step: Target step [rad].
            seconds: Record length [s].

        Returns:
            ``(t [s], y [rad])`` from t = 0 (the instant of the step, chest angle at rest)
            to ``seconds``; non-finite samples if the robot fell.
        """
        sim = self.sim
        state = sim.reset(0)
        targets = sim.home_targets.copy()
        targets[self.idx] = self.home + u_step
        n = round(seconds / self.dt)
        t = np.zeros(n + 1)
        y = np.zeros(n + 1)
        y[0] = state.imu_rpy[0, self.axis]
        self.runs += 1
        for k in range(1, n + 1):
            state = sim.step(targets)
            t[k] = state.time
            y[k] = state.imu_rpy[0, self.axis]
            if sim.fallen:
                y[k:] = math.nan
                break
        return t, y


@dataclass(frozen=True)
class Push:
    """One push of the reward episode.

    Attributes:
        t: Start time [s].
        force: World-frame force [N].
        body: Pushed body.
    """

    t: float
    force: tuple[float, float, float]
    body: str


def push_sequence(joint: str, seed: int = REWARD_SEED) -> tuple[Push, ...]:
    """The seeded pushes of the reward episode for one waist DOF.

    Push i starts at 1 + i + U(0, 0.2) s; its force is ±U(0.5, 1)·F_max along the joint's
    :data:`PUSH_SPEC` direction, the sign drawn at random.

    Args:
        joint: Waist DOF.
        seed: Seed of the draw.

    Returns:
        :data:`REWARD_PUSHES` pushes, in time order.
    """
    _check_joint(joint)
    body, direction, f_max = PUSH_SPEC[joint]
    rng = np.random.default_rng(seed)
    out = []
    for i in range(REWARD_PUSHES):
        jitter = float(rng.uniform(0.0, 0.2))
        mag = float(rng.uniform(0.5, 1.0)) * f_max * (1.0 if rng.random() < 0.5 else -1.0)
        force = (mag * direction[0], mag * direction[1], mag * direction[2])
        out.append(Push(round(1.0 + i + jitter, 2), force, body))
    return tuple(out)


class RobotReward:
    """Q-learning reward: how steadily the gains hold the trunk of the pushed, standing robot.

    ``reward(gains) = −RMS(e)`` [deg], where e is the chest-IMU angle about the joint's axis
    minus the waist controller's set-point (0 for pitch and roll: trunk vertical; the start
    heading for yaw), sampled every control step of a :data:`REWARD_SECONDS` episode with
    the pushes of :func:`push_sequence`; every step after a fall counts as
    :data:`FALL_ERROR_DEG`. The loop is the production waist controller (derivative filter,
    rate gyro, anti-windup, joint-range limits), so the learnt gains are judged on what they
    will actually run on. Deterministic (perturbations off), so
    :func:`~marta.tuning.qlearning.qlearning_tuning` caches it per state.

    Args:
        joint: Waist DOF whose gains are scored.
        seed: Seed of the push sequence.
        sim: Simulator to reuse (perturbations off); a new one when None.
        seconds: Episode length [s].
    """

    def __init__(
        self,
        joint: str,
        seed: int = REWARD_SEED,
        sim: Simulator | None = None,
        seconds: float = REWARD_SECONDS,
    ) -> None:
        self.axis = _check_joint(joint)
        self.joint = joint
        self.seed = int(seed)
        self.sim = _tuning_sim(sim)
        self.seconds = float(seconds)
        self.pushes = push_sequence(joint, seed)
        self.evaluations = 0

    def evaluate(self, gains: PIDGains | tuple[float, float, float]) -> dict[str, Any]:
        """Run the episode and return its figures.

        Args:
            gains: (kp [rad/rad], ki [1/s], kd [s]).

        Returns:
            ``{"reward", "rms_deg", "max_deg", "fell", "time_up_s"}``.
        """
        from marta.rollout import make_controller

        g = gains.as_tuple() if isinstance(gains, PIDGains) else _rounded(gains, None)
        sim = self.sim
        waist = WaistConfig.make({self.joint: "PID"}, {self.joint: g})
        ctrl = make_controller(ControllerConfig(waist=waist), None, sim)
        state = sim.reset(0)
        ctrl.reset(state)
        ref = float(state.imu_rpy[0, 2]) if self.axis == 2 else 0.0
        dt = sim.config.ctrl_dt
        n = round(self.seconds / dt)
        at = {round(p.t / dt): p for p in self.pushes}
        err = np.full(n, FALL_ERROR_DEG)
        k_up = n
        self.evaluations += 1
        for k in range(n):
            p = at.get(k)
            if p is not None:
                sim.push(p.force, PUSH_S, p.body)
            state = sim.step(ctrl.act(state))
            if sim.fallen:
                k_up = k
                break
            err[k] = math.degrees(float(state.imu_rpy[0, self.axis]) - ref)
        rms = float(np.sqrt(np.mean(err * err)))
        return {
            "reward": -rms,
            "rms_deg": rms,
            "max_deg": float(np.max(np.abs(err))),
            "fell": k_up < n,
            "time_up_s": k_up * dt,
        }

    def __call__(self, gains: PIDGains) -> float:
        """``−RMS`` chest error [deg] of the episode (higher is better)."""
        return float(self.evaluate(gains)["reward"])


def robot_reward(
    joint: str = "waist_pitch", seed: int = REWARD_SEED, sim: Simulator | None = None
) -> RobotReward:
    """The robot reward for `PIDTuningEnv(reward_fn=...)` or `qlearning_tuning`.

    Args:
        joint: Waist DOF.
        seed: Seed of the push sequence.
        sim: Simulator to reuse (perturbations off).

    Returns:
        A :class:`RobotReward`.
    """
    return RobotReward(joint, seed, sim)


# ------------------------------------------------------------------------------ tune
def _say(show: bool, message: str) -> None:
    """One stage line on stderr."""
    if show:
        print(f"tune: {message}", file=sys.stderr, flush=True)


def _zn_ultimate(plant: WaistPlant, show: bool) -> dict[str, Any]:
    n_sweep, max_bisect = 12, 25
    lo, hi = ULTIMATE_KP_RANGE
    _say(
        show,
        f"zn-ultimate {plant.joint}: P-only runs of {ULTIMATE_SECONDS:g} s, kp swept in "
        f"[{lo:g}, {hi:g}] then bisected (at most {n_sweep + max_bisect + 1} runs)",
    )
    with progress_bar(
        n_sweep + max_bisect + 1, desc=f"zn-ultimate {plant.joint}", unit="run", quiet=not show
    ) as bar:

        def simulate_p(kp: float) -> tuple[np.ndarray, np.ndarray]:
            bar.update(1)
            bar.set_postfix_str(f"kp {kp:.3g}")
            return plant.simulate_p(kp)

        res = find_ultimate_gain(
            simulate_p, *ULTIMATE_KP_RANGE, n_sweep=n_sweep, max_bisect=max_bisect
        )
    if res.found:
        _say(show, f"zn-ultimate {plant.joint}: Ku = {res.ku:.4g}, Tu = {res.tu:.4g} s")
    else:
        _say(show, f"zn-ultimate {plant.joint}: no ultimate gain ({res.reason})")
    out: dict[str, Any] = {"found": res.found, "reason": res.reason}
    if res.found and res.gains is not None:
        out.update(res.gains.to_dict())
    out.update(
        ku=res.ku,
        tu=res.tu,
        kp_range=list(ULTIMATE_KP_RANGE),
        simulations=len(res.evaluations),
        # [kp, class, per-period amplitude ratio] of every P-only run (null: not measurable).
        evaluations=[
            [e.kp, e.cls, e.ratio if math.isfinite(e.ratio) else None] for e in res.evaluations
        ],
        rule="kp = 0.6 Ku, ki = kp/(0.5 Tu), kd = kp*0.125 Tu (thesis Table 2)",
        excitation=f"{PULSE_RAD} rad pulse on the {plant.joint} target for {PULSE_S} s",
    )
    return out


def _zn_step(plant: WaistPlant, show: bool) -> dict[str, Any]:
    _say(
        show,
        f"zn-step {plant.joint}: open-loop {STEP_RAD} rad target step, {STEP_SECONDS:g} s",
    )
    t, y = plant.simulate_step(STEP_RAD)
    res = fit_step_response(t, y, STEP_RAD, max_overshoot=STEP_MAX_OVERSHOOT)
    if res.found:
        _say(show, f"zn-step {plant.joint}: L = {res.L:.4g} s, T = {res.T:.4g} s, K = {res.K:.4g}")
    else:
        _say(show, f"zn-step {plant.joint}: no tangent fit ({res.reason})")
    out: dict[str, Any] = {"found": res.found, "reason": res.reason}
    if res.found and res.gains is not None:
        out.update(res.gains.to_dict())
        gain = res.K if res.K is not None else math.nan
        overshoot = max(0.0, float(np.max((y - y[0]) / (gain * STEP_RAD))) - 1.0)
        out["overshoot"] = overshoot
        if overshoot > 0.1:
            out["note"] = (
                f"response overshoots {100 * overshoot:.0f} % (underdamped servo), so it is not "
                "strictly S-shaped; the tangent rule is applied outside its assumptions"
            )
    out.update(
        L=res.L,
        T=res.T,
        K=res.K,
        u_step_rad=STEP_RAD,
        rule="kp = 1.2 T/(K L), ki = kp/(2 L), kd = kp*0.5 L (standard ZN step rule; "
        "divided by the plant gain K = d(chest angle)/d(waist target))",
    )
    return out


def _qlearning(
    plant: WaistPlant, episodes: int, seed: int, show: bool, curve_path: Path | None
) -> dict[str, Any]:
    zn = _zn_ultimate(plant, show)
    if zn["found"]:
        start = PIDGains(zn["kp"], zn["ki"], zn["kd"])
        source = "zn-ultimate"
    else:
        start = PIDGains(*THESIS_START_CONTINUOUS)
        source = f"thesis §7.1.2 start in continuous units (zn-ultimate failed: {zn['reason']})"
    reward = RobotReward(plant.joint, REWARD_SEED, plant.sim)
    _say(
        show,
        f"qlearning {plant.joint}: {episodes} episodes x {STEPS_PER_EPISODE} actions from "
        f"kp {start.kp:.4g}, ki {start.ki:.4g}, kd {start.kd:.4g} ({source}); "
        f"each new state costs one {REWARD_SECONDS:g} s pushed episode",
    )
    with progress_bar(
        episodes, desc=f"qlearning {plant.joint}", unit="episode", quiet=not show
    ) as bar:

        def on_episode(rec: Any) -> None:
            bar.update(1)
            bar.set_postfix_str(f"best reward {rec.best_reward:.4f}")

        res = qlearning_tuning(
            reward,
            start_gains=start,
            steps=ROBOT_STEPS,
            episodes=episodes,
            steps_per_episode=STEPS_PER_EPISODE,
            epsilon=0.6,
            alpha=0.1,
            gamma=0.9,
            seed=seed,
            callback=on_episode,
        )
    best = res.best_gains
    _say(show, f"qlearning {plant.joint}: scoring the start and the best gains")
    start_eval = reward.evaluate(start)
    best_eval = reward.evaluate(best)
    out: dict[str, Any] = {"found": True, "reason": "best state seen by reward"}
    out.update(best.to_dict())
    out.update(
        episodes=res.episodes,
        reward=res.best_reward,
        start={**start.to_dict(), "source": source, "reward": start_eval["reward"]},
        tilt_rms_deg=best_eval["rms_deg"],
        tilt_max_deg=best_eval["max_deg"],
        fell=best_eval["fell"],
        greedy=res.greedy_gains.to_dict(),
        q_table_size=res.q_table_size,
        reward_evaluations=res.reward_evaluations,
        steps=list(ROBOT_STEPS),
        steps_per_episode=STEPS_PER_EPISODE,
        epsilon=0.6,
        alpha=0.1,
        gamma=0.9,
        seed=seed,
        reward_definition=(
            f"-RMS chest {('roll', 'pitch', 'yaw')[plant.axis]} error [deg] over "
            f"{REWARD_SECONDS} s standing with {REWARD_PUSHES} seeded {PUSH_S} s pushes "
            f"(seed {REWARD_SEED}) of up to {PUSH_SPEC[plant.joint][2]} N on the "
            f"{PUSH_SPEC[plant.joint][0]}; {FALL_ERROR_DEG} deg per step after a fall"
        ),
        curve=[[r.episode, r.ret, r.best_reward] for r in res.curve],
        curve_csv=None,
    )
    if curve_path is not None:
        written = res.save_curve_csv(curve_path)
        out["curve_csv"] = str(written)
    return out


@dataclass(frozen=True)
class TuneResult:
    """What `tune` found for one waist DOF.

    Attributes:
        method: ``"zn-ultimate"``, ``"zn-step"`` or ``"qlearning"``.
        joint: The tuned waist DOF.
        kp: Proportional gain [rad/rad].
        ki: Integral gain [1/s].
        kd: Derivative gain [s].
        found: Whether the method produced gains (always true: `tune` raises otherwise).
        reason: The method's one-line account of how it ended.
        details: The method's own figures, in output order: ``ku``, ``tu``, ``evaluations``
            ... (zn-ultimate); ``L``, ``T``, ``K``, ``overshoot`` ... (zn-step);
            ``episodes``, ``reward``, ``start``, ``curve``, ``curve_csv`` ... (qlearning).
        table7: The thesis's Table 7 gains of `joint`, continuous units.
        thesis_qlearning: The thesis's Q-learning pitch gains (waist_pitch only).
        out: The gains file written, if any.
    """

    method: str
    joint: str
    kp: float
    ki: float
    kd: float
    found: bool
    reason: str
    details: Mapping[str, Any] = field(default_factory=dict)
    table7: tuple[float, float, float] = (0.0, 0.0, 0.0)
    thesis_qlearning: tuple[float, float, float] | None = None
    out: str | None = None

    @property
    def gains(self) -> PIDGains:
        """``(kp, ki, kd)`` as `PIDGains`."""
        return PIDGains(self.kp, self.ki, self.kd)

    def to_dict(self) -> dict[str, Any]:
        """The ``marta tune --json`` object (keys in this order, JSON-ready)."""
        d: dict[str, Any] = {
            "method": self.method,
            "joint": self.joint,
            "kp": self.kp,
            "ki": self.ki,
            "kd": self.kd,
            "found": self.found,
            "reason": self.reason,
            **self.details,
            "units": dict(_UNITS),
            "table7": list(self.table7),
        }
        if self.thesis_qlearning is not None:
            d["thesis_qlearning"] = list(self.thesis_qlearning)
        if self.out is not None:
            d["out"] = self.out
        return d


def tune(
    method: str,
    joint: str = "waist_pitch",
    episodes: int = 20,
    seed: int = 0,
    out: str | os.PathLike[str] | None = None,
    progress: bool = True,
    sim: Simulator | None = None,
) -> TuneResult:
    """Tune one waist DOF's PID on the standing robot (``marta tune``).

    Args:
        method: ``"zn-ultimate"``, ``"zn-step"`` or ``"qlearning"``.
        joint: ``"waist_pitch"``, ``"waist_roll"`` or ``"waist_yaw"``.
        episodes: Q-learning episodes (`STEPS_PER_EPISODE` actions each); ignored by the ZN
            methods.
        seed: Q-learning's exploration seed; ignored by the (deterministic) ZN methods.
        out: If given, the gains file to write (atomically), in the `load_gains_file` form
            ``{"gains": {joint: [kp, ki, kd]}, "method": ..., "provenance": ...}``; the
            Q-learning curve goes beside it as ``<stem>_curve.csv``.
        progress: Print a line per stage and a progress display (`marta.progress`) on
            stderr.
        sim: Simulator to reuse (perturbations off); a new one when None.

    Returns:
        The gains (continuous: kp [rad/rad], ki [1/s], kd [s]) and the method's figures;
        `TuneResult.to_dict` is the command's JSON.

    Raises:
        MartaInputError: Unknown method or joint, episodes < 1, or the method produced no
            gains (no oscillation in the kp range, response not S-shaped), with the reason.
    """
    if method not in METHODS:
        raise MartaInputError(f"method {method!r} is unknown; allowed: {', '.join(METHODS)}")
    _check_joint(joint)
    if isinstance(episodes, bool) or not isinstance(episodes, int) or not 1 <= episodes <= 100000:
        raise MartaInputError(f"episodes = {episodes!r} must be an integer in [1, 100000]")
    out_path = None if out is None else Path(out)
    plant = WaistPlant(joint, sim)
    if method == "zn-ultimate":
        body = _zn_ultimate(plant, progress)
    elif method == "zn-step":
        body = _zn_step(plant, progress)
    else:
        curve = None if out_path is None else out_path.with_name(out_path.stem + "_curve.csv")
        body = _qlearning(plant, episodes, seed, progress, curve)
    if not body["found"]:
        raise MartaInputError(f"{method} on {joint} found no gains: {body['reason']}")
    kp, ki, kd = body.pop("kp"), body.pop("ki"), body.pop("kd")
    found, reason = body.pop("found"), body.pop("reason")
    result = TuneResult(
        method=method,
        joint=joint,
        kp=kp,
        ki=ki,
        kd=kd,
        found=found,
        reason=reason,
        details=body,
        # The thesis's figures in the same continuous units, for comparison.
        table7=_rounded(TABLE7_GAINS[joint]),
        thesis_qlearning=_rounded(THESIS_QLEARNING_PITCH) if joint == "waist_pitch" else None,
    )
    if out_path is None:
        return result
    cmd = f"marta tune --method {method} --joint {joint}"
    if method == "qlearning":
        cmd += f" --episodes {episodes} --seed {seed}"
    cmd += f" --out {out_path}"
    provenance = {
        "command": cmd,
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "episodes": episodes if method == "qlearning" else None,
        "seed": seed if method == "qlearning" else None,
        "plant": "standing at home, no gait, perturbations off, other waist DOFs fixed",
    }
    doc = {
        "gains": {joint: [result.kp, result.ki, result.kd]},
        "method": method,
        "joint": joint,
        "units": dict(_UNITS),
        "provenance": provenance,
        "result": {k: v for k, v in result.to_dict().items() if k != "curve"},
    }
    atomic_write_json(out_path, doc)
    _say(progress, f"wrote {out_path}")
    return replace(result, out=str(out_path))
