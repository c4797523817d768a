"""Ziegler–Nichols PID tuning (thesis §3.1.2.1, Tables 1 and 2; used in §7.1.1).

Two layers, kept apart so each can be tested on its own:

* The *table rules* :func:`zn_ultimate_rule` (Table 2, "frequency response" / ultimate gain)
  and :func:`zn_step_rule` (Table 1, step response) turn plant figures into
  :class:`PIDGains`.
* The *procedures* measure those figures on a closed loop that the caller simulates:
  :func:`find_ultimate_gain` sweeps and bisects a P-only gain until the oscillation neither
  decays nor grows; :func:`fit_step_response` / :func:`step_response_tuning` fit the
  tangent-at-inflection model to an open-loop S-shaped step response.

The procedures never see the robot: they call a plant-agnostic callable, so the same code
tunes a synthetic transfer function in the tests and the MuJoCo waist joint in production.

Gains follow the parallel form used by the thesis (eqs. 64–70)::

    u = kp * e + ki * ∫e dt + kd * de/dt,   ki = kp / Ti,   kd = kp * Td.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, NamedTuple

import numpy as np

from marta.control.pid import gains_from_standard
from marta.errors import MartaInputError, SimulationDivergedError

ControllerKind = Literal["P", "PI", "PID"]
CONTROLLER_KINDS: tuple[str, ...] = ("P", "PI", "PID")

#: Oscillation classes returned by :func:`classify_oscillation`.
DECAYING = "decaying"
SUSTAINED = "sustained"
GROWING = "growing"
NO_OSCILLATION = "none"


@dataclass(frozen=True)
class PIDGains:
    """Parallel-form PID gains ``u = kp e + ki ∫e dt + kd de/dt``.

    Attributes:
        kp: Proportional gain [output units per error unit, e.g. N·m/rad].
        ki: Integral gain [output units per (error unit · s)].
        kd: Derivative gain [output units per (error unit / s)].
    """

    kp: float
    ki: float
    kd: float

    @property
    def ti(self) -> float:
        """Integral time Ti = kp / ki [s]; ``inf`` when there is no integral action."""
        return self.kp / self.ki if self.ki != 0.0 else math.inf

    @property
    def td(self) -> float:
        """Derivative time Td = kd / kp [s]; 0 when kp is 0."""
        return self.kd / self.kp if self.kp != 0.0 else 0.0

    def as_tuple(self) -> tuple[float, float, float]:
        """Return ``(kp, ki, kd)``."""
        return (self.kp, self.ki, self.kd)

    def to_dict(self) -> dict[str, float]:
        """Return ``{"kp", "ki", "kd"}`` (the keys of the ``marta tune --json`` contract)."""
        return {"kp": self.kp, "ki": self.ki, "kd": self.kd}

    @classmethod
    def from_time_constants(cls, kp: float, ti: float = math.inf, td: float = 0.0) -> PIDGains:
        """Build gains from the textbook (kp, Ti, Td) form used in Tables 1 and 2.

        Args:
            kp: Proportional gain.
            ti: Integral time [s]; ``inf`` means no integral action.
            td: Derivative time [s].

        Returns:
            The equivalent parallel-form gains (ki = kp/Ti, kd = kp·Td), computed by
            `marta.control.pid.gains_from_standard`. A negative kp (a plant with negative
            static gain, see :func:`zn_step_rule`) flips the sign of all three gains.

        Raises:
            MartaInputError: Ti <= 0 or NaN, or a negative or non-finite Td.
        """
        sign = -1.0 if kp < 0 else 1.0
        kp_abs, ki, kd = gains_from_standard(abs(float(kp)), float(ti), float(td))
        return cls(kp=sign * kp_abs, ki=sign * ki, kd=sign * kd)


def _check_kind(kind: str) -> None:
    if kind not in CONTROLLER_KINDS:
        raise MartaInputError(f"kind must be one of {', '.join(CONTROLLER_KINDS)}, got {kind!r}")


def _check_positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise MartaInputError(f"{name} must be a finite number > 0, got {value!r}")


def zn_ultimate_rule(ku: float, tu: float, kind: ControllerKind = "PID") -> PIDGains:
    """Ziegler–Nichols ultimate-gain rule (thesis Table 2).

    ========  =========  ==========  ==========
    kind      kp         Ti          Td
    ========  =========  ==========  ==========
    P         0.5 Ku     ∞           0
    PI        0.45 Ku    Tu / 1.2    0
    PID       0.6 Ku     0.5 Tu      0.125 Tu
    ========  =========  ==========  ==========

    Args:
        ku: Ultimate (critical) proportional gain, the P gain at which the loop oscillates
            with constant amplitude.
        tu: Ultimate period of that oscillation [s].
        kind: Controller type, ``"P"``, ``"PI"`` or ``"PID"``.

    Returns:
        Parallel-form gains with ki = kp/Ti and kd = kp·Td.

    Raises:
        MartaInputError: ``ku`` or ``tu`` not positive and finite, or unknown ``kind``.
    """
    _check_kind(kind)
    _check_positive("ku", ku)
    _check_positive("tu", tu)
    if kind == "P":
        return PIDGains.from_time_constants(0.5 * ku)
    if kind == "PI":
        return PIDGains.from_time_constants(0.45 * ku, ti=tu / 1.2)
    return PIDGains.from_time_constants(0.6 * ku, ti=0.5 * tu, td=0.125 * tu)


def zn_step_rule(L: float, T: float, kind: ControllerKind = "PID", gain: float = 1.0) -> PIDGains:
    """Ziegler–Nichols step-response (reaction-curve) rule (thesis Table 1).

    ========  ==============  ==========  ==========
    kind      kp              Ti          Td
    ========  ==============  ==========  ==========
    P         T / L           ∞           0
    PI        0.9 T / L       L / 0.3     0
    PID       1.2 T / L       2 L         0.5 L
    ========  ==============  ==========  ==========

    Note:
        The thesis's Table 1 prints the PID row's kp as ``0.9 T/L``, which repeats the PI row.
        This function uses the standard Ziegler–Nichols value ``1.2 T/L`` (Ogata, *Modern
        Control Engineering*, the thesis's own source for the table).

    The table assumes a unit process gain (a unit step produces a unit change of the output,
    as in Ogata's figure). For a plant whose static gain is ``K = Δy/Δu`` the rule is
    ``kp = 1.2 T/(K L)`` etc.; pass ``gain=K``. The default ``gain=1`` is the table verbatim.

    Args:
        L: Apparent dead time (delay) of the S-shaped step response [s].
        T: Apparent time constant of the S-shaped step response [s].
        kind: Controller type, ``"P"``, ``"PI"`` or ``"PID"``.
        gain: Static process gain K [output units per input unit]; its sign carries into kp.

    Returns:
        Parallel-form gains with ki = kp/Ti and kd = kp·Td.

    Raises:
        MartaInputError: ``L`` or ``T`` not positive and finite, ``gain`` zero or non-finite,
            or unknown ``kind``.
    """
    _check_kind(kind)
    _check_positive("L", L)
    _check_positive("T", T)
    if not (math.isfinite(gain) and gain != 0.0):
        raise MartaInputError(f"gain must be a finite non-zero number, got {gain!r}")
    ratio = T / (gain * L)
    if kind == "P":
        return PIDGains.from_time_constants(ratio)
    if kind == "PI":
        return PIDGains.from_time_constants(0.9 * ratio, ti=L / 0.3)
    return PIDGains.from_time_constants(1.2 * ratio, ti=2.0 * L, td=0.5 * L)


# --------------------------------------------------------------------------------------------
# Oscillation analysis
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class OscillationInfo:
    """How a closed-loop signal oscillates.

    Attributes:
        cls: One of ``"decaying"``, ``"sustained"``, ``"growing"``, ``"none"``.
        ratio: Amplitude ratio per full period (successive same-sign peaks): < 1 decays,
            > 1 grows; ``inf`` for a diverged (non-finite) signal, ``nan`` when there are too
            few peaks to tell.
        period: Mean peak-to-peak period [s]; ``nan`` with fewer than three peaks.
        n_peaks: Number of significant local extrema (maxima and minima) found.
        amplitude: Half the last significant peak-to-peak swing [signal units].
    """

    cls: str
    ratio: float
    period: float
    n_peaks: int
    amplitude: float


def _significant_extrema(yc: np.ndarray, delta: float) -> list[int]:
    """Indices of alternating maxima/minima whose swings exceed ``delta`` (zig-zag filter).

    A plain sign-change test would also return the sub-threshold wiggles of numerical noise
    on top of a decayed signal (which would read as "sustained"); the zig-zag keeps only
    turns of at least ``delta``, replacing a pivot when a later one of the same kind is more
    extreme.
    """
    d = np.diff(yc)
    nz = np.flatnonzero(d != 0.0)
    if nz.size < 2:
        return []
    s = np.sign(d[nz])
    turn = np.flatnonzero(s[:-1] != s[1:])
    # The extremum sits one sample after the last move in the old direction.
    cand = nz[turn] + 1
    is_max = s[turn] > 0
    pivots: list[int] = []
    kinds: list[bool] = []
    for idx, mx in zip(cand.tolist(), is_max.tolist(), strict=True):
        if not pivots:
            pivots.append(idx)
            kinds.append(mx)
            continue
        if mx == kinds[-1]:
            better = yc[idx] > yc[pivots[-1]] if mx else yc[idx] < yc[pivots[-1]]
            if better:
                pivots[-1] = idx
        elif abs(yc[idx] - yc[pivots[-1]]) >= delta:
            pivots.append(idx)
            kinds.append(mx)
    # The first pivot was accepted without a swing test; drop it if its swing is too small.
    if len(pivots) >= 2 and abs(yc[pivots[1]] - yc[pivots[0]]) < delta:
        pivots.pop(0)
    return pivots


def _refined_time(t: np.ndarray, y: np.ndarray, i: int) -> float:
    """Peak time refined by a parabola through the three samples around index ``i``."""
    if i <= 0 or i >= len(y) - 1:
        return float(t[i])
    y0, y1, y2 = y[i - 1], y[i], y[i + 1]
    den = y0 - 2.0 * y1 + y2
    if den == 0.0:
        return float(t[i])
    frac = 0.5 * (y0 - y2) / den
    frac = min(max(frac, -1.0), 1.0)
    # Non-uniform sampling: interpolate on the side the vertex falls.
    if frac >= 0.0:
        return float(t[i] + frac * (t[i + 1] - t[i]))
    return float(t[i] + frac * (t[i] - t[i - 1]))


def classify_oscillation(
    t: Sequence[float] | np.ndarray,
    y: Sequence[float] | np.ndarray,
    *,
    sustained_tol: float = 0.05,
    noise_frac: float = 1e-3,
    late_fraction: float = 0.5,
    skip_swings: int = 1,
    diverge_limit: float | None = None,
) -> OscillationInfo:
    """Classify a closed-loop response as decaying, sustained or growing oscillation.

    The mean of the late part of the record (the last ``late_fraction``) is removed, then
    alternating local extrema are found with a hysteresis of ``noise_frac`` times the largest
    deviation, so numerical noise after an oscillation has died out is not counted. The
    per-period amplitude ratio comes from a least-squares line through the logarithms of
    successive peak-to-peak swings (each swing is half a period), which is insensitive to an
    offset left by the mean estimate and averages over all the peaks.

    Args:
        t: Sample times [s], increasing.
        y: Measured output (e.g. trunk pitch [rad]), same length as ``t``.
        sustained_tol: ``|ratio - 1|`` below which the oscillation counts as sustained.
        noise_frac: Hysteresis for peak detection, as a fraction of the largest deviation
            from the late mean.
        late_fraction: Fraction of the record, at its end, whose mean is removed.
        skip_swings: Number of first swings to ignore (start-up transient), used only when at
            least three swings remain afterwards.
        diverge_limit: If given, any ``|y| > diverge_limit`` counts as growing (e.g. the robot
            fell); non-finite samples always count as growing.

    Returns:
        The classification, see :class:`OscillationInfo`.
    """
    ta = np.asarray(t, dtype=float)
    ya = np.asarray(y, dtype=float)
    if ta.shape != ya.shape or ta.ndim != 1:
        raise MartaInputError(
            f"t and y must be 1-D arrays of the same length, got {ta.shape} and {ya.shape}"
        )
    if not np.all(np.isfinite(ya)) or (
        diverge_limit is not None and np.max(np.abs(ya)) > diverge_limit
    ):
        return OscillationInfo(GROWING, math.inf, math.nan, 0, math.inf)
    if ya.size < 5:
        return OscillationInfo(NO_OSCILLATION, math.nan, math.nan, 0, 0.0)
    start = min(int(ya.size * (1.0 - late_fraction)), ya.size - 1)
    yc = ya - float(np.mean(ya[start:]))
    scale = float(np.max(np.abs(yc)))
    if scale == 0.0:
        return OscillationInfo(NO_OSCILLATION, math.nan, math.nan, 0, 0.0)
    pivots = _significant_extrema(yc, noise_frac * scale)
    n = len(pivots)
    if n < 3:
        # One turn can be a single overshoot; it says nothing about the trend.
        return OscillationInfo(NO_OSCILLATION, math.nan, math.nan, n, 0.0)
    swings = np.abs(np.diff(yc[pivots]))
    if swings.size - skip_swings >= 3:
        swings = swings[skip_swings:]
        used = pivots[skip_swings:]
    else:
        used = pivots
    k = np.arange(swings.size, dtype=float)
    slope = float(np.polyfit(k, np.log(swings), 1)[0])
    ratio = math.exp(2.0 * slope)  # two swings per period
    times = np.array([_refined_time(ta, yc, i) for i in used])
    period = float(np.mean(times[2:] - times[:-2])) if times.size >= 3 else math.nan
    if abs(ratio - 1.0) <= sustained_tol:
        cls = SUSTAINED
    elif ratio < 1.0:
        cls = DECAYING
    else:
        cls = GROWING
    return OscillationInfo(cls, ratio, period, n, 0.5 * float(swings[-1]))


# --------------------------------------------------------------------------------------------
# Ultimate-gain procedure
# --------------------------------------------------------------------------------------------


class OscillationSample(NamedTuple):
    """One P-only closed-loop evaluation: gain, oscillation class and amplitude ratio."""

    kp: float
    cls: str
    ratio: float


@dataclass
class UltimateResult:
    """Outcome of :func:`find_ultimate_gain`.

    Attributes:
        found: Whether an ultimate gain was bracketed and located.
        ku: Ultimate gain, or ``None``.
        tu: Ultimate period [s], or ``None``.
        reason: Human-readable explanation (why it failed, or how it was found).
        evaluations: Every P gain tried, in order, with its class and per-period ratio.
        gains: Table 2 gains for ``kind`` when found, else ``None``.
        kind: Controller type the gains are for.
    """

    found: bool
    ku: float | None
    tu: float | None
    reason: str
    evaluations: list[OscillationSample] = field(default_factory=list)
    gains: PIDGains | None = None
    kind: str = "PID"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (``kp``, ``ki``, ``kd``, ``ku``, ``tu`` …) for ``marta tune``."""
        out: dict[str, Any] = {"found": self.found, "ku": self.ku, "tu": self.tu}
        out.update(self.gains.to_dict() if self.gains else {"kp": None, "ki": None, "kd": None})
        out["reason"] = self.reason
        # NaN/inf are not JSON; a ratio that could not be measured (or diverged) is null.
        out["evaluations"] = [
            [e.kp, e.cls, e.ratio if math.isfinite(e.ratio) else None] for e in self.evaluations
        ]
        return out


def _unstable(info: OscillationInfo) -> bool:
    # The critical gain is where the oscillation stops dying out, so a constant amplitude is
    # already on the "at or above Ku" side. Inside the sustained band the side is decided by
    # the measured ratio itself; deciding by class alone would stop the bisection anywhere
    # within the band (a few per cent low on Ku).
    if info.cls == GROWING:
        return True
    return info.cls == SUSTAINED and info.ratio >= 1.0


def find_ultimate_gain(
    simulate_p: Callable[[float], tuple[np.ndarray, np.ndarray]],
    kp_min: float,
    kp_max: float,
    *,
    kind: ControllerKind = "PID",
    n_sweep: int = 12,
    rtol: float = 2e-3,
    max_bisect: int = 25,
    sustained_tol: float = 0.05,
    noise_frac: float = 1e-3,
    diverge_limit: float | None = None,
) -> UltimateResult:
    """Find the ultimate gain Ku and period Tu of a P-only loop (thesis §3.1.2.1, method 2).

    Procedure: evaluate ``simulate_p`` at ``n_sweep`` gains spaced geometrically over
    ``[kp_min, kp_max]`` until the first one whose oscillation no longer decays; bisect (in
    log-gain) between it and the last decaying gain until the bracket is narrower than
    ``rtol`` or ``max_bisect`` steps were made; interpolate ``log(ratio)`` across the bracket
    to the ratio-1 gain; simulate once more there and measure Tu as the mean peak-to-peak
    period. At most ``n_sweep + max_bisect + 1`` simulations run, so it always terminates.

    ``simulate_p`` raising :class:`~marta.errors.SimulationDivergedError` or an ``ArithmeticError``
    counts as a growing (unstable) response, as do non-finite samples.

    Args:
        simulate_p: ``simulate_p(kp) -> (t [s], y)``: run the closed loop under P-only control
            with gain ``kp`` after a small disturbance or set-point step, and return the
            measured output (e.g. trunk pitch [rad]).
        kp_min: Lowest gain of the sweep (> 0); should give a decaying response.
        kp_max: Highest gain of the sweep (> kp_min).
        kind: Controller type for the Table 2 gains.
        n_sweep: Number of sweep gains (>= 2).
        rtol: Relative bracket width at which bisection stops.
        max_bisect: Maximum number of bisection steps.
        sustained_tol: See :func:`classify_oscillation`.
        noise_frac: See :func:`classify_oscillation`.
        diverge_limit: See :func:`classify_oscillation`.

    Returns:
        The result; ``found=False`` with a reason when the range holds no switch from
        decaying to non-decaying oscillation.

    Raises:
        MartaInputError: Invalid range or settings.
    """
    _check_kind(kind)
    _check_positive("kp_min", kp_min)
    _check_positive("kp_max", kp_max)
    if kp_max <= kp_min:
        raise MartaInputError(f"kp_max must be > kp_min ({kp_min!r}), got {kp_max!r}")
    if n_sweep < 2:
        raise MartaInputError(f"n_sweep must be >= 2, got {n_sweep!r}")
    if max_bisect < 0:
        raise MartaInputError(f"max_bisect must be >= 0, got {max_bisect!r}")
    if not rtol > 0.0:
        raise MartaInputError(f"rtol must be > 0, got {rtol!r}")

    evaluations: list[OscillationSample] = []

    def evaluate(kp: float) -> OscillationInfo:
        try:
            t, y = simulate_p(kp)
            info = classify_oscillation(
                t,
                y,
                sustained_tol=sustained_tol,
                noise_frac=noise_frac,
                diverge_limit=diverge_limit,
            )
        except (SimulationDivergedError, ArithmeticError):
            info = OscillationInfo(GROWING, math.inf, math.nan, 0, math.inf)
        evaluations.append(OscillationSample(float(kp), info.cls, info.ratio))
        return info

    sweep = np.geomspace(kp_min, kp_max, n_sweep)
    lo: tuple[float, OscillationInfo] | None = None
    hi: tuple[float, OscillationInfo] | None = None
    for kp in sweep:
        info = evaluate(float(kp))
        if _unstable(info):
            hi = (float(kp), info)
            break
        lo = (float(kp), info)

    rng_txt = f"[{kp_min:g}, {kp_max:g}]"
    if hi is None:
        return UltimateResult(
            False,
            None,
            None,
            f"no sustained oscillation for kp in {rng_txt} ({n_sweep} gains tried); raise kp_max",
            evaluations,
            kind=kind,
        )
    if lo is None:
        return UltimateResult(
            False,
            None,
            None,
            f"oscillation already {hi[1].cls} at kp_min={kp_min:g}; lower kp_min",
            evaluations,
            kind=kind,
        )

    for _ in range(max_bisect):
        if hi[0] / lo[0] - 1.0 <= rtol:
            break
        mid = math.sqrt(lo[0] * hi[0])
        info = evaluate(mid)
        if _unstable(info):
            hi = (mid, info)
        else:
            lo = (mid, info)

    ku = _interpolate_unit_ratio(lo, hi)
    at_ku = evaluate(ku)
    tu = at_ku.period
    if not math.isfinite(tu):
        # The boundary run itself may be too short-lived (e.g. diverged); the neighbours
        # oscillate at practically the same frequency.
        candidates = [i.period for _, i in (hi, lo) if math.isfinite(i.period)]
        tu = candidates[0] if candidates else math.nan
    if not (math.isfinite(tu) and tu > 0.0):
        return UltimateResult(
            False,
            ku,
            None,
            f"located the stability boundary near kp={ku:g} but could not measure a period "
            "(too few peaks: simulate longer)",
            evaluations,
            kind=kind,
        )
    return UltimateResult(
        True,
        ku,
        tu,
        f"bracketed Ku in [{lo[0]:g}, {hi[0]:g}] after {len(evaluations)} simulations",
        evaluations,
        zn_ultimate_rule(ku, tu, kind),
        kind,
    )


def _interpolate_unit_ratio(
    lo: tuple[float, OscillationInfo], hi: tuple[float, OscillationInfo]
) -> float:
    """Gain at which the per-period ratio crosses 1, linear in (log kp, log ratio)."""
    (k0, i0), (k1, i1) = lo, hi
    r0, r1 = i0.ratio, i1.ratio
    if math.isfinite(r0) and math.isfinite(r1) and 0.0 < r0 < 1.0 <= r1:
        l0, l1 = math.log(r0), math.log(r1)
        frac = -l0 / (l1 - l0)
        return math.exp(math.log(k0) + frac * (math.log(k1) - math.log(k0)))
    return math.sqrt(k0 * k1)


# --------------------------------------------------------------------------------------------
# Step-response (reaction curve) procedure
# --------------------------------------------------------------------------------------------


@dataclass
class StepResult:
    """Outcome of :func:`fit_step_response`.

    Attributes:
        found: Whether the response was S-shaped and the tangent model fitted.
        L: Apparent dead time [s], or ``None``.
        T: Apparent time constant [s], or ``None``.
        K: Static process gain Δy/Δu [output per input unit], or ``None``.
        reason: Why the fit was rejected, or a summary.
        gains: Table 1 gains (with process gain K) when found, else ``None``.
        t_inflection: Time of the steepest slope [s], or ``None``.
        kind: Controller type the gains are for.
    """

    found: bool
    L: float | None
    T: float | None
    K: float | None
    reason: str
    gains: PIDGains | None = None
    t_inflection: float | None = None
    kind: str = "PID"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (``kp``, ``ki``, ``kd``, ``L``, ``T`` …) for ``marta tune``."""
        out: dict[str, Any] = {"found": self.found, "L": self.L, "T": self.T, "K": self.K}
        out.update(self.gains.to_dict() if self.gains else {"kp": None, "ki": None, "kd": None})
        out["reason"] = self.reason
        return out


def _smooth(y: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average, edges padded with the end values (no artificial ramps)."""
    if window <= 1:
        return y
    half = window // 2
    padded = np.concatenate([np.full(half, y[0]), y, np.full(half, y[-1])])
    kernel = np.full(2 * half + 1, 1.0 / (2 * half + 1))
    return np.convolve(padded, kernel, mode="valid")


def fit_step_response(
    t: Sequence[float] | np.ndarray,
    y: Sequence[float] | np.ndarray,
    u_step: float,
    *,
    kind: ControllerKind = "PID",
    smooth: int = 5,
    final_fraction: float = 0.05,
    max_overshoot: float = 0.1,
    max_undershoot: float = 0.05,
    settle_tol: float = 0.02,
    min_delay_frac: float = 1e-3,
) -> StepResult:
    """Fit Ziegler–Nichols's tangent model to an open-loop step response (Table 1, method 1).

    The response is normalised to go from 0 (initial value ``y[0]``) to 1 (mean of the last
    ``final_fraction`` of the record). The inflection point is the steepest point of a
    lightly smoothed copy; the tangent there crosses 0 at ``t0 + L`` and 1 at ``t0 + L + T``.
    For a first-order-plus-dead-time plant this returns its delay and time constant exactly
    (up to the sampling step).

    A response the rule does not apply to gives ``found=False`` and a reason (never an
    exception): non-finite samples, no net change, still drifting at the end (integrating or
    unstable plant: simulate longer or it is not self-regulating), overshoot or oscillation
    beyond ``max_overshoot``, an initial move the wrong way, or no apparent dead time (L ≤ 0,
    a first-order-like response).

    Args:
        t: Sample times [s], strictly increasing; ``t[0]`` is the instant of the step.
        y: Measured output, same length as ``t``.
        u_step: Size of the input step [input units]; used for the process gain K.
        kind: Controller type for the Table 1 gains.
        smooth: Moving-average window [samples] before differentiating (1 disables).
        final_fraction: Fraction of the record, at its end, averaged for the final value.
        max_overshoot: Largest accepted overshoot above the final value (fraction).
        max_undershoot: Largest accepted initial move in the wrong direction (fraction).
        settle_tol: Largest accepted change of the normalised output over the last 10 % of
            the record.
        min_delay_frac: L below ``min_delay_frac * T`` counts as no delay.

    Returns:
        The fit, see :class:`StepResult`.

    Raises:
        MartaInputError: Malformed input arrays (mismatched, too short, unordered times) or
            ``u_step`` zero.
    """
    _check_kind(kind)
    ta = np.asarray(t, dtype=float)
    ya = np.asarray(y, dtype=float)
    if ta.ndim != 1 or ta.shape != ya.shape:
        raise MartaInputError(
            f"t and y must be 1-D arrays of the same length, got {ta.shape} and {ya.shape}"
        )
    if ta.size < 10:
        raise MartaInputError(f"need at least 10 samples, got {ta.size}")
    if not np.all(np.diff(ta) > 0.0):
        raise MartaInputError("t must be strictly increasing")
    if not (math.isfinite(u_step) and u_step != 0.0):
        raise MartaInputError(f"u_step must be a finite non-zero number, got {u_step!r}")

    def reject(reason: str) -> StepResult:
        return StepResult(False, None, None, None, reason, kind=kind)

    if not np.all(np.isfinite(ya)):
        return reject("response contains NaN/Inf (diverged)")
    n_final = max(2, int(round(final_fraction * ya.size)))
    y0 = float(ya[0])
    yf = float(np.mean(ya[-n_final:]))
    span = float(np.max(ya) - np.min(ya))
    delta = yf - y0
    # A net change small against the excursions means no step response worth fitting
    # (a flat record, or an oscillation about the initial value).
    if span == 0.0 or abs(delta) < 0.05 * span:
        return reject("final value ≈ initial value: no net step response (or pure oscillation)")
    yn = (ya - y0) / delta
    n_tail = max(2, ya.size // 10)
    drift = float(np.max(yn[-n_tail:]) - np.min(yn[-n_tail:]))
    if drift > settle_tol:
        return reject(
            f"response has not settled (changes {100 * drift:.1f} % over the last 10 % of the "
            "record): integrating/unstable plant, or simulate longer"
        )
    overshoot = float(np.max(yn)) - 1.0
    if overshoot > max_overshoot:
        return reject(
            f"overshoot {100 * overshoot:.0f} % (oscillatory response): not an S-shaped "
            "curve, use the ultimate-gain method"
        )
    undershoot = -float(np.min(yn))
    if undershoot > max_undershoot:
        return reject(
            f"initial move of {100 * undershoot:.0f} % in the wrong direction "
            "(non-minimum-phase): not an S-shaped curve"
        )

    ys = _smooth(yn, smooth)
    slope = np.gradient(ys, ta)
    i = int(np.argmax(slope))
    s = float(slope[i])
    if not s > 0.0:
        return reject("no rising slope found")
    T = 1.0 / s  # the tangent climbs the normalised 0 → 1 in 1/s seconds
    t_cross = float(ta[i]) - float(ys[i]) / s
    L = t_cross - float(ta[0])
    if i >= ta.size - 1:
        return reject("steepest point at the end of the record: simulate longer")
    if L <= min_delay_frac * T:
        return reject(
            f"no apparent dead time (L = {L:.3g} s ≤ 0): first-order-like response, the "
            "step rule needs an S-shaped curve"
        )
    K = delta / u_step
    return StepResult(
        True,
        L,
        T,
        K,
        f"S-shaped response: L = {L:.4g} s, T = {T:.4g} s, K = {K:.4g}",
        zn_step_rule(L, T, kind, gain=K),
        float(ta[i]),
        kind,
    )


def step_response_tuning(
    simulate_step: Callable[[], tuple[np.ndarray, np.ndarray]],
    u_step: float,
    *,
    kind: ControllerKind = "PID",
    **fit_kwargs: Any,
) -> StepResult:
    """Run an open-loop step test and tune with the Ziegler–Nichols step rule.

    Args:
        simulate_step: ``simulate_step() -> (t [s], y)``: apply a step of ``u_step`` to the
            plant input at ``t[0]`` (open loop, from rest) and return the measured output.
        u_step: Size of the applied step [input units, e.g. N·m].
        kind: Controller type for the Table 1 gains.
        **fit_kwargs: Passed to :func:`fit_step_response`.

    Returns:
        The fit; ``found=False`` with a reason for an unsuitable response or a diverged
        simulation (:class:`~marta.errors.SimulationDivergedError` / ``ArithmeticError``).
    """
    try:
        t, y = simulate_step()
    except (SimulationDivergedError, ArithmeticError) as exc:
        return StepResult(False, None, None, None, f"simulation diverged: {exc}", kind=kind)
    return fit_step_response(t, y, u_step, kind=kind, **fit_kwargs)
