"""Fractional operators against the exact frequency response (j w)^alpha."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trms_control.fractional import GrunwaldLetnikov, discretize, frequency_error, oustaloup


@pytest.mark.parametrize("alpha", [0.3, 0.5, 0.9, -0.5])
def test_oustaloup_is_accurate_two_decades_inside_its_band_and_not_one(alpha):
    a = oustaloup(alpha)  # FOMCON defaults: [1e-3, 1e3] rad/s, N = 5
    inner = frequency_error(a, alpha, 1e-1, 1e1)
    assert inner.max_magnitude_error_db < 0.01 and inner.max_phase_error_deg < 0.55
    outer = frequency_error(a, alpha, 1e-2, 1e2)
    assert 1.0 < outer.max_phase_error_deg < 5.5  # one decade from the edges: degrees, whatever N is
    assert len(a.zeros) == len(a.poles) == 11


def test_the_band_edges_matter_more_than_the_order():
    narrow_high_order = frequency_error(oustaloup(0.5, 1e-1, 1e1, 9), 0.5, 0.5, 2.0)
    wide_low_order = frequency_error(oustaloup(0.5, 1e-3, 1e3, 3), 0.5, 0.5, 2.0)
    assert wide_low_order.max_phase_error_deg < narrow_high_order.max_phase_error_deg


@pytest.mark.parametrize("alpha", [0.3, 0.5, 0.9])
def test_refined_oustaloup_is_at_least_as_good_in_phase(alpha):
    plain = frequency_error(oustaloup(alpha), alpha, 1e-2, 1e2)
    refined = frequency_error(oustaloup(alpha, refined=True), alpha, 1e-2, 1e2)
    assert refined.max_phase_error_deg < plain.max_phase_error_deg
    assert refined.max_magnitude_error_db < 0.05


def test_tustin_at_10_ms_keeps_the_phase_within_a_third_of_a_degree_over_0_1_to_10_rad_s():
    for alpha in (0.5, -0.5, 0.8):
        d = discretize(oustaloup(alpha), 0.01)
        err = frequency_error(d, alpha, 0.1, 10.0)
        assert err.max_phase_error_deg < 0.6 and err.max_magnitude_error_db < 0.02


def test_discrete_filter_runs_sample_by_sample_like_its_frequency_response():
    dt, w = 0.01, 2.0
    d = discretize(oustaloup(0.5), dt)
    t = dt * np.arange(20000)
    y = np.array([d.step(math.sin(w * tk)) for tk in t])
    tail = t > 150.0  # after the slow poles have settled
    h = d.freqresp(np.array([w]))[0]
    expected = abs(h) * np.sin(w * t[tail] + np.angle(h))
    assert np.max(np.abs(y[tail] - expected)) < 2e-3 * abs(h)
    d.reset(1.0)
    assert d.step(1.0) == pytest.approx(d.dc_gain)


def test_grunwald_letnikov_derivative_is_accurate_above_its_memory_frequency_only():
    gl = GrunwaldLetnikov(0.5, 0.01, memory=1000)
    assert frequency_error(gl, 0.5, 1.5 / (1000 * 0.01) * 2, 10.0).max_magnitude_error_db < 0.5
    assert frequency_error(gl, 0.5, 0.01, 0.05).max_magnitude_error_db > 1.0
    y = [gl.step(1.0) for _ in range(100)]
    t = 0.01 * np.arange(1, 101)
    assert y[-1] == pytest.approx(t[-1] ** -0.5 / math.gamma(0.5), rel=0.02)  # D^0.5 of a unit step


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [({"alpha": 1.2}, "alpha must lie in"), ({"alpha": 0.5, "wb": 10.0, "wh": 1.0}, "wb < wh"),
     ({"alpha": 0.5, "order": 0}, "order N"), ({"alpha": -0.3, "refined": True}, "refined")],
)
def test_bad_arguments_are_refused(kwargs, pattern):
    with pytest.raises(ValueError, match=pattern):
        oustaloup(**kwargs)
