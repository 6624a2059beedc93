"""A rig changed during its record, located by parameters fitted on parts (diagnosis/change.py), on records of
the truth plant (truth_plant.py: written apart from the project's model), the change hidden in the test."""

from __future__ import annotations

import numpy as np
import pytest
import truth_plant

from trms_identification.diagnosis import parameter_groups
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
    if change["group"] == "gravity":  # the gravity torque up by about the factor hidden
        assert change["factor_after"]["Mg"] / change["factor_before"]["Mg"] == pytest.approx(1.35, rel=0.15)
    text = change_text(change)
    assert f"{change['at_s']:g} s" in text and "--from" in text


@pytest.mark.parametrize("excitation", ["open_loop", "closed_loop"])
def test_a_rig_that_stays_as_it_is_has_no_change(excitation):
    assert _located(truth_plant.Rig(), excitation, 7) is None
