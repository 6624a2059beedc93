"""The effects vocabulary of shared/spec/trms-model.md as optional model terms."""

from __future__ import annotations

import numpy as np
import pytest

from trms_sim import simulate, simulate_batch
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
    build_effects,
    effects_spec,
)
from trms_sim.errors import ParameterFileError
from trms_sim.model import equilibrium_pitch_locked_yaw
from trms_sim.params import load_config

DT = 0.01


def const(u1: float, u2: float, n: int) -> np.ndarray:
    return np.tile([u1, u2], (n, 1))


def test_dead_zone_keeps_the_rotor_still_below_its_threshold_and_shifts_above():
    small = simulate(const(0.3, 0.0, 500), DT, lock_yaw=True, effects=[DeadZone("main", 0.4)])
    assert np.max(np.abs(small.pitch)) == 0.0
    big = simulate(const(1.2, 0.0, 6000), DT, lock_yaw=True, effects=[DeadZone("main", 0.4)])
    assert big.pitch[-1] == pytest.approx(equilibrium_pitch_locked_yaw(0.8), abs=2e-3)


def test_thrust_asymmetry_changes_only_the_backward_direction():
    fwd = simulate(const(1.0, 0.0, 6000), DT, lock_yaw=True, effects=[ThrustAsymmetry("main", 0.5)])
    assert fwd.pitch[-1] == pytest.approx(equilibrium_pitch_locked_yaw(1.0), abs=2e-3)
    back = simulate(const(-1.0, 0.0, 6000), DT, lock_yaw=True, effects=[ThrustAsymmetry("main", 0.5)])
    nominal = simulate(const(-1.0, 0.0, 6000), DT, lock_yaw=True)
    assert np.sin(back.pitch[-1]) == pytest.approx(0.5 * np.sin(nominal.pitch[-1]), rel=0.01)  # M1 = Mg sin(psi)


def test_backlash_makes_the_static_characteristic_a_loop():
    up = np.r_[np.linspace(0, 1.5, 2000), np.full(1000, 1.5), np.full(3000, 1.0)]  # up to 1.5 V (settled), back to 1.0 V
    down = np.full(6000, 1.0)
    a = simulate(np.column_stack([up, 0 * up]), DT, lock_yaw=True, effects=[Backlash("main", 0.6)])
    b = simulate(np.column_stack([down, 0 * down]), DT, lock_yaw=True, effects=[Backlash("main", 0.6)])
    assert a.u[-1, 0] == pytest.approx(1.2, abs=1e-3) and b.u[-1, 0] == pytest.approx(1.0)  # 1.5 - 0.3 V, held on the way back
    assert a.pitch[-1] > b.pitch[-1] + 0.05


@pytest.mark.parametrize("rotor", ["main", "tail"])
def test_backlash_is_a_play_on_the_rotor_state_after_the_motor_lag(rotor):
    """The rotor's state (tau) with the play is the play of the free rotor's state, written out here by its
    definition; a play on the voltage before the lag gives another state (it lets the lag's transient through)."""
    from trms_sim.params import default_params

    rng = np.random.default_rng(3)
    i, width = ("main", "tail").index(rotor), 0.5
    u = np.zeros((4000, 2))
    u[100:, i] = np.clip(np.cumsum(rng.normal(0, 0.06, 3900)), -2.0, 2.0)  # from rest
    free = simulate(u, DT, substeps=4)
    played = simulate(u, DT, substeps=4, effects=[Backlash(rotor, width)])
    p = default_params()
    k, T0 = (p.k1, p.T10) if i == 0 else (p.k2, p.T20)
    half = 0.5 * width * k / T0  # the play's half width on tau: the voltage's times the lag's steady-state gain
    y = np.empty(free.x.shape[0])
    y[0] = free.x[0, 4 + i]
    for n in range(1, y.size):
        y[n] = min(max(y[n - 1], free.x[n, 4 + i] - half), free.x[n, 4 + i] + half)
    assert np.max(np.abs(played.x[:, 4 + i] - y)) < 1e-6 * np.max(np.abs(y))
    on_voltage = np.empty(u.shape[0])  # the play before the lag: a different rotor state
    on_voltage[0] = u[0, i]
    for n in range(1, u.shape[0]):
        on_voltage[n] = min(max(on_voltage[n - 1], u[n, i] - width / 2), u[n, i] + width / 2)
    other = u.copy()
    other[:, i] = on_voltage
    assert np.max(np.abs(simulate(other, DT, substeps=4).x[:, 4 + i] - y)) > 10 * np.max(np.abs(played.x[:, 4 + i] - y))
    assert np.max(np.abs(played.x[:, 4 + i] - free.x[:, 4 + i])) > 0.5 * half  # the play does something


def test_backlash_follows_the_lag_of_the_model_it_is_added_to():
    """A slower rotor (T10 / T11 halved): the play is on that rotor's lag, not the nominal one's."""
    from trms_sim.params import default_params

    p = default_params()
    slow = p.replace(T11=2 * p.T11)
    u = np.zeros((3000, 2))
    u[50:, 0] = 1.5 * np.sin(np.linspace(0, 12, 2950))
    free = simulate(u, DT, params=slow, substeps=4)
    played = simulate(u, DT, params=slow, substeps=4, effects=[Backlash("main", 0.6)])
    half = 0.3 * slow.k1 / slow.T10
    y = np.empty(free.x.shape[0])
    y[0] = free.x[0, 4]
    for n in range(1, y.size):
        y[n] = min(max(y[n - 1], free.x[n, 4] - half), free.x[n, 4] + half)
    assert np.max(np.abs(played.x[:, 4] - y)) < 1e-6 * np.max(np.abs(y))


