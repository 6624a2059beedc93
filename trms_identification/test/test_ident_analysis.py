"""Analysis of the thesis's identified models (sections 3.4.3 and 3.4.4)."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import signal

from trms_control.thesis_table import models
from trms_identification.analysis import analyse, plot_bode, plot_root_locus, routh_table


@pytest.fixture(scope="module")
def results():
    return {axis: analyse(tf) for axis, tf in models().items()}


def test_elevation_poles_ranks_and_step_match_the_thesis(results):
    a = results["elevation"]
    assert_allclose(a.poles, [-1.1686, -0.0539 - 1.9795j, -0.0539 + 1.9795j], atol=1e-3)
    assert a.stable and a.routh_sign_changes == 0 and np.all(a.routh[:, 0] > 0)
    assert (a.order, a.controllability_rank, a.observability_rank, a.output_controllability_rank) == (3, 3, 3, 1)
    # the thesis prints rise 0.8462 s, settling 59.4240 s, overshoot 39.5633 %, peak 190.9785 at
    # 2.1279 s (python-control's step_info, without interpolating the crossings, gives rise 0.827 s)
    assert a.step.rise_time == pytest.approx(0.8462, rel=0.005)
    assert a.step.settling_time == pytest.approx(59.424, rel=0.005)
    # the printed peak (190.9785 at 2.1279 s, overshoot 39.5633 %) comes from a coarse time grid, as
    # python-control's default grid gives the same; on a fine grid the peak is higher and later
    assert a.step.overshoot == pytest.approx(39.5633, abs=0.15)
    assert a.step.peak == pytest.approx(190.9785, rel=1e-3) and a.step.peak_time == pytest.approx(2.1279, abs=0.05)
    t = np.linspace(0, 5, 50001)
    _, y = signal.step((models()["elevation"].num[0][0], models()["elevation"].den[0][0]), T=t)
    assert (a.step.peak, a.step.peak_time) == (pytest.approx(y.max(), rel=1e-6), pytest.approx(t[np.argmax(y)], abs=2e-3))


def test_azimuth_poles_and_ranks_match_the_thesis(results):
    a = results["azimuth"]
    assert_allclose(a.poles, [-0.3204 - 0.3040j, -0.3204 + 0.3040j], atol=1e-3)
    assert a.stable and (a.controllability_rank, a.observability_rank, a.output_controllability_rank) == (2, 2, 1)


def test_canonical_forms_realise_the_transfer_function(results):
    for axis, tf in models().items():
        for form in (results[axis].controllable_form, results[axis].observable_form):
            ss = ct.ss(form.A, form.B, form.C, form.D)
            w = np.array([0.1, 1.0, 3.0])
            assert_allclose(ss(1j * w).squeeze(), tf(1j * w).squeeze(), rtol=1e-9)


def test_routh_counts_right_half_plane_poles():
    unstable = analyse(ct.tf([1.0], [1.0, 1.0, -2.0]), step_horizon_s=5.0)  # (s + 2)(s - 1)
    assert unstable.routh_sign_changes == 1 and not unstable.stable
    assert_allclose(routh_table([1.0, 2.0, 3.0, 4.0])[:, 0], [1.0, 2.0, 1.0, 4.0])


def test_bode_and_root_locus_plots_are_png(tmp_path):
    tf = models()["elevation"]
    for path in (plot_bode(tf, tmp_path / "bode.png"), plot_root_locus(tf, tmp_path / "rl.png")):
        assert path.read_bytes()[:4] == b"\x89PNG"
