"""The controller law: exact IOPID, fractional terms, saturation, anti-windup, bumpless changes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trms_control.controller import AntiWindup, ControllerConfig, ControllerConfigError, PIDController
from trms_sim import default_params, equilibrium_pitch_locked_yaw
from trms_sim.plant import PlantSimulator

P = default_params()
TRIM = (P.a1, P.b1, P.Mg, P.k1, P.T10)
WIDE = {"u_min": -1e9, "u_max": 1e9}


def drive(c: PIDController, errors) -> list:
    return [c.update(e, 0.0) for e in errors]


def test_fopid_reduces_to_iopid_when_orders_are_one():
    rng = np.random.default_rng(0)
    e = rng.normal(0, 0.2, 500)
    a = drive(PIDController(ControllerConfig(mode="iopid", kp=1.0, ki=0.5, kd=0.3)), e)
    b = drive(PIDController(ControllerConfig(mode="fopid", kp=1.0, ki=0.5, kd=0.3, lam=1.0, mu=1.0)), e)
    assert [o.u for o in a] == [o.u for o in b]


@pytest.mark.parametrize("lam", [1.0, 0.5, 0.9, 1.4])
def test_integral_of_a_unit_error_step_is_ki_t_to_the_lambda_over_gamma(lam):
    c = PIDController(ControllerConfig(mode="fopid", ki=2.0, lam=lam, **WIDE))
    out = drive(c, np.ones(200))  # 2 s at 10 ms
    assert out[-1].i == pytest.approx(2.0 * 2.0**lam / math.gamma(lam + 1), rel=0.01)


@pytest.mark.parametrize("mu", [1.0, 0.5, 0.8, 1.5])
def test_derivative_of_a_ramp_is_kd_t_to_the_1_minus_mu_over_gamma(mu):
    c = PIDController(ControllerConfig(mode="fopid", kd=0.5, mu=mu, **WIDE))
    out = [c.update(0.01 * k, 0.0) for k in range(201)]
    assert out[-1].d == pytest.approx(0.5 * 2.0 ** (1 - mu) / math.gamma(2 - mu), rel=0.01)


def test_iopid_integrator_is_exact_and_derivative_can_act_on_the_measurement():
    c = PIDController(ControllerConfig(kp=0.0, ki=1.0, kd=1.0, derivative_on_measurement=True, **WIDE))
    out = [c.update(1.0, 0.0) for _ in range(100)]  # set-point step, constant measurement
    assert out[-1].i == pytest.approx(0.995)  # Tustin of 1/s: (k - 0.5) dt
    assert all(o.d == 0.0 for o in out)  # no derivative kick from a set-point step


def test_output_saturates_and_back_calculation_limits_windup():
    def run(strategy):
        c = PIDController(ControllerConfig(kp=1.0, ki=5.0, antiwindup=strategy))
        out = drive(c, [2.0] * 300 + [-0.5] * 3000)
        recovered = next(k for k, o in enumerate(out[300:]) if not o.saturated)
        return out, recovered

    plain, rec_plain = run(AntiWindup.NONE)
    back, rec_back = run(AntiWindup.BACK_CALCULATION)
    cond, rec_cond = run(AntiWindup.CONDITIONAL_INTEGRATION)
    assert all(o.u == 2.5 and o.saturated for o in back[10:300])
    assert plain[299].i > 20.0 and back[299].i < 3.0 and cond[299].i < 3.0
    assert rec_back < rec_plain and rec_cond < rec_plain


@pytest.mark.parametrize(
    ("change", "naive_jump"),
    [({"kp": 2.0}, True), ({"ki": 1.5}, True), ({"kd": 0.1}, False), ({"lam": 0.7, "mu": 0.6}, True),
     ({"lam": 0.8, "wb": 1e-2, "order": 3}, False)],
)
def test_a_change_at_run_time_is_bumpless(change, naive_jump):
    cfg = ControllerConfig(mode="fopid", kp=1.0, ki=0.5, kd=0.2, lam=0.9, mu=1.0)
    c = PIDController(cfg)
    e = 0.3 * np.sin(0.01 * np.arange(400))
    before = drive(c, e[:300])
    c.configure(cfg.replace(**change))
    after = drive(c, e[300:])
    step_before = abs(before[-1].u - before[-2].u)
    assert abs(after[0].u - before[-1].u) < 3 * step_before + 1e-12
    if naive_jump:  # the same settings taken without the transfer would have jumped
        fresh = PIDController(cfg.replace(**change))
        drive(fresh, e[:300])
        assert abs(fresh.update(e[300], 0.0).u - before[-1].u) > 10 * step_before


def test_pitch_trim_is_the_voltage_that_holds_the_set_point():
    c = PIDController(ControllerConfig(pitch_trim=True, trim_params=TRIM))
    for r in (0.1, 0.3, 0.5):
        u = c.update(r, r).ff
        assert equilibrium_pitch_locked_yaw(u) == pytest.approx(r, abs=1e-9)


def test_yaw_decoupling_opposes_the_main_rotor_command():
    c = PIDController(ControllerConfig(yaw_decoupling=0.4))
    assert c.update(0.0, 0.0, u_main=1.5).ff == pytest.approx(-0.6)


@pytest.mark.parametrize(("mode", "lam", "mu"), [("iopid", 1.0, 1.0), ("fopid", 0.9, 1.0), ("fopid", 1.0, 1.1)])
def test_closed_loop_on_the_nonlinear_model_settles_at_the_set_point(mode, lam, mu):
    c = PIDController(ControllerConfig(mode=mode, kp=1.5, ki=0.8, kd=1.2, lam=lam, mu=mu, pitch_trim=True,
                                       trim_params=TRIM, derivative_on_measurement=True))
    plant = PlantSimulator(P, lock_yaw=True)
    y, ys = plant.reading().pitch, []
    for k in range(4000):
        y = plant.step(c.update(0.3 if k >= 100 else 0.1, y).u, 0.0).pitch
        ys.append(y)
    assert np.max(np.abs(np.array(ys[-500:]) - 0.3)) < 0.006  # within 2 % of the set-point for the last 5 s


@pytest.mark.parametrize(
    ("changes", "pattern"),
    [({"lam": -0.5}, "lambda must lie in"), ({"mu": 2.5}, "mu must lie in"), ({"wb": 10.0, "wh": 1.0}, "wb < wh"),
     ({"u_min": 2.0, "u_max": 1.0}, "u_min must be < u_max"), ({"kp": float("nan")}, "kp must be finite"),
     ({"ki": -1.0}, "ki must be >= 0"), ({"order": 0}, "order"), ({"mode": "pd"}, "'pd' is not a valid Mode"),
     ({"pitch_trim": True}, "trim_params")],
)
def test_invalid_settings_are_refused_naming_the_field(changes, pattern):
    with pytest.raises(ControllerConfigError, match=pattern):
        ControllerConfig(**changes)
