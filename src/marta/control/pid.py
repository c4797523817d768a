"""Discrete PID controller for the waist (thesis §3.1.2, eq. 64–70).

Parallel form, u = u_P + u_I + u_D (eq. 64) with u_P = Kp·e (eq. 65), u_I = Ki·∫e dt (eq. 67)
and u_D = Kd·de/dt (eq. 69), where e = setpoint − measurement. Three practical changes from
the textbook law, each because the plain form misbehaves on a real servo loop:

* Derivative on measurement: u_D = −Kd·dy/dt instead of Kd·de/dt. For a constant setpoint
  the two are equal, but a setpoint step no longer produces an impulse ("derivative kick").
  An optional first-order filter (time constant ``tau``) smooths the differentiated, noisy
  IMU signal.
* Anti-windup by conditional integration (clamping): when integrating the current error
  would push the output past a limit in the same direction, the integrator grows at most
  until the output just reaches the limit, then stops. It keeps integrating whenever the
  error pulls the output back out. An optional explicit bound ``i_limit`` on |u_I| is
  applied as well.
* Output limits ``[out_min, out_max]`` (e.g. the servo's angle or torque range).

The update uses only Python floats: no allocation per call at 100 Hz.
"""

from __future__ import annotations

import math

from marta.errors import MartaInputError

__all__ = ["PID", "gains_from_standard"]


