"""ARX and output-error identification on data from known systems."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import signal

from trms_control.profiles import profile_from_mapping
from trms_identification.identify import (
    IdentificationError,
    arx,
    d2c,
    fit_percent,
    information_criteria,
    output_error,
    residual_analysis,
)

DT = 0.01


def prbs(n: int, bit_s: float = 0.5, seed: int = 3) -> np.ndarray:
    p = profile_from_mapping({"shape": "prbs", "amplitude": 1.0, "bit_s": bit_s, "seed": seed})
    return np.array([p.value(k * DT) for k in range(n)])


def test_arx_recovers_a_known_equation_error_system():
    rng = np.random.default_rng(0)
    u = prbs(6000, 0.05)
    a, b = [1.0, -1.5, 0.7], [0.5, 0.3]
    y = signal.lfilter(np.concatenate([[0.0], b]), a, u) + signal.lfilter([1.0], a, 0.01 * rng.standard_normal(u.size))
    m = arx(u, y, 2, 2, 1, DT)
    assert_allclose(m.a, a, atol=0.01)
    assert_allclose(m.b, b, atol=0.01)
    assert fit_percent(y, m.simulate(u)) > 95.0
    e = y - m.simulate(u)
    assert residual_analysis(signal.lfilter(a, [1.0], e), u).white  # A(q) e is the white equation error


def test_output_error_recovers_the_thesis_azimuth_model_from_noisy_steps():
    rng = np.random.default_rng(1)
    true = ct.tf([583.5], [5.128, 3.286, 1.0])  # eq. 3.2
    u = np.r_[np.zeros(500), 0.5 + 0.5 * prbs(5500, 2.0)]  # from rest, as the deviation variables assume
    t = DT * np.arange(u.size)
    y = np.squeeze(ct.forced_response(ct.sample_system(true, DT, "zoh"), t, u).outputs) + 2.0 * rng.standard_normal(u.size)
    m = output_error(u, y, DT, n_poles=2, n_zeros=0)
    assert_allclose(np.squeeze(m.tf.den[0][0]), [5.128, 3.286, 1.0], rtol=0.03)
    assert np.squeeze(m.tf.num[0][0]) == pytest.approx(583.5, rel=0.02)
    assert m.fit > 95.0


def test_d2c_inverts_zero_order_hold_sampling():
    g = ct.tf([136.84], [0.2182, 0.2785, 0.8832, 1.0])  # eq. 3.1
    gd = ct.sample_system(g, DT, "zoh")
    back = d2c(np.squeeze(gd.num[0][0]), np.squeeze(gd.den[0][0]), DT)
    w = np.array([0.1, 1.0, 2.0, 5.0])
    assert_allclose(back(1j * w).squeeze(), g(1j * w).squeeze(), rtol=1e-6)


def test_information_criteria_prefer_the_true_order():
    rng = np.random.default_rng(2)
    u = prbs(4000, 0.05)
    y = signal.lfilter([0.0, 0.5, 0.3], [1.0, -1.5, 0.7], u) + 0.01 * rng.standard_normal(u.size)
    crit = {}
    for n in (1, 2):
        m = arx(u, y, n, n, 1, DT)
        crit[n] = information_criteria(y - m.simulate(u), 2 * n)
    assert crit[2]["AIC"] < crit[1]["AIC"] and crit[2]["BIC"] < crit[1]["BIC"]


def test_a_constant_input_is_refused_as_not_identifiable():
    with pytest.raises(IdentificationError, match="not identifiable"):
        arx(np.ones(1000), np.zeros(1000), 2, 2, 1, DT)
    with pytest.raises(IdentificationError, match="NaN"):
        output_error(np.r_[np.zeros(500), np.ones(500)], np.r_[np.zeros(999), np.nan], DT, n_poles=2)


def test_output_error_recovers_the_lightly_damped_third_order_elevation_model():
    rng = np.random.default_rng(4)
    true = ct.tf([136.84], [0.2182, 0.2785, 0.8832, 1.0])  # eq. 3.1, poles -0.054 +- 1.98i, -1.17
    u = np.r_[np.zeros(500), 0.5 + 0.5 * prbs(5500, 1.0, seed=5)]
    y = np.squeeze(ct.forced_response(ct.sample_system(true, DT, "zoh"), DT * np.arange(u.size), u).outputs)
    m = output_error(u, y + rng.normal(0.0, 1.0, y.size), DT, n_poles=3)
    assert_allclose(np.squeeze(m.tf.den[0][0]), [0.2182, 0.2785, 0.8832, 1.0], rtol=0.01)
    assert np.squeeze(m.tf.num[0][0]) == pytest.approx(136.84, rel=0.01)
    assert_allclose(np.sort_complex(ct.poles(m.tf)), np.sort_complex(ct.poles(true)), atol=0.01)


def test_armax_recovers_a_known_system_with_coloured_noise_where_arx_is_biased():
    from trms_identification.identify import armax

    rng = np.random.default_rng(5)
    u = prbs(8000, 0.05, seed=9)
    a, b, c = [1.0, -1.5, 0.7], [0.5, 0.3], [1.0, 0.8]
    e = 0.3 * rng.standard_normal(u.size)
    y = signal.lfilter(np.concatenate([[0.0], b]), a, u) + signal.lfilter(c, a, e)
    m = armax(u, y, 2, 2, 1, 1, DT)
    assert_allclose(m.a, a, atol=0.02)
    assert_allclose(m.b, b, atol=0.02)
    assert_allclose(m.c, c, atol=0.05)
    biased = arx(u, y, 2, 2, 1, DT)
    assert np.max(np.abs(biased.a - a)) > 3 * np.max(np.abs(m.a - a))
    r = residual_analysis(y - m.predict(u, y), u)
    assert np.sum(np.abs(r.auto[1:]) > r.bound) <= 2  # 25 lags at a 99 % bound: one or two by chance
