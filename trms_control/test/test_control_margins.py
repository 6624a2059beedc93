"""The delay margin of an axis loop, checked against what the nonlinear loop does with a delay, and the guard on it."""

from __future__ import annotations

import collections
import math

import numpy as np
import pytest

from trms_control.controller import ControllerConfig, Mode, PIDController
from trms_control.margins import DelayGuard, loop_margins
from trms_sim.params import default_params
from trms_sim.plant import PlantSimulator

P = default_params()
TRIM = (P.a1, P.b1, P.Mg, P.k1, P.T10)
# the fault study's pitch loop (a FOPID; its link test delays datagrams by 10 and 50 ms each way)
PITCH = ControllerConfig(mode=Mode.FOPID, kp=9.0, ki=2.3, kd=8.5, lam=1.0, mu=1.2, derivative_on_measurement=True, pitch_trim=True,
                         trim_params=TRIM)


def test_the_law_s_frequency_response_is_what_it_does_to_a_sine():
    """The response the margins use, against the law run sample by sample on a sine (its steady amplitude and phase)."""
    cfg = ControllerConfig(mode=Mode.FOPID, kp=2.0, ki=1.5, kd=0.8, lam=0.7, mu=0.9, u_min=-100.0, u_max=100.0)  # linear
    for w in (0.5, 3.0, 20.0):
        law = PIDController(cfg)
        t = np.arange(round(200.0 / w / cfg.dt)) * cfg.dt
        e = np.sin(w * t)
        u = np.array([law.update(float(v), 0.0).u_unsaturated for v in e])
        tail = t > t[-1] / 2  # the steady part: fit u = a sin + b cos (+ a constant: the integral's offset)
        A = np.column_stack([np.sin(w * t[tail]), np.cos(w * t[tail]), np.ones(tail.sum())])
        a, b, _ = np.linalg.lstsq(A, u[tail], rcond=None)[0]
        h = law.frequency_response(np.array([w]))[0]
        assert abs(complex(a, b) - h) < 0.02 * abs(h), (w, complex(a, b), h)


def _oscillation_growth(delay_samples: int, seconds: float = 30.0) -> float:
    """The pitch loop (yaw locked) at 0.2 rad with its commands delayed: the error's RMS over the last third over the
    one before (after a 0.02 rad nudge). Below 1 the loop settles; above it, the oscillation grows."""
    plant = PlantSimulator(P, dt=0.01, lock_yaw=True)
    law = PIDController(PITCH)
    queue = collections.deque([0.0] * delay_samples)
    y, errors = 0.0, []
    for k in range(round(seconds / 0.01)):
        setpoint = 0.2 if k * 0.01 < 10 else 0.22
        queue.append(law.update(setpoint, y).u)
        y = plant.step(queue.popleft(), 0.0).pitch
        errors.append(setpoint - y)
    e = np.array(errors)[1000:]
    third = len(e) // 3
    return float(np.sqrt(np.mean(e[-third:] ** 2)) / np.sqrt(np.mean(e[third:2 * third] ** 2)))


def test_the_delay_margin_is_where_the_nonlinear_loop_starts_to_oscillate():
    m = loop_margins(PITCH, "pitch", P, 0.2)
    assert 0.03 < m.delay_margin_s < 0.3 and 0 < m.phase_margin_rad < math.pi / 2, m
    assert m.delay_margin_s == pytest.approx(m.phase_margin_rad / m.crossover_rad_s)
    below = int(0.7 * m.delay_margin_s / 0.01)
    above = math.ceil(1.3 * m.delay_margin_s / 0.01)
    assert _oscillation_growth(below) < 0.8  # within the margin: it settles
    assert _oscillation_growth(above) > 1.0  # past it: the oscillation grows (the linearisation holds near 0.2 rad)


def test_a_slower_law_takes_more_delay():
    fast = loop_margins(PITCH, "pitch", P, 0.2)
    slow = loop_margins(PITCH.replace(kp=4.0, kd=3.0), "pitch", P, 0.2)
    assert slow.crossover_rad_s < fast.crossover_rad_s and slow.delay_margin_s > fast.delay_margin_s
    yaw = loop_margins(ControllerConfig(kp=1.0, ki=0.1, kd=2.0, derivative_on_measurement=True), "yaw", P)
    assert math.isfinite(yaw.delay_margin_s) and yaw.delay_margin_s > 0
    with pytest.raises(ValueError, match="axis"):
        loop_margins(PITCH, "roll", P)


def test_the_guard_warns_past_the_margin_and_rests_past_the_limit():
    g = DelayGuard(0.08, 0.2, persist=5, recover_s=2.0)
    for k in range(20):
        assert g.update(0.01, k * 0.01).level == "ok"
    for k in range(4):  # a few late datagrams are not a slow link
        assert g.update(0.12, 0.2 + k * 0.01).level == "ok"
    assert g.update(0.12, 0.25).level == "warning" and "80 ms" in g.state.reason and g.first_warning_s == 0.25
    assert g.update(math.nan, 0.26).level == "warning"  # no report: no change
    assert g.update(0.01, 0.27).level == "ok"
    for k in range(5):
        state = g.update(0.35, 0.3 + k * 0.01)
    assert state.level == "rest" and "limit 200 ms" in state.reason
    assert g.update(0.05, 1.0).level == "rest"  # within the margin, but not for 2 s yet
    assert g.update(0.05, 2.5).level == "rest"
    assert g.update(0.05, 3.0).level == "ok"
    with pytest.raises(ValueError, match="limit"):
        DelayGuard(0.1, 0.0)
