"""A rig changed during its record, located by parameters fitted on parts (diagnosis/change.py), on records of
the truth plant (truth_plant.py: written apart from the project's model), the change hidden in the test."""

from __future__ import annotations

import numpy as np
import pytest
import truth_plant

from trms_identification.diagnosis import diagnose, parameter_groups
from trms_identification.diagnosis.change import change_on_parts, change_text
from trms_identification.diagnosis.model import SelectedModel
from trms_identification.diagnosis.windows import Windows
from trms_sim.params import default_params


def _located(rig: truth_plant.Rig, excitation: str, seed: int):
    exp = truth_plant.Experiment(excitation, 120.0, 0.002, seed)
    data, _ = truth_plant.record(rig, exp)
    params = default_params()
    win = Windows(data, params, 5.0, False, False)
    w = win.starts.size
    est, val = np.arange(0, w, 2), np.arange(1, w, 2)
    return change_on_parts(SelectedModel(win), parameter_groups(data, params), est, val, data.t[win.idx[:, 0]], 0.05, 0.10)


@pytest.mark.parametrize(("excitation", "at_s"), [("open_loop", 52.0), ("closed_loop", 67.0)])
def test_a_heavier_beam_from_the_middle_of_the_record_on_is_located(excitation, at_s):
    found = _located(truth_plant.Rig(change_at_s=at_s, change={"Mg": 1.35, "I1": 1.1}), excitation, 7)
    assert found is not None
    change, _split = found
    assert change["channel"] == "pitch" and abs(change["at_s"] - at_s) <= 10.0
    assert change["group"] in ("gravity", "beam_load")  # the gravity torque up by about the factor hidden
    assert change["factor_after"]["Mg"] / change["factor_before"]["Mg"] == pytest.approx(1.35, rel=0.15)
    text = change_text(change)
    assert f"{change['at_s']:g} s" in text and "--from" in text


@pytest.mark.parametrize("excitation", ["open_loop", "closed_loop"])
def test_a_mass_put_on_the_beam_moves_its_gravity_and_its_inertia_together(excitation):
    """A mass at an arm raises the beam's gravity torque and its inertia at once: the beam's load, both factors
    fitted on each side. In closed loop the part after the change holds few validation windows that differ: the
    second fold (fitted on the validation windows, judged on the estimation ones) vouches for it there."""
    found = _located(truth_plant.Rig(change_at_s=47.0, change={"Mg": 1.3, "I1": 1.2}), excitation, 7)
    assert found is not None
    change, _split = found
    assert change["group"] == "beam_load" and abs(change["at_s"] - 47.0) <= 5.0
    for name, factor in (("Mg", 1.3), ("I1", 1.2)):  # a grid of 10 % steps, refined in quarter steps
        assert change["factor_after"][name] / change["factor_before"][name] == pytest.approx(factor, rel=0.05)


def test_the_groups_whose_change_passes_are_compared_at_their_refined_values():
    """A mass put on the beam at 67 s of 120 s in open loop (gravity x 1.29, inertia x 1.11): the beam's load and
    the pitch inertia alone both pass. At their grid values the pitch inertia's split explained the validation
    windows best (before 2026-12-24 it was taken: an inertia 16 % lower after a mass went on); refined on each side's estimation windows
    first (the beam's load has a grid twice as coarse, on two factors), the beam's load does."""
    found = _located(truth_plant.Rig(change_at_s=67.0, change={"Mg": 1.29, "I1": 1.11}), "open_loop", 7)
    assert found is not None
    change, _split = found
    assert change["group"] == "beam_load" and abs(change["at_s"] - 67.0) <= 5.0, change
    assert change["factor_after"]["Mg"] / change["factor_before"]["Mg"] == pytest.approx(1.29, rel=0.05)
    assert change["factor_after"]["I1"] / change["factor_before"]["I1"] == pytest.approx(1.11, rel=0.07)


@pytest.mark.parametrize("excitation", ["open_loop", "closed_loop"])
def test_a_rig_that_stays_as_it_is_has_no_change(excitation):
    assert _located(truth_plant.Rig(), excitation, 7) is None


@pytest.mark.slow
def test_a_step_the_nominal_error_jumps_at_is_no_thrust_drift():
    """A heavier beam from 82 s on in an open-loop record of 180 s: the nominal model's error jumps there (the
    record's ``change_point``), and the selection, which has no change among its candidates, takes a main thrust
    drift for the step. With the jump and a drift the change is sought on parts in the drift's place: the beam's
    gravity (or its load) named as the change, no drift (before 2026-12-24 the jump was reported alone beside the drift)."""
    rig = truth_plant.Rig(change_at_s=82.0, change={"Mg": 1.5, "I1": 1.07})
    data, _ = truth_plant.record(rig, truth_plant.Experiment("open_loop", 180.0, 0.0015, 7))
    d = diagnose(data)
    assert not [f for f in d.findings if f.effect == "thrust_drift"]
    assert d.change is not None and d.change.get("in_model")
    assert d.change["group"] in ("gravity", "beam_load") and abs(d.change["at_s"] - 82.0) <= 10.0
    assert d.change["factor_after"]["Mg"] / d.change["factor_before"]["Mg"] == pytest.approx(1.5, rel=0.15)
