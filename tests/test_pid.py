import math

import numpy as np
import pytest

from marta.control.pid import PID, gains_from_standard
from marta.errors import MartaInputError

DT = 1e-3


def simulate(controller, setpoint, seconds, K=1.0, tau=0.5, dt=DT, frozen_until=0.0):
    """First-order plant tau*dy/dt = -y + K*u, integrated exactly for a zero-order-held u.

    While t < frozen_until the plant output is held at 0 (e.g. a blocked joint), which keeps
    the controller saturated for a long time.
    """
    a = math.exp(-dt / tau)
    y = 0.0
    ys = np.empty(int(round(seconds / dt)))
    us = np.empty_like(ys)
    for i in range(len(ys)):
        u = controller(setpoint(i * dt), y)
        if i * dt >= frozen_until:
            y = a * y + (1.0 - a) * K * u
        ys[i] = y
        us[i] = u
    return ys, us


class UnprotectedPI:
    """PI with output clamping but an integrator that always integrates (winds up)."""

    def __init__(self, kp, ki, dt, lo, hi):
        self.kp, self.ki, self.dt, self.lo, self.hi = kp, ki, dt, lo, hi
        self.i = 0.0

    def update(self, r, y):
        e = r - y
        self.i += self.ki * e * self.dt
        return min(max(self.kp * e + self.i, self.lo), self.hi)


@pytest.mark.parametrize("kp,K,tau", [(1.0, 1.0, 0.5), (4.0, 2.0, 1.0), (0.5, 3.0, 0.2)])
def test_p_control_matches_first_order_theory(kp, K, tau):
    pid = PID(kp, 0.0, 0.0, DT, -1e9, 1e9)
    ys, _ = simulate(pid.update, lambda t: 1.0, 10 * tau, K=K, tau=tau)
    y_ss = kp * K / (1 + kp * K)
    assert ys[-1] == pytest.approx(y_ss, rel=1e-6)
    assert 1.0 - ys[-1] == pytest.approx(1.0 / (1.0 + kp * K), rel=1e-5)  # steady-state error
    tau_cl = tau / (1 + kp * K)
    t63 = (np.argmax(ys >= (1 - math.exp(-1)) * y_ss) + 1) * DT
    assert t63 == pytest.approx(tau_cl, rel=0.03)


def test_pi_removes_steady_state_error():
    pid = PID(2.0, 4.0, 0.0, DT, -1e9, 1e9)
    ys, _ = simulate(pid.update, lambda t: 1.0, 15.0, K=1.0, tau=0.5)
    assert abs(1.0 - ys[-1]) < 1e-4
    assert pid.integral == pytest.approx(1.0, abs=1e-3)  # K*u = 1 at rest, all of it from u_I


def test_anti_windup_limits_overshoot_after_long_saturation():
    kp, ki, r = 2.0, 2.0, 0.3
    pid = PID(kp, ki, 0.0, DT, -1.0, 1.0)
    naive = UnprotectedPI(kp, ki, DT, -1.0, 1.0)
    kw = {"seconds": 15.0, "tau": 0.5, "frozen_until": 5.0}
    y_aw, u_aw = simulate(pid.update, lambda t: r, **kw)
    y_nv, _ = simulate(naive.update, lambda t: r, **kw)
    over_aw = y_aw.max() - r
    over_nv = y_nv.max() - r
    assert over_nv > 0.5  # the unprotected integrator drives the plant far past the setpoint
    assert over_aw < 0.15 * over_nv
    assert np.all(u_aw[int(1.0 / DT) : int(4.9 / DT)] == 1.0)  # saturated for ~4 s
    assert abs(y_aw[-1] - r) < 1e-3


def test_integrator_limit():
    pid = PID(0.0, 10.0, 0.0, DT, -100.0, 100.0, i_limit=0.5)
    for _ in range(2000):
        u = pid.update(1.0, 0.0)
    assert pid.integral == 0.5 and u == 0.5
    for _ in range(4000):
        u = pid.update(-1.0, 0.0)
    assert pid.integral == -0.5 and u == -0.5


