"""The population loop equals the one-at-a-time loop, and tuning with it keeps the thesis's rules."""

from __future__ import annotations

import numpy as np
import pytest

from trms_control.batch_loop import closed_loop_linear, closed_loop_nonlinear, law_table
from trms_control.controller import AntiWindup, ControllerConfig, Mode, PIDController
from trms_control.optimize import FAILURE_COST
from trms_control.thesis_table import models
from trms_control.tuning import THESIS_BOUNDS, LoopModel, TuningProblem, tune


def _configs(n: int, seed: int = 1) -> list[ControllerConfig]:
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        fo = i % 2 == 0
        out.append(ControllerConfig(kp=rng.uniform(0, 0.01), ki=rng.uniform(0, 0.1), kd=rng.uniform(0, 0.1), dt=0.01,
                                    mode=Mode.FOPID if fo else Mode.IOPID, lam=rng.uniform(0.1, 2) if fo else 1.0,
                                    mu=rng.uniform(0.1, 2) if fo else 1.0, derivative_on_measurement=bool(i % 4 < 2),
                                    antiwindup=(AntiWindup.BACK_CALCULATION, AntiWindup.NONE)[i % 2], u_min=-0.05, u_max=0.05))
    return out


@pytest.mark.parametrize("dom", [True, False])
def test_population_loop_equals_the_one_at_a_time_loop(dom):
    model = LoopModel(models()["elevation"], 0.01)
    configs = [c for c in _configs(16) if c.derivative_on_measurement == dom]
    n = 3001
    y, u = closed_loop_linear(model.A, model.B, model.C, law_table(configs), np.ones(n))
    for i, c in enumerate(configs):
        ref_y, ref_u = model.closed_loop(c, 1.0, n)
        assert np.array_equal(np.isnan(y[i]), np.isnan(ref_y)), i
        ok = np.isfinite(ref_y)
        scale = 1.0 + np.abs(ref_y[ok]).max()
        assert np.max(np.abs(y[i][ok] - ref_y[ok])) <= 1e-9 * scale, (i, c)
        assert np.max(np.abs(u[i][ok] - ref_u[ok])) <= 1e-9 * (1 + np.abs(ref_u[ok]).max())
    assert np.any(np.abs(u) >= 0.05 - 1e-12)  # the limits were reached: saturation and anti-windup took part


def test_nonlinear_population_loop_equals_the_controllers_around_the_model():
    """Both axes around the nonlinear model: the kernel against PIDController + simulate_batch one step at a time."""
    from trms_sim.integrate import simulate_batch
    from trms_sim.model import coefficients
    from trms_sim.params import default_params

    dt, n = 0.01, 400
    p = default_params()
    trim = (p.a1, p.b1, p.Mg, p.k1, p.T10)
    pitch = [ControllerConfig(mode=Mode.FOPID, kp=1.5, ki=0.8, kd=1.2, lam=0.9, mu=1.1, pitch_trim=True, trim_params=trim, dt=dt),
             ControllerConfig(mode=Mode.IOPID, kp=2.0, ki=0.5, kd=1.0, pitch_trim=True, trim_params=trim, dt=dt)]
    yaw = [ControllerConfig(mode=Mode.IOPID, kp=3.0, ki=1.0, kd=2.0, yaw_decoupling=1.0, dt=dt),
           ControllerConfig(mode=Mode.FOPID, kp=2.0, ki=0.5, kd=1.5, lam=1.1, mu=0.8, yaw_decoupling=0.5, dt=dt)]
    t = np.arange(n) * dt
    rp, ry = np.where(t >= 0.5, 0.2, 0.0), np.where(t >= 2.0, 0.5, 0.0)
    ff = np.array([PIDController(pitch[0]).update(r, 0.0).ff for r in rp])  # the trim at each set-point
    states, volts = closed_loop_nonlinear(np.array(coefficients(p)), np.zeros(7), law_table(pitch), law_table(yaw), rp, ry, ff, dt=dt)
    for b in range(2):
        cp, cy = PIDController(pitch[b]), PIDController(yaw[b])
        x, u1_prev = np.zeros(7), 0.0
        for k in range(n):
            assert np.allclose(states[b, k], x, rtol=1e-9, atol=1e-12), (b, k)
            u1 = cp.update(rp[k], x[0]).u
            u2 = cy.update(ry[k], x[2], u_main=u1_prev).u
            assert volts[b, k, 0] == pytest.approx(u1, rel=1e-9, abs=1e-12) and volts[b, k, 1] == pytest.approx(u2, rel=1e-9, abs=1e-12)
            x = simulate_batch(np.array([[[u1, u2]]]), dt=dt, x0=x[None, :]).x[0, 1]
            u1_prev = u1


