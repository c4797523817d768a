"""Fitness functions: FF1–FF4 of the thesis (§6.4.2, eq. 110–113) and our FF5–FF8.

Each is a pure function of an `EpisodeSummary`: the displacement of the reference point
(the midpoint of the two ankle joints in the ground plane, §6.4.3) and the time the robot
stayed up. dx, dy are in metres; the thesis multiplies them by 100, i.e. scores centimetres,
and adds seconds with a small weight.

`FITNESS` maps names to functions. Every trial (`rollout.TrialResult.fitness`, the
``fitness`` object of ``marta walk --json``) reports all of them, the thesis's four first;
`evaluate_all` defaults to `THESIS_FITNESS` (FF1–FF4).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from marta.errors import MartaInputError

__all__ = [
    "FF4_PENALTY",
    "FF4_PENALTY_BEFORE_S",
    "FITNESS",
    "THESIS_FITNESS",
    "EpisodeSummary",
    "evaluate_all",
    "ff1",
    "ff2",
    "ff3",
    "ff4",
    "ff5",
    "ff6",
    "ff7",
    "ff8",
    "fitness_of",
]

#: FF4's penalty (eq. 113) "applied when the robot fell before 15 seconds".
FF4_PENALTY = -30.0
#: A fall strictly before this time [s] earns `FF4_PENALTY`.
FF4_PENALTY_BEFORE_S = 15.0


@dataclass(frozen=True, slots=True)
class EpisodeSummary:
    """What a fitness function sees of one trial.

    Attributes:
        dx_m: Forward (+x) displacement of the mid-ankle reference point [m].
        dy_m: Lateral (+y, to the robot's left) displacement of that point [m].
        time_s: Time the robot stayed up [s]: the fall time, or ``duration_s`` if it did not
            fall; never more than ``duration_s``.
        fell: Whether the trial ended with a fall.
        duration_s: Trial length [s] (e.g. 35 s).
        flat_floor: Whether the trial walked the shipped flat floor (pushes and latency
            allowed), not a scene of its own (slopes, bumps, another contact model).

    Raises:
        ValueError: A non-finite number, time_s < 0, duration_s <= 0 or
            time_s > duration_s (beyond float rounding).
    """

    dx_m: float
    dy_m: float
    time_s: float
    fell: bool
    duration_s: float
    flat_floor: bool = True

    def __post_init__(self) -> None:
        for name in ("dx_m", "dy_m", "time_s", "duration_s"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"EpisodeSummary.{name} = {getattr(self, name)!r} is not finite")
        if self.duration_s <= 0.0:
            raise ValueError(f"EpisodeSummary.duration_s = {self.duration_s!r} must be > 0")
        if self.time_s < 0.0:
            raise ValueError(f"EpisodeSummary.time_s = {self.time_s!r} must be >= 0")
        # A step-counted time may exceed the duration by rounding (3500 * 0.01 != 35.0 in
        # some accumulations); more than that is a caller bug.
        if self.time_s > self.duration_s * (1.0 + 1e-9) + 1e-9:
            raise ValueError(
                f"EpisodeSummary.time_s = {self.time_s!r} exceeds duration_s = {self.duration_s!r}"
            )

    @property
    def t(self) -> float:
        """Time up, capped at the trial length [s] (the t of eq. 111–113)."""
        return min(self.time_s, self.duration_s)


def ff1(s: EpisodeSummary) -> float:
    """FF1, forward shift (eq. 110): 100·max(dx, 0); walking backwards scores 0."""
    return 100.0 * max(s.dx_m, 0.0)


def ff2(s: EpisodeSummary) -> float:
    """FF2, forward shift and time (eq. 111): 100·max(dx, 0) + 0.8·t."""
    return 100.0 * max(s.dx_m, 0.0) + 0.8 * s.t


def ff3(s: EpisodeSummary) -> float:
    """FF3, discount for diagonal walks (eq. 112): 100·(max(dx, 0) − |dy|) + 0.8·t."""
    return 100.0 * (max(s.dx_m, 0.0) - abs(s.dy_m)) + 0.8 * s.t


def ff4(s: EpisodeSummary) -> float:
    """FF4, stimulated diagonal (eq. 113).

    100·(dx + 0.25·√(dx² + dy²)) + 0.1·t + penalty, where penalty = −30 if the robot fell
    before 15 s (``fell`` and time_s < 15), else 0. Note dx is *not* clipped at 0 here, as
    in the thesis.
    """
    penalty = FF4_PENALTY if (s.fell and s.time_s < FF4_PENALTY_BEFORE_S) else 0.0
    return 100.0 * (s.dx_m + 0.25 * math.hypot(s.dx_m, s.dy_m)) + 0.1 * s.t + penalty


FitnessFn = Callable[[EpisodeSummary], float]

#: Name → fitness function. Higher is better for every entry.
#: FF5 weights (ours, opt-in; not a thesis function).
FF5_SURVIVAL_BONUS = 20.0
FF5_FALL_PENALTY = 20.0
FF5_LATERAL_WEIGHT = 0.5


def ff5(s: EpisodeSummary) -> float:
    """Survival-weighted forward progress (ours, opt-in: FF1-FF4 reward a dive).

    FF5 = 100·(max(dx, 0) − 0.5·|dy|)·(t/D)² + 20·(t/D) − 20·[fell]

    with D the trial length. The (t/D)² weight makes distance count only when it is walked,
    not dived: under FF4 a forward fall of 3.85 m at 8 s scores ≈ 452, more than a gait that
    walks 3 m in 35 s (≈ 379); under FF5 the dive scores ≈ 5 against the walk's ≈ 320.
    The survival bonus lets the first generations (which all fall) climb towards gaits that
    stay up at all, and the lateral term discounts walking in circles.
    """
    w = (s.t / s.duration_s) ** 2
    fwd = 100.0 * (max(s.dx_m, 0.0) - FF5_LATERAL_WEIGHT * abs(s.dy_m)) * w
    return fwd + FF5_SURVIVAL_BONUS * s.t / s.duration_s - (FF5_FALL_PENALTY if s.fell else 0.0)


#: FF6's least mean speed [m/s]: 7 m in a 35 s trial, the bar's flat-floor distance.
FF6_MIN_SPEED_M_S = 0.2


def ff6(s: EpisodeSummary) -> float:
    """FF5 with a speed floor (ours, opt-in): robust gaits learned under FF5 slow down.

    FF6 = FF5 − 100·max(0, 0.2·t − dx)·(t/D)²

    Below 0.2 m/s on average (the bar's 7 m in 35 s) every missing metre costs as much again
    as FF5 pays for a metre walked; above it FF6 is FF5. Under FF5 the trials that a
    disturbance makes risky reward walking slowly, and a 10-point survival difference
    outweighs a metre.
    """
    w = (s.t / s.duration_s) ** 2
    short = max(0.0, FF6_MIN_SPEED_M_S * s.t - s.dx_m)
    return ff5(s) - 100.0 * short * w


#: FF7's speed cap [m/s]: the bar's 0.2 m/s with a quarter of margin for disturbed floors.
FF7_MAX_SPEED_M_S = 0.25


def ff7(s: EpisodeSummary) -> float:
    """Survival first, speed only up to the bar's need (ours, opt-in: for hardening walkers).

    FF7 = 100·min(max(dx, 0) − 0.5·|dy|, 0.25·D)·(t/D)² + 20·(t/D) − 100·0.25·D·[fell]

    with D the trial length [s]: forward progress counts only up to 0.25 m/s on average, and a
    fall costs as much as a whole trial walked at that speed (500 in a 20 s trial). Under FF5
    a fall late in a trial costs less than a tenth of a metre per trial of extra speed, so
    robust-stage picks that walk 1.3x faster than the bar needs stayed up in only 12-26 of
    30 fresh trials (RESULTS §14); under FF7 a 4 % speed-up over 30 trials is worth one
    fall, and none beyond the cap. Not for a first search: from walkers that fall in most
    trials, standing still (20 per trial) would win.
    """
    d = s.duration_s
    w = (s.t / d) ** 2
    fwd = min(max(s.dx_m, 0.0) - FF5_LATERAL_WEIGHT * abs(s.dy_m), FF7_MAX_SPEED_M_S * d)
    fall = 100.0 * FF7_MAX_SPEED_M_S * d if s.fell else 0.0
    return 100.0 * fwd * w + FF5_SURVIVAL_BONUS * s.t / d - fall


def ff8(s: EpisodeSummary) -> float:
    """FF6 on the flat floor, FF5 elsewhere (ours, opt-in): speed where the bar asks for it.

    The bar asks for 7 m in 35 s on the flat floor only. FF6's speed floor on every trial
    bought speed with falls: from seed 3's pick it walked 2.4 m in 20 s but stayed up 14.7
    s of 20 (RESULTS §22), since on slopes and bumps too every missing metre cost as much
    as a fall. Here the floor applies where there is no scene of the trial's own (the flat
    floor, with or without a push or latency), and slopes and bumps are scored as FF5.
    """
    return ff6(s) if s.flat_floor else ff5(s)


FITNESS: dict[str, FitnessFn] = {
    "FF1": ff1, "FF2": ff2, "FF3": ff3, "FF4": ff4, "FF5": ff5, "FF6": ff6, "FF7": ff7,
    "FF8": ff8,
}  # fmt: skip
#: The four fitness functions of the thesis, reported for every trial.
THESIS_FITNESS: tuple[str, ...] = ("FF1", "FF2", "FF3", "FF4")


def fitness_of(name: str) -> FitnessFn:
    """Look a fitness function up by name (case-insensitive, e.g. ``"FF4"`` or ``"ff4"``).

    Raises:
        MartaInputError: Unknown name; the message lists the allowed names.
    """
    key = name.strip().upper() if isinstance(name, str) else name
    try:
        return FITNESS[key]
    except (KeyError, TypeError):
        raise MartaInputError(
            f"fitness: {name!r} is not one of {', '.join(sorted(FITNESS))}"
        ) from None


def evaluate_all(
    summary: EpisodeSummary, names: Iterable[str] = THESIS_FITNESS
) -> dict[str, float]:
    """Evaluate several fitness functions on one trial.

    Args:
        summary: The trial.
        names: Which functions (default FF1–FF4, in that order).

    Returns:
        ``{name: value}`` in the order of ``names``.
    """
    return {n: float(fitness_of(n)(summary)) for n in names}
