"""The nominal model against every check of shared/spec/trms-model.md, and its two integrators."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from trms_sim import Effect, default_params, equilibrium_pitch_locked_yaw, make_derivative, rhs, simulate, simulate_batch
from trms_sim.effects import (
    Backlash,
    CrossCoupling,
    DeadZone,
    InputDelay,
    SensorOffset,
    ThrustAsymmetry,
    ThrustDrift,
    YawCable,
    YawStopper,
)
from trms_sim.errors import SimulationInputError

P = default_params()


def constant(u_main: float, u_tail: float, seconds: float, dt: float = 0.01) -> np.ndarray:
    return np.tile([u_main, u_tail], (round(seconds / dt), 1))


def test_yaw_locked_pitch_settles_at_asin_of_rotor_torque_over_gravity():
    tr = simulate(constant(1.0, 0.0, 200.0), lock_yaw=True)
    tau = P.k1 * 1.0 / P.T10
    expected = math.asin((P.a1 * tau * abs(tau) + P.b1 * tau) / P.Mg)
    assert expected == pytest.approx(0.378, abs=1e-3)
    assert equilibrium_pitch_locked_yaw(1.0) == pytest.approx(expected)
    # lightly damped with Coulomb friction: it ends within the stick band B2psi / (Mg cos psi)
    assert tr.pitch[-1] == pytest.approx(expected, abs=P.B2psi / (P.Mg * math.cos(expected)) + 1e-4)
    assert np.all(tr.yaw == 0.0) and np.all(tr.x[:, 3] == 0.0)


def test_yaw_free_main_rotor_reaction_spins_the_beam_and_gyroscope_lowers_pitch():
    tr = simulate(constant(1.0, 0.0, 120.0))
    expected_rate = (-P.kc * P.k1 - P.B2phi) / P.B1phi  # (0.22 - B2phi) / B1phi
    assert expected_rate == pytest.approx(2.1)
    assert tr.x[-1, 3] == pytest.approx(expected_rate, rel=1e-3)
    assert tr.pitch[-1] == pytest.approx(0.34, abs=0.01)
    assert tr.pitch[-1] < equilibrium_pitch_locked_yaw(1.0) - 0.02


def test_small_pitch_oscillation_has_the_gravity_pendulum_frequency_and_light_damping():
    # 0.2 rad: the pendulum's amplitude correction (1 - a^2/16) is 0.25 %, and Coulomb friction
    # (which shifts the rest point by B2psi/Mg = 0.003 rad) barely moves the zero crossings
    tr = simulate(constant(0.0, 0.0, 30.0), x0=[0.2, 0.0, 0.0, 0.0], lock_yaw=True)
    early = tr.t <= 10.0
    crossings = np.where(np.diff(np.sign(tr.pitch[early])) != 0)[0]
    period = 2 * np.mean(np.diff(tr.t[crossings]))
    assert 2 * math.pi / period == pytest.approx(math.sqrt(P.Mg / P.I1), rel=0.01)
    assert math.sqrt(P.Mg / P.I1) == pytest.approx(2.17, abs=0.01)
    peaks = [np.max(np.abs(tr.pitch[(tr.t >= a) & (tr.t < a + 3)])) for a in (0.0, 10.0)]
    assert 0.3 * peaks[0] < peaks[1] < 0.9 * peaks[0]  # decays, but slowly


def test_yaw_is_not_bounded():
    tr = simulate(constant(0.0, 1.0, 60.0))
    assert tr.yaw[-1] > 40.0  # 0.75 rad/s steady rate
    assert np.all(np.diff(tr.yaw[200:]) > 0)
    assert np.abs(tr.yaw[-1] - tr.yaw[-1001]) > 5.0  # still moving, no restoring torque


def test_pitch_locked_tail_rotor_drives_yaw_rate_to_torque_balance_and_not_pitch():
    tr = simulate(constant(0.0, 1.0, 60.0), lock_pitch=True)
    tau2 = P.k2 * 1.0 / P.T20
    m2 = P.a2 * tau2 * abs(tau2) + P.b2 * tau2
    assert tr.x[-1, 3] == pytest.approx((m2 - P.B2phi) / P.B1phi, rel=1e-4)
    assert np.all(tr.pitch == 0.0)
    free = simulate(constant(0.0, 1.0, 20.0))
    assert np.all(free.pitch == 0.0)  # the tail rotor does not enter the pitch equation


def test_rhs_is_the_plain_python_control_style_function_of_the_same_model():
    x = [0.3, -0.2, 1.0, 0.5, 0.7, -0.4, 0.2]
    f = make_derivative(P)
    assert_allclose(rhs(0.0, x, [0.8, -0.6], P), f(0.0, *x, 0.8, -0.6), rtol=0, atol=0)
    assert_allclose(rhs(0.0, x, [9.0, -9.0], P), f(0.0, *x, 2.5, -2.5))  # clipped to the range


def test_rk4_converges_to_a_tight_solve_ivp_solution():
    u = constant(1.2, 0.4, 10.0)
    x0 = [0.2, 0.0, 0.0, 0.0, 0.5, 0.1, 0.5]
    f = make_derivative(P)
    ref = solve_ivp(lambda t, y: f(t, *y, 1.2, 0.4), (0, 10), x0, method="DOP853", rtol=1e-11, atol=1e-12, t_eval=np.arange(1001) * 0.01)
    err = [np.max(np.abs(simulate(u, x0=x0, substeps=s).x - ref.y.T), axis=0) for s in (1, 4)]
    assert err[0][0] < 1e-4  # pitch, rad
    assert err[0][2] < 1e-3  # yaw, rad (first order: sign(yaw_rate) switches at the start)
    assert np.all(err[1][:4] < err[0][:4])


def test_voltages_are_clipped_and_nan_refused():
    a = simulate(constant(5.0, -7.0, 5.0))
    b = simulate(constant(2.5, -2.5, 5.0))
    assert_allclose(a.x, b.x, rtol=0, atol=0)
    assert np.all(a.u == [2.5, -2.5])
    u = constant(1.0, 0.0, 1.0)
    u[10, 1] = np.nan
    with pytest.raises(SimulationInputError, match="sample 10"):
        simulate(u)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_batch_matches_single_runs_for_different_parameters_and_inputs(backend):
    rng = np.random.default_rng(3)
    sets = [P.replace(I1=P.I1 * a, kc=P.kc * b) for a, b in rng.uniform(0.7, 1.3, (4, 2))]
    u = rng.uniform(-2.0, 2.0, (4, 1, 2)).repeat(300, axis=1)
    x0 = rng.uniform(-0.3, 0.3, (4, 4))
    batch = simulate_batch(u, params=sets, x0=x0, substeps=2, backend=backend)
    for i in range(4):
        single = simulate(u[i], params=sets[i], x0=x0[i], substeps=2)
        assert_allclose(batch[i].x, single.x, rtol=1e-12, atol=1e-12)


def test_batch_refuses_disagreeing_sizes():
    with pytest.raises(SimulationInputError, match="disagree"):
        simulate_batch(np.zeros((3, 10, 2)), params=[P, P])


class _YawSpring(Effect):
    """A test-only effect: a linear restoring torque on yaw (N m/rad)."""

    name = "test_spring"

    def __init__(self, k: float) -> None:
        self.k = k

    def extra_torques(self, psi, dpsi, phi, dphi, t, sign, tau1=0.0, tau2=0.0):
        return 0.0, -self.k * phi


def test_an_effect_adds_a_term_without_touching_the_nominal_equations():
    u = constant(0.0, 0.5, 60.0)
    nominal = simulate(u)
    sprung = simulate(u, effects=[_YawSpring(0.05)])
    m2 = P.a2 * 0.16 + P.b2 * 0.4  # tail torque at tau2 = 0.4
    assert nominal.yaw[-1] > 10.0
    # approaching from below, it sticks where the spring and Coulomb friction balance M2
    assert sprung.yaw[-1] == pytest.approx((m2 - P.B2phi) / 0.05, rel=0.02)
    batch = simulate_batch(u, effects=[_YawSpring(0.05)], batch=2)
    assert_allclose(batch[1].x, sprung.x, rtol=1e-12, atol=1e-12)
    with pytest.raises(SimulationInputError, match="nominal model only"):
        simulate_batch(u, effects=[_YawSpring(0.05)], backend="numba")


@pytest.mark.parametrize("make", [
    lambda: [ThrustAsymmetry("main", np.linspace(0.5, 1.5, 4))],
    lambda: [ThrustAsymmetry("tail", 0.6), ThrustDrift("main", 0.2, 30.0)],
    lambda: [YawCable(np.linspace(0.01, 0.2, 4), 0.3), YawStopper(0.4)],
    lambda: [DeadZone("main", 0.3), Backlash("tail", np.linspace(0.1, 1.0, 4)), InputDelay("both", 0.1), CrossCoupling(1.4),
             SensorOffset("pitch", 0.1)],
    lambda: [YawCable(0.05, 0.1), YawCable(0.02, -0.4), ThrustDrift("tail", np.linspace(-0.3, 0.3, 4))],
    lambda: [ThrustDrift("main", np.linspace(-0.3, 0.3, 4), saturation_per_min=np.array([0.0, 0.5, 1.0, 3.0])),
             ThrustDrift("tail", 0.2, 10.0, saturation_per_min=2.0)],
])
def test_the_compiled_kernel_runs_the_vocabularys_effects_as_the_array_code_does(make):
    rng = np.random.default_rng(1)
    u = rng.uniform(-2.0, 2.0, (4, 8, 2)).repeat(100, axis=1)
    x0 = rng.uniform(-0.5, 0.5, (4, 4))
    a = simulate_batch(u, 0.01, x0=x0, effects=make(), backend="numpy", substeps=2, t0=3.0)
    b = simulate_batch(u, 0.01, x0=x0, effects=make(), backend="numba", substeps=2, t0=3.0)
    assert_allclose(b.x, a.x, rtol=1e-12, atol=1e-12)
    assert_allclose(b.y, a.y, rtol=1e-12, atol=1e-12)
    assert_allclose(b.u, a.u, rtol=0, atol=0)