def test_dead_zones_in_the_nonlinear_loop_act_between_the_command_and_the_plant():
    """The loop's dead zones against trms_sim.effects.DeadZone applied to each command before simulate_batch."""
    from trms_sim.effects import DeadZone
    from trms_sim.integrate import simulate_batch
    from trms_sim.model import coefficients
    from trms_sim.params import default_params

    dt, n = 0.01, 300
    p = default_params()
    trim = (p.a1, p.b1, p.Mg, p.k1, p.T10)
    pitch = [ControllerConfig(mode=Mode.IOPID, kp=2.0, ki=0.5, kd=1.0, pitch_trim=True, trim_params=trim, dt=dt)]
    yaw = [ControllerConfig(mode=Mode.IOPID, kp=3.0, ki=1.0, kd=2.0, yaw_decoupling=1.0, dt=dt)]
    t = np.arange(n) * dt
    rp, ry = np.where(t >= 0.5, 0.2, 0.0), np.where(t >= 1.0, 0.4, 0.0)
    ff = np.array([PIDController(pitch[0]).update(r, 0.0).ff for r in rp])
    zones = (DeadZone("main", 0.6), DeadZone("tail", 0.45))
    states, volts = closed_loop_nonlinear(np.array(coefficients(p)), np.zeros(7), law_table(pitch), law_table(yaw), rp, ry, ff,
                                          dt=dt, dead_zone_v=(0.6, 0.45))
    plain, _ = closed_loop_nonlinear(np.array(coefficients(p)), np.zeros(7), law_table(pitch), law_table(yaw), rp, ry, ff, dt=dt)
    cp, cy = PIDController(pitch[0]), PIDController(yaw[0])
    x, u1_prev, inside = np.zeros(7), 0.0, 0
    for k in range(n):
        assert np.allclose(states[0, k], x, rtol=1e-9, atol=1e-12), k
        u1 = cp.update(rp[k], x[0]).u
        u2 = cy.update(ry[k], x[2], u_main=u1_prev).u
        assert volts[0, k] == pytest.approx([u1, u2], rel=1e-9, abs=1e-12)  # the commands, before the dead zones
        u = np.array([[[u1, u2]]])
        for z in zones:
            u = z.input_stage(u, t[k])
        inside += int(0.0 < abs(u1) < 0.6 or 0.0 < abs(u2) < 0.45)
        x = simulate_batch(u, dt=dt, x0=x[None, :]).x[0, 1]
        u1_prev = u1
    assert inside > 0 and np.max(np.abs(states[0, :, 2] - plain[0, :, 2])) > 1e-3  # the zones were met and changed the run


def test_batch_cost_counts_invalid_and_diverging_candidates_as_failures():
    wide = ControllerConfig(derivative_on_measurement=True, u_min=-1e12, u_max=1e12)  # no limit: an unstable loop diverges
    problem = TuningProblem(LoopModel(models()["elevation"], 0.01), mode="fopid", criterion="itae", horizon_s=20.0,
                            bounds=dict(THESIS_BOUNDS), base=wide)
    X = np.array([[0.002, 0.01, 0.005, 1.0, 1.0],    # a reasonable loop
                  [0.002, 0.01, 0.005, 0.0, 1.0],    # lambda 0: invalid
                  [5.0, 5.0, 5.0, 1.0, 1.0]])        # far outside the thesis box: unstable
    c = problem.batch_cost(X)
    assert c[0] < FAILURE_COST and c[1] == FAILURE_COST and c[2] == FAILURE_COST
    assert c[0] == pytest.approx(problem.cost(X[0]))
    res = tune(problem, "pso", iterations=2, population=6)
    assert res.optim.evaluations == 18 and 0 <= res.optim.failures <= 18
