"""Fractional-order model identification with delay, against plants simulated by another method."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from scipy.special import binom

from trms_control.fractional import oustaloup
from trms_identification.fractional_id import fit_fractional, gl_weights, simulate_fractional
from trms_identification.identify import IdentificationError

DT = 0.01


def _prbs(n: int, bit: int = 150, seed: int = 1) -> np.ndarray:
    return np.repeat(np.random.default_rng(seed).integers(0, 2, n // bit + 1).astype(float), bit)[:n]


def _oustaloup_plant(K, a, alpha, delay, u, sub=10):
    """K e^(-Ls)/(a s^alpha + 1) with s^alpha from an Oustaloup filter (s * s^(alpha-1) above 1), finely sampled."""
    s_frac = oustaloup(alpha - 1.0 if alpha > 1 else alpha, 1e-3, 1e3, 6).to_tf()
    s_alpha = ct.tf([1, 0], [1]) * s_frac if alpha > 1 else s_frac
    plant = ct.ss(ct.minreal(K / (a * s_alpha + 1), verbose=False))
    h = DT / sub
    uf = np.repeat(u, sub)
    d = round(delay / h)
    uf = np.r_[np.full(d, uf[0]), uf[:uf.size - d]] - uf[0]
    return ct.forced_response(ct.sample_system(plant, h, "zoh"), h * np.arange(uf.size), uf).outputs[::sub]


def test_weights_are_the_signed_binomials():
    assert np.allclose(gl_weights(0.7, 6), [(-1) ** j * binom(0.7, j) for j in range(6)])
    assert np.allclose(gl_weights(1.0, 4), [1, -1, 0, 0])
    assert gl_weights(0.7, 0).size == 0 and np.array_equal(gl_weights(0.7, 1), [1.0])


def test_weights_are_the_recursion_sample_by_sample_bit_for_bit():
    """The weights as a running product must be the recursion w_j = w_(j-1) (1 - (alpha + 1) / j) taken one
    sample at a time, to the last bit: the identified models (and every figure of the reports) rest on them."""
    rng = np.random.default_rng(3)
    for alpha in [*rng.uniform(0.0, 2.0, 40), 0.0, 1.0, 2.0]:
        w = [1.0]
        for j in range(1, 1500):
            w.append(w[-1] * (1.0 - (alpha + 1.0) / j))
        assert np.array_equal(gl_weights(alpha, 1500), w)


def test_order_one_without_delay_is_the_first_order_lag():
    u = _prbs(4000)
    exact = ct.forced_response(ct.sample_system(ct.tf([2.0], [0.8, 1.0]), DT, "zoh"), DT * np.arange(u.size), u).outputs
    assert np.max(np.abs(simulate_fractional(u, DT, 2.0, [(0.8, 1.0)]) - exact)) < 0.01 * 2.0  # backward Euler, O(dt)


@pytest.mark.parametrize(("K", "a", "alpha", "delay"), [(1.5, 2.0, 0.7, 0.3), (0.8, 0.5, 1.3, 0.1)])
def test_first_order_model_recovers_gain_time_constant_order_and_delay(K, a, alpha, delay):
    u = _prbs(6000)
    y = _oustaloup_plant(K, a, alpha, delay, u) + np.random.default_rng(2).normal(0.0, 0.005, u.size)
    m = fit_fractional(u, y, DT, order=1)
    (a_hat, alpha_hat), = m.terms
    assert m.K == pytest.approx(K, rel=0.05) and a_hat == pytest.approx(a, rel=0.08) and alpha_hat == pytest.approx(alpha, abs=0.05)
    assert abs(m.delay_s - delay) < 0.06
    assert m.fit > 90


def test_second_order_variant_recovers_an_integer_second_order_plant():
    u = _prbs(6000, bit=300)
    plant = ct.tf([1.2], [0.5, 0.3, 1.0])
    y = ct.forced_response(ct.sample_system(plant, DT, "zoh"), DT * np.arange(u.size), u - u[0]).outputs
    m1, m2 = fit_fractional(u, y, DT, order=1), fit_fractional(u, y, DT, order=2)
    # GL is first-order accurate: its artificial damping caps the fit of a lightly damped plant near 95 %
    assert m2.fit > 93 and m2.fit >= m1.fit
    (a2, al2), (a1, al1) = m2.terms
    assert al2 == pytest.approx(2.0, abs=0.1) and a2 == pytest.approx(0.5, rel=0.15) and m2.K == pytest.approx(1.2, rel=0.05)
    assert al1 == pytest.approx(1.0, abs=0.1) and a1 == pytest.approx(0.3, rel=0.2)


def test_constant_input_is_not_identifiable():
    with pytest.raises(IdentificationError, match="not identifiable"):
        fit_fractional(np.ones(1000), np.zeros(1000), DT)
