import json
import math
import time

import numpy as np
import pytest

from marta.errors import MartaInputError, SimulationDivergedError
from marta.tuning.ziegler_nichols import (
    DECAYING,
    GROWING,
    NO_OSCILLATION,
    SUSTAINED,
    PIDGains,
    classify_oscillation,
    find_ultimate_gain,
    fit_step_response,
    step_response_tuning,
    zn_step_rule,
    zn_ultimate_rule,
)

# Third-order lag G(s) = K / (tau s + 1)^3 under P control: the phase reaches -180 deg at
# w = sqrt(3)/tau where |G| = K/8, so Ku = 8/K and Tu = 2 pi tau / sqrt(3).
K_PLANT = 2.0
TAU = 0.5
KU_TRUE = 8.0 / K_PLANT
TU_TRUE = 2.0 * math.pi * TAU / math.sqrt(3.0)


def _three_lag(K: float = K_PLANT, tau: float = TAU):
    A = np.array([[-1.0, 0.0, 0.0], [1.0, -1.0, 0.0], [0.0, 1.0, -1.0]]) / tau
    B = np.array([K / tau, 0.0, 0.0])
    C = np.array([0.0, 0.0, 1.0])
    return A, B, C


def _lti_step(A, B, C, t, r=1.0):
    """Exact response of x' = A x + B r from rest (eigen-decomposition, vectorised in t)."""
    lam, V = np.linalg.eig(A)
    xss = -np.linalg.solve(A, B * r)
    coef = np.linalg.solve(V, -xss)
    return C @ xss + np.real(((C @ V) * coef) @ np.exp(np.outer(lam, t)))


def simulate_p(kp: float, tf: float = 15.0, dt: float = 0.01):
    """Closed loop u = kp (r - y) on the three-lag plant after a unit set-point step."""
    A, B, C = _three_lag()
    t = np.arange(0.0, tf, dt)
    return t, _lti_step(A - kp * np.outer(B, C), B * kp, C, t)


