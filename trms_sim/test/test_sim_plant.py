"""The steppable plant and the command checks the simulator node applies."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from trms_sim import SimulationInputError, default_params, simulate
from trms_sim.plant import FLAG_CLIPPED, FLAG_COMMAND_TIMEOUT, FLAG_REJECTED, CommandGate, PlantSimulator


def test_gate_rejects_non_finite_holds_last_good_and_warns_once_per_burst():
    g = CommandGate(0.5)
    g.submit(0, 1.2, 0.0)
    warns = [g.submit(0, v, 0.01 * i).warn for i, v in enumerate([math.nan, math.inf, -math.inf], 1)]
    assert warns == [True, False, False]
    assert g.rejected == 3
    u1, _, flags = g.output(0.04)
    assert u1 == 1.2 and flags & FLAG_REJECTED
    g.submit(0, 1.0, 0.05)  # a good value ends the burst
    assert g.submit(0, math.nan, 0.06).warn


def test_gate_clips_to_the_voltage_range_and_flags_it():
    g = CommandGate(0.5)
    assert g.submit(1, -4.0, 0.0).clipped
    u1, u2, flags = g.output(0.0)
    assert (u1, u2) == (0.0, -2.5) and flags & FLAG_CLIPPED and g.clipped == 1
    assert g.output(0.01)[2] & FLAG_CLIPPED == 0  # flags are per period


def test_gate_applies_zero_volts_after_the_command_timeout():
    g = CommandGate(0.5)
    g.submit(0, 1.5, 1.0)
    g.submit(1, 0.7, 1.2)
    assert g.output(1.5)[:2] == (1.5, 0.7)
    u1, u2, flags = g.output(1.6)
    assert (u1, u2) == (0.0, 0.7) and flags & FLAG_COMMAND_TIMEOUT


def test_plant_steps_match_the_batch_free_simulation():
    plant = PlantSimulator(default_params(), dt=0.01, substeps=2, x0=[0.1, 0, 0, 0])
    u = np.tile([1.0, 0.3], (500, 1))
    readings = [plant.step(*uk) for uk in u]
    ref = simulate(u, 0.01, x0=[0.1, 0, 0, 0], substeps=2)
    assert_allclose([r.pitch for r in readings], ref.pitch[1:], rtol=0, atol=0)
    assert readings[-1].t == pytest.approx(5.0)


def test_noise_is_seeded_and_restarts_on_reset_and_quantisation_rounds():
    q = 2 * math.pi / 4096
    a = PlantSimulator(default_params(), noise_std_rad=(0.001, 0.002), quantum_rad=q, seed=7)
    b = PlantSimulator(default_params(), noise_std_rad=(0.001, 0.002), quantum_rad=q, seed=7)
    ra = [a.step(1.0, 0.5).pitch for _ in range(200)]
    rb = [b.step(1.0, 0.5).pitch for _ in range(200)]
    assert ra == rb
    assert all(abs(v / q - round(v / q)) < 1e-9 for v in ra)
    a.reset()
    assert [a.step(1.0, 0.5).pitch for _ in range(200)] == ra
    c = PlantSimulator(default_params(), noise_std_rad=(0.001, 0.002), seed=8)
    assert [c.step(1.0, 0.5).pitch for _ in range(200)] != ra


def test_plant_refuses_bad_options():
    with pytest.raises(SimulationInputError, match="dt"):
        PlantSimulator(default_params(), dt=0.0)
    with pytest.raises(SimulationInputError, match="x0"):
        PlantSimulator(default_params(), x0=[0.0, 1.0])