def test_integrator_unwinds_while_saturated_when_error_reverses():
    pid = PID(0.0, 1.0, 0.0, 0.1, -0.2, 0.2, i_limit=None)
    pid._integral = 5.0  # wound-up state from elsewhere
    pid.update(-1.0, 0.0)  # error pulls back out of the upper limit: integrate
    assert pid.integral == pytest.approx(4.9)


def test_output_limits_hold():
    rng = np.random.default_rng(3)
    pid = PID(5.0, 20.0, 0.3, 0.01, -0.4, 0.7, tau=0.02)
    outs = [pid.update(float(s), float(m)) for s, m in rng.normal(0, 2, (5000, 2))]
    assert min(outs) >= -0.4 and max(outs) <= 0.7
    assert min(outs) == -0.4 and max(outs) == 0.7
    assert pid.saturated in (True, False)


def test_no_derivative_kick_on_setpoint_step():
    pid = PID(1.0, 0.0, 5.0, 0.01, -1e9, 1e9)
    for _ in range(10):
        pid.update(0.0, 0.2)
    u = pid.update(1.0, 0.2)  # setpoint step, constant measurement
    assert u == pytest.approx(1.0 * (1.0 - 0.2))  # P only; a Kd*de/dt kick would add 400
    assert pid.d_term == 0.0


def test_derivative_on_measurement_and_filter():
    pid = PID(0.0, 0.0, 2.0, 0.01, -1e9, 1e9)
    assert pid.update(0.0, 0.0) == 0.0  # first call: no history, no derivative
    outs = [pid.update(0.0, 0.5 * 0.01 * k) for k in range(1, 20)]
    np.testing.assert_allclose(outs, -2.0 * 0.5)  # -Kd * dy/dt

    tau, dt = 0.05, 0.01
    f = PID(0.0, 0.0, 1.0, dt, -1e9, 1e9, tau=tau)
    f.update(0.0, 0.0)
    first = f.update(0.0, 0.01)  # raw slope 1 -> filtered (1 - alpha) * (-1)
    alpha = tau / (tau + dt)
    assert first == pytest.approx(-(1 - alpha))
    for k in range(2, 300):
        last = f.update(0.0, 0.01 * k)
    assert last == pytest.approx(-1.0, rel=1e-9)


def test_reset_restores_initial_behaviour():
    pid = PID(1.0, 2.0, 0.1, 0.01, -1.0, 1.0)
    seq = [(1.0, 0.1 * k) for k in range(20)]
    a = [pid.update(s, m) for s, m in seq]
    pid.reset()
    b = [pid.update(s, m) for s, m in seq]
    assert a == b


@pytest.mark.parametrize(
    "kwargs,name",
    [
        ({"kp": -1.0}, "kp"),
        ({"ki": float("nan")}, "ki"),
        ({"kd": float("inf")}, "kd"),
        ({"dt": 0.0}, "dt"),
        ({"tau": -0.1}, "tau"),
        ({"i_limit": -1.0}, "i_limit"),
        ({"out_min": 1.0, "out_max": 1.0}, "out_min"),
    ],
)
def test_validation_names_the_parameter(kwargs, name):
    args = {"kp": 1.0, "ki": 0.0, "kd": 0.0, "dt": 0.01, "out_min": -1.0, "out_max": 1.0}
    args.update(kwargs)
    with pytest.raises(MartaInputError, match=name):
        PID(**args)
    with pytest.raises(MartaInputError, match="kd"):
        PID(1.0, 0.0, 0.0, 0.01, -1.0, 1.0).set_gains(1.0, 1.0, -2.0)


def test_gains_from_standard():
    assert gains_from_standard(2.0, 0.5, 0.1) == pytest.approx((2.0, 4.0, 0.2))
    assert gains_from_standard(2.0, math.inf, 0.0) == (2.0, 0.0, 0.0)
    with pytest.raises(MartaInputError, match="ti"):
        gains_from_standard(1.0, 0.0, 0.0)