def simulate_p_disturbed(kp: float, tf: float = 15.0, dt: float = 0.01):
    """Same loop regulating to 0 after a small initial disturbance, by fixed-step RK4."""
    A, B, C = _three_lag()
    Acl = A - kp * np.outer(B, C)
    n = int(round(tf / dt))
    x = np.array([0.0, 0.0, 0.01])
    y = np.empty(n)
    for i in range(n):
        y[i] = C @ x
        k1 = Acl @ x
        k2 = Acl @ (x + 0.5 * dt * k1)
        k3 = Acl @ (x + 0.5 * dt * k2)
        k4 = Acl @ (x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return np.arange(n) * dt, y


def fopdt(t, K, L, T):
    return np.where(t > L, K * (1.0 - np.exp(-(t - L) / T)), 0.0)


# ---- table rules -------------------------------------------------------------------------


def test_ultimate_rule_table2_exact():
    ku, tu = 10.0, 2.0
    assert zn_ultimate_rule(ku, tu, "P") == PIDGains(5.0, 0.0, 0.0)
    pi = zn_ultimate_rule(ku, tu, "PI")
    assert pi.kp == pytest.approx(4.5)
    assert pi.ti == pytest.approx(tu / 1.2)
    assert pi.ki == pytest.approx(4.5 * 1.2 / tu)
    assert pi.kd == 0.0
    pid = zn_ultimate_rule(ku, tu)
    assert pid.kp == pytest.approx(6.0)
    assert pid.ti == pytest.approx(1.0)
    assert pid.td == pytest.approx(0.25)
    assert pid.ki == pytest.approx(6.0)
    assert pid.kd == pytest.approx(1.5)


def test_step_rule_table1_standard_exact():
    L, T = 0.5, 3.0
    assert zn_step_rule(L, T, "P") == PIDGains(6.0, 0.0, 0.0)
    pi = zn_step_rule(L, T, "PI")
    assert pi.kp == pytest.approx(5.4)
    assert pi.ti == pytest.approx(L / 0.3)
    assert pi.kd == 0.0
    pid = zn_step_rule(L, T, "PID")
    # Standard ZN (Ogata) 1.2 T/L, not the thesis's misprinted 0.9 T/L.
    assert pid.kp == pytest.approx(7.2)
    assert pid.ti == pytest.approx(1.0)
    assert pid.td == pytest.approx(0.25)
    # Process gain K scales kp (and with it ki, kd) by 1/K.
    assert zn_step_rule(L, T, "PID", gain=2.0).kp == pytest.approx(3.6)


@pytest.mark.parametrize(
    "call",
    [
        lambda: zn_ultimate_rule(0.0, 1.0),
        lambda: zn_ultimate_rule(1.0, -1.0),
        lambda: zn_ultimate_rule(1.0, 1.0, "PD"),
        lambda: zn_step_rule(0.0, 1.0),
        lambda: zn_step_rule(1.0, math.nan),
        lambda: zn_step_rule(1.0, 1.0, gain=0.0),
    ],
)
def test_rules_reject_bad_input(call):
    with pytest.raises(MartaInputError):
        call()


# ---- oscillation classifier ----------------------------------------------------------------


def test_classifier_classes():
    t = np.arange(0.0, 20.0, 0.01)
    w = 2.0 * math.pi
    assert classify_oscillation(t, 3.0 + np.exp(-0.3 * t) * np.sin(w * t)).cls == DECAYING
    assert classify_oscillation(t, np.exp(0.2 * t) * np.sin(w * t)).cls == GROWING
    sus = classify_oscillation(t, 1.0 + np.sin(w * t))
    assert sus.cls == SUSTAINED
    assert sus.period == pytest.approx(1.0, rel=1e-3)
    assert classify_oscillation(t, 1.0 - np.exp(-t)).cls == NO_OSCILLATION
    diverged = np.sin(w * t)
    diverged[-5:] = np.nan
    assert classify_oscillation(t, diverged).cls == GROWING
    assert classify_oscillation(t, np.sin(w * t), diverge_limit=0.5).cls == GROWING


def test_classifier_ignores_noise_floor_after_decay():
    # A decayed oscillation followed by tiny noise must not read as sustained.
    t = np.arange(0.0, 30.0, 0.01)
    y = np.exp(-0.8 * t) * np.sin(2.0 * math.pi * t)
    y += np.random.default_rng(0).normal(0.0, 1e-7, t.size)
    assert classify_oscillation(t, y).cls == DECAYING


# ---- ultimate-gain procedure ---------------------------------------------------------------


@pytest.mark.parametrize("sim", [simulate_p, simulate_p_disturbed], ids=["step", "disturbance"])
def test_find_ultimate_gain_three_lag_plant(sim):
    res = find_ultimate_gain(sim, 0.1, 100.0)
    assert res.found, res.reason
    assert res.ku == pytest.approx(KU_TRUE, rel=0.05)
    assert res.tu == pytest.approx(TU_TRUE, rel=0.05)
    assert res.gains == zn_ultimate_rule(res.ku, res.tu, "PID")
    # The sweep saw both sides of the boundary.
    classes = {e.cls for e in res.evaluations}
    assert DECAYING in classes and (GROWING in classes or SUSTAINED in classes)
    assert len(res.evaluations) <= 12 + 25 + 1
    d = res.to_dict()
    assert set(d) >= {"kp", "ki", "kd", "ku", "tu", "found"}
    json.dumps(d, allow_nan=False)


def test_find_ultimate_gain_handles_divergence():
    # Treat blown-up runs (exception or NaN) as above Ku: same answer as the clean plant.
    def sim(kp):
        if kp > 6.0:
            raise SimulationDivergedError("boom")
        t, y = simulate_p(kp)
        if kp > 5.0:
            y = y.copy()
            y[-1] = np.inf
        return t, y

    res = find_ultimate_gain(sim, 0.5, 50.0, n_sweep=8)
    assert res.found, res.reason
    assert res.ku == pytest.approx(KU_TRUE, rel=0.05)


def test_no_oscillation_in_range_terminates():
    calls = []

    def first_order(kp):
        # y' = -y + kp (1 - y): stable and non-oscillatory for every kp.
        calls.append(kp)
        t = np.linspace(0.0, 10.0, 500)
        a = 1.0 + kp
        return t, kp / a * (1.0 - np.exp(-a * t))

    start = time.perf_counter()
    res = find_ultimate_gain(first_order, 0.1, 10.0, n_sweep=6)
    assert time.perf_counter() - start < 1.0
    assert not res.found
    assert res.ku is None and res.gains is None
    assert "no sustained oscillation for kp in [0.1, 10]" in res.reason
    assert len(calls) == 6


def test_unstable_at_kp_min_is_reported():
    res = find_ultimate_gain(simulate_p, 10.0, 100.0)
    assert not res.found
    assert "kp_min" in res.reason
    assert len(res.evaluations) == 1


def test_find_ultimate_gain_bad_range():
    with pytest.raises(MartaInputError):
        find_ultimate_gain(simulate_p, 5.0, 1.0)


# ---- step-response procedure ---------------------------------------------------------------


def test_fit_fopdt_exact_L_T():
    t = np.arange(0.0, 20.0, 0.002)
    K, L, T = 0.7, 1.3, 2.0
    res = fit_step_response(t, 2.0 * fopdt(t, K, L, T), u_step=2.0)
    assert res.found, res.reason
    assert res.L == pytest.approx(L, rel=0.01)
    assert res.T == pytest.approx(T, rel=0.01)
    assert res.K == pytest.approx(K, rel=1e-3)
    assert res.gains == zn_step_rule(res.L, res.T, "PID", gain=res.K)


def test_fit_three_lag_open_loop():
    # y = 1 - e^-x (1 + x + x^2/2), x = t/tau: inflection at x = 2, so the tangent gives
    # T = tau e^2 / 2 and L = 2 tau - (1 - 5 e^-2) T.
    t = np.arange(0.0, 15.0, 0.005)
    x = t / TAU
    y = 4.0 + K_PLANT * (1.0 - np.exp(-x) * (1.0 + x + 0.5 * x * x))
    T_true = TAU * math.exp(2.0) / 2.0
    L_true = 2.0 * TAU - (1.0 - 5.0 * math.exp(-2.0)) * T_true
    res = step_response_tuning(lambda: (t, y), u_step=1.0, kind="PI")
    assert res.found, res.reason
    assert res.L == pytest.approx(L_true, rel=0.02)
    assert res.T == pytest.approx(T_true, rel=0.02)
    assert res.K == pytest.approx(K_PLANT, rel=1e-3)
    assert res.gains.kd == 0.0


@pytest.mark.parametrize(
    ("label", "make", "fragment"),
    [
        ("integrator", lambda t: 0.5 * t, "not settled"),
        (
            "oscillating",
            lambda t: 1.0 - np.exp(-0.6 * t) * np.cos(2.9 * t),
            "overshoot",
        ),
        ("first order", lambda t: 1.0 - np.exp(-t), "dead time"),
        ("flat", lambda t: np.zeros_like(t), "final value"),
        ("nan", lambda t: np.where(t > 5.0, np.nan, t), "NaN"),
        ("non-minimum-phase", lambda t: fopdt(t, 1.0, 0.5, 1.0) - t * np.exp(-2 * t), "wrong"),
    ],
)
def test_fit_rejects_non_s_shaped(label, make, fragment):
    t = np.arange(0.0, 20.0, 0.01)
    res = fit_step_response(t, make(t), u_step=1.0)
    assert not res.found, label
    assert res.gains is None and res.L is None
    assert fragment in res.reason


def test_step_tuning_diverged_simulation():
    def boom():
        raise SimulationDivergedError("physics blew up")

    res = step_response_tuning(boom, 1.0)
    assert not res.found and "diverged" in res.reason


def test_fit_bad_arrays_raise_input_error():
    with pytest.raises(MartaInputError):
        fit_step_response([0.0, 1.0], [0.0], 1.0)
    with pytest.raises(MartaInputError):
        fit_step_response(np.zeros(20), np.zeros(20), 1.0)
    with pytest.raises(MartaInputError):
        fit_step_response(np.arange(20.0), np.zeros(20), 0.0)


def test_time_constants_use_the_one_pid_conversion(monkeypatch):
    """`PIDGains.from_time_constants` is `gains_from_standard`, with kp's sign carried."""
    import marta.tuning.ziegler_nichols as zn
    from marta.control.pid import gains_from_standard

    g = PIDGains.from_time_constants(1.7, ti=0.31, td=0.047)
    assert g.as_tuple() == gains_from_standard(1.7, 0.31, 0.047)
    neg = PIDGains.from_time_constants(-1.7, ti=0.31, td=0.047)
    assert neg.as_tuple() == tuple(-x for x in g.as_tuple())
    assert PIDGains.from_time_constants(2.0).as_tuple() == (2.0, 0.0, 0.0)
    calls = []

    def spy(kp, ti, td):
        calls.append((kp, ti, td))
        return gains_from_standard(kp, ti, td)

    monkeypatch.setattr(zn, "gains_from_standard", spy)
    zn.zn_ultimate_rule(10.0, 0.2)
    assert calls == [(6.0, 0.1, 0.025)]
