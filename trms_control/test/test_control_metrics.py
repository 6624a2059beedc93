"""Step metrics on the change from the initial value, and the integral criteria."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trms_control.metrics import integral_criteria, step_metrics


def second_order(t, zeta=0.3, wn=2.0):
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)
    return 1 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta**2)


def test_a_step_from_0_2_to_0_4_rad_gives_the_same_metrics_as_from_0_to_1():
    t = np.linspace(0, 20, 20001)
    unit = step_metrics(t, second_order(t), setpoint=1.0)
    shifted = step_metrics(t, 0.2 + 0.2 * second_order(t), setpoint=0.4)
    zeta = 0.3
    assert unit.overshoot == pytest.approx(100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), rel=1e-3)
    for name in ("rise_time", "settling_time", "overshoot", "peak_time"):
        assert getattr(shifted, name) == pytest.approx(getattr(unit, name), rel=1e-6), name
    assert shifted.peak == pytest.approx(0.2 + 0.2 * unit.peak)
    assert shifted.steady_state_error == pytest.approx(0.0, abs=1e-5)  # decays as exp(-0.6 t): 1e-6 at 20 s


def test_a_downward_step_and_the_step_time_are_handled():
    t = np.linspace(0, 25, 25001)
    y = np.where(t < 5, 0.5, 0.5 - 0.3 * second_order(np.clip(t - 5, 0, None)))
    down = step_metrics(t, y, t_step=5.0)
    up = step_metrics(t[:20001], second_order(t[:20001]))
    assert down.rise_time == pytest.approx(up.rise_time, rel=1e-4)
    assert down.overshoot == pytest.approx(up.overshoot, rel=1e-4)
    assert down.peak < 0.2  # the extreme in the direction of the change


def test_first_order_rise_time_is_ln9_tau():
    t = np.linspace(0, 20, 200001)
    m = step_metrics(t, 1 - np.exp(-t / 2.0), final_value=1.0)
    assert m.rise_time == pytest.approx(2.0 * math.log(9), rel=1e-4)
    assert m.settling_time == pytest.approx(2.0 * math.log(50), rel=1e-4)
    assert m.overshoot == 0.0


def test_integral_criteria_of_a_known_error():
    t = np.linspace(0, 10, 100001)
    e = np.exp(-t)
    c = integral_criteria(t, e)
    assert c["IAE"] == pytest.approx(1 - math.exp(-10), rel=1e-6)
    assert c["ISE"] == pytest.approx(0.5 * (1 - math.exp(-20)), rel=1e-6)
    assert c["ITAE"] == pytest.approx(1.0, rel=1e-3)
    assert c["ITSE"] == pytest.approx(0.25, rel=1e-3)
    assert integral_criteria(t, -e)["IAE"] == pytest.approx(c["IAE"])


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="NaN"):
        step_metrics(np.arange(5.0), np.array([0, 1, np.nan, 1, 1.0]))
    with pytest.raises(ValueError, match="same length"):
        step_metrics(np.arange(5.0), np.arange(4.0))