def _finite_nonneg(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise MartaInputError(f"pid: {name} = {value!r} is not a number")
    x = float(value)
    if not math.isfinite(x) or x < 0.0:
        raise MartaInputError(f"pid: {name} = {x!r} must be a finite number >= 0")
    return x


def gains_from_standard(kp: float, ti: float, td: float) -> tuple[float, float, float]:
    """Convert standard-form PID parameters (eq. 68, 70) to parallel gains.

    Args:
        kp: Proportional gain K_p [output unit / error unit].
        ti: Integral time T_i [s]; ``math.inf`` means no integral action (Table 1–2, "∞").
        td: Derivative time T_d [s].

    Returns:
        ``(kp, ki, kd)`` with ki = K_p/T_i [1/s] and kd = K_p·T_d [s].

    Raises:
        MartaInputError: A negative or NaN parameter, or T_i = 0.
    """
    kp = _finite_nonneg("kp", kp)
    td = _finite_nonneg("td", td)
    if isinstance(ti, bool) or not isinstance(ti, int | float) or math.isnan(ti) or ti <= 0.0:
        raise MartaInputError(f"pid: ti = {ti!r} must be > 0 (math.inf for no integral)")
    ki = 0.0 if math.isinf(ti) else kp / float(ti)
    return kp, ki, kp * td


class PID:
    """PID with derivative on measurement, derivative filter, anti-windup and output limits.

    Args:
        kp: Proportional gain K_p (>= 0).
        ki: Integral gain K_i [1/s] (>= 0), u_I = K_i·∫e dt.
        kd: Derivative gain K_d [s] (>= 0), u_D = −K_d·dy/dt.
        dt: Control period [s] (> 0), the real time between `update` calls.
        out_min: Lower output limit (may be ``-math.inf``).
        out_max: Upper output limit (> out_min; may be ``math.inf``).
        i_limit: Optional bound on |u_I| (same unit as the output), >= 0.
        tau: Derivative filter time constant [s]; 0 means no filter.

    Raises:
        MartaInputError: A gain, dt, tau or i_limit that is negative / non-finite (the message
            names it), or out_min >= out_max.

    Example:
        >>> pid = PID(kp=2.0, ki=0.5, kd=0.05, dt=0.01, out_min=-1.0, out_max=1.0)
        >>> u = pid.update(setpoint=0.0, measurement=pitch)
    """

    __slots__ = (
        "kp",
        "ki",
        "kd",
        "dt",
        "out_min",
        "out_max",
        "i_limit",
        "tau",
        "_alpha",
        "_integral",
        "_d_filt",
        "_y_prev",
        "p_term",
        "d_term",
        "output",
        "saturated",
    )

    def __init__(
        self,
        kp: float,
        ki: float,
        kd: float,
        dt: float,
        out_min: float,
        out_max: float,
        i_limit: float | None = None,
        tau: float = 0.0,
    ) -> None:
        self.set_gains(kp, ki, kd)
        self.dt: float = _finite_nonneg("dt", dt)
        if self.dt == 0.0:
            raise MartaInputError("pid: dt = 0.0 must be > 0 s")
        for name, v in (("out_min", out_min), ("out_max", out_max)):
            if isinstance(v, bool) or not isinstance(v, int | float) or math.isnan(v):
                raise MartaInputError(f"pid: {name} = {v!r} is not a number")
        if not out_min < out_max:
            raise MartaInputError(f"pid: out_min = {out_min!r} must be < out_max = {out_max!r}")
        self.out_min: float = float(out_min)
        self.out_max: float = float(out_max)
        self.i_limit: float | None = None if i_limit is None else _finite_nonneg("i_limit", i_limit)
        self.tau: float = _finite_nonneg("tau", tau)
        # Backward-Euler discretisation of tau·ḋ + d = d_raw: exact steady state, stable for
        # any tau/dt, and alpha = 0 reduces to the unfiltered difference quotient.
        self._alpha: float = self.tau / (self.tau + self.dt)
        self.reset()

    def set_gains(self, kp: float, ki: float, kd: float) -> None:
        """Change the gains (e.g. while searching K_u for Ziegler–Nichols); state is kept.

        Raises:
            MartaInputError: A gain that is negative or not finite (the message names it).
        """
        kp = _finite_nonneg("kp", kp)
        ki = _finite_nonneg("ki", ki)
        kd = _finite_nonneg("kd", kd)
        self.kp: float = kp
        self.ki: float = ki
        self.kd: float = kd

    def reset(self) -> None:
        """Clear the integrator, the derivative filter and the measurement history."""
        self._integral = 0.0
        self._d_filt = 0.0
        self._y_prev = math.nan  # no history: the first update has no derivative term
        self.p_term = 0.0
        self.d_term = 0.0
        self.output = 0.0
        self.saturated = False

    @property
    def integral(self) -> float:
        """Current integral term u_I (output units)."""
        return self._integral

    def update(self, setpoint: float, measurement: float, rate: float | None = None) -> float:
        """Advance one period ``dt`` and return the clamped control output.

        Args:
            setpoint: Desired value w_r (e.g. trunk pitch 0 [rad]).
            measurement: Measured value y (same unit).
            rate: Measured dy/dt (e.g. a rate gyro [rad/s]). When given, the derivative term
                uses it instead of differencing `measurement`, which keeps IMU angle noise
                (amplified by 1/dt) out of the output.

        Returns:
            u in [out_min, out_max].
        """
        e = setpoint - measurement
        p = self.kp * e

        # Derivative on measurement; skipped on the first call so that a controller started
        # far from its setpoint does not see an infinite slope from a made-up y_prev.
        y_prev = self._y_prev
        if rate is not None:
            self._d_filt = self._alpha * self._d_filt + (1.0 - self._alpha) * -rate
        elif y_prev == y_prev:  # not NaN
            d_raw = -(measurement - y_prev) / self.dt
            self._d_filt = self._alpha * self._d_filt + (1.0 - self._alpha) * d_raw
        self._y_prev = measurement
        d = self.kd * self._d_filt

        # Conditional integration: tentatively integrate; if that would drive the output
        # past a limit in the direction the error pushes, let the integrator grow only up
        # to the remaining headroom (so the output reaches the limit exactly instead of
        # parking just below it) and never beyond its previous value.
        i_old = self._integral
        i_new = i_old + self.ki * e * self.dt
        lim = self.i_limit
        if lim is not None:
            if i_new > lim:
                i_new = lim
            elif i_new < -lim:
                i_new = -lim
        if e > 0.0 and p + i_new + d > self.out_max:
            headroom = self.out_max - p - d
            i_new = headroom if headroom > i_old else i_old
        elif e < 0.0 and p + i_new + d < self.out_min:
            headroom = self.out_min - p - d
            i_new = headroom if headroom < i_old else i_old
        self._integral = i_new
        u = p + i_new + d

        if u > self.out_max:
            u = self.out_max
            self.saturated = True
        elif u < self.out_min:
            u = self.out_min
            self.saturated = True
        else:
            self.saturated = False
        self.p_term = p
        self.d_term = d
        self.output = u
        return u