def test_input_delay_shifts_the_response_by_whole_samples():
    u = np.r_[np.zeros((50, 2)), const(1.0, 0.5, 450)]
    plain = simulate(u, DT)
    late = simulate(u, DT, effects=[InputDelay("both", 0.2)])
    assert np.array_equal(late.x[20:], plain.x[:-20])
    only_tail = simulate(u, DT, effects=[InputDelay("tail", 0.2)])
    assert np.array_equal(only_tail.u[70:, 0], plain.u[70:, 0]) and np.array_equal(only_tail.u[70:, 1], plain.u[50:-20, 1])


def test_yaw_cable_gives_a_finite_yaw_and_the_stopper_a_bound():
    u = const(0.0, 1.0, 6000)
    free = simulate(u, DT, lock_pitch=True)
    assert free.yaw[-1] > 20  # the nominal yaw turns on and on
    cable = simulate(u, DT, lock_pitch=True, effects=[YawCable(0.1, 0.2)])
    m2 = 0.02 * 0.8 ** 2 + 0.09 * 0.8  # M2 at tau2 = k2 u2 / T20
    assert cable.yaw[-1] == pytest.approx(0.2 + (m2 - 0.01) / 0.1, rel=0.02)  # spring balances M2 less Coulomb friction
    stop = simulate(u, DT, lock_pitch=True, effects=[YawStopper(1.5)])
    assert 1.5 < np.max(stop.yaw) < 1.6


def test_drift_offset_and_cross_coupling():
    drift = simulate(const(1.0, 0.0, 12000), DT, lock_yaw=True, effects=[ThrustDrift("main", 0.1)])
    assert np.sin(drift.pitch[-1]) == pytest.approx(1.2 * np.sin(equilibrium_pitch_locked_yaw(1.0)), rel=0.02)  # 1 + 0.1 x 2 min
    # a drift that saturates: the same slope at the start, 1 + 0.1 / 1 (1 - exp(-2)) after 2 min at 1 per minute
    warm = simulate(const(1.0, 0.0, 12000), DT, lock_yaw=True, effects=[ThrustDrift("main", 0.1, saturation_per_min=1.0)])
    assert np.sin(warm.pitch[-1]) == pytest.approx((1.0 + 0.1 * (1.0 - np.exp(-2.0))) * np.sin(equilibrium_pitch_locked_yaw(1.0)), rel=0.02)
    assert ThrustDrift("main", 0.1, saturation_per_min=1.0).change_over(120.0) == pytest.approx(0.1 * (1.0 - np.exp(-2.0)))
    assert ThrustDrift("main", 0.1).change_over(120.0) == pytest.approx(0.2)
    off = simulate(const(1.0, 0.0, 300), DT, effects=[SensorOffset("pitch", 0.05)])
    assert np.allclose(off.pitch - off.x[:, 0], 0.05)
    nominal = simulate(const(1.0, 0.0, 3000), DT, lock_pitch=True)
    double = simulate(const(1.0, 0.0, 3000), DT, lock_pitch=True, effects=[CrossCoupling(2.0)])
    assert np.sign(double.x[-1, 3]) == np.sign(nominal.x[-1, 3]) and abs(double.x[-1, 3]) > 1.5 * abs(nominal.x[-1, 3])


def test_batch_with_one_parameter_value_per_member_equals_single_runs():
    rng = np.random.default_rng(0)
    u = np.clip(np.cumsum(rng.normal(0, 0.05, (800, 2)), axis=0), -2.5, 2.5)
    widths, delays = np.array([0.0, 0.3, 0.7]), np.array([0.0, 0.05, 0.13])
    batch = simulate_batch(u, DT, effects=[Backlash("main", widths), InputDelay("tail", delays), YawCable(np.array([0.0, 0.05, 0.2]))],
                           backend="numpy")
    for i in range(3):
        one = simulate(u, DT, effects=[Backlash("main", widths[i]), InputDelay("tail", delays[i]), YawCable([0.0, 0.05, 0.2][i])])
        assert np.allclose(batch.x[i], one.x, atol=1e-12)


def test_parameter_files_name_effects_with_their_parameters(tmp_path):
    f = tmp_path / "rig.yaml"
    f.write_text("base: feedback_33_220\nparameters: {}\neffects:\n"
                 "  dead_zone: [{channel: main, threshold_v: 0.2}, {channel: tail, threshold_v: 0.1}]\n"
                 "  yaw_cable: {stiffness_nm_per_rad: 0.05}\n")
    cfg = load_config(f)
    effects = build_effects(cfg.effects)
    assert [e.name for e in effects] == ["dead_zone", "dead_zone", "yaw_cable"]
    assert build_effects(effects_spec(effects))[1].parameters() == {"channel": "tail", "threshold_v": 0.1}
    f.write_text("base: feedback_33_220\nparameters: {}\neffects:\n  dead_zone: {channel: left, threshold_v: 0.2}\n")
    with pytest.raises(ParameterFileError, match=r"dead_zone.*channel must be 'main' or 'tail', got 'left'"):
        load_config(f)
    f.write_text("base: feedback_33_220\nparameters: {}\neffects:\n  backlash: {channel: main, width_v: -1}\n")
    with pytest.raises(ParameterFileError, match="width_v must lie in"):
        load_config(f)
