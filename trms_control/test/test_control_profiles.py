"""Set-point and voltage profiles, and the refusal of bad definitions."""

from __future__ import annotations

import pytest

from trms_control.profiles import ProfileError, profile_from_mapping, profiles_from_mapping, static_characteristic_staircase


def test_shapes_give_their_values():
    step = profile_from_mapping({"shape": "step", "initial": 0.1, "final": 0.3, "t0": 2.0})
    assert (step.value(1.99), step.value(2.0)) == (0.1, 0.3)
    ramp = profile_from_mapping({"shape": "ramp", "initial": 0.0, "slope": 0.1, "t0": 1.0, "t1": 3.0})
    assert [ramp.value(t) for t in (0.0, 2.0, 5.0)] == pytest.approx([0.0, 0.1, 0.2])
    sq = profile_from_mapping({"shape": "square", "offset": 0.2, "amplitude": 0.1, "period_s": 4.0})
    assert (sq.value(1.0), sq.value(3.0)) == pytest.approx((0.3, 0.1))
    sine = profile_from_mapping({"shape": "sine", "amplitude": 0.5, "frequency_hz": 0.25})
    assert sine.value(1.0) == pytest.approx(0.5)
    prbs = profile_from_mapping({"shape": "prbs", "amplitude": 0.2, "bit_s": 0.5, "seed": 7})
    values = [prbs.value(0.5 * k) for k in range(511)]
    assert set(values) == {0.2, -0.2} and abs(values.count(0.2) - values.count(-0.2)) == 1  # maximal length


def test_the_thesis_static_characteristic_staircase_goes_up_and_down_in_half_volt_steps():
    p = static_characteristic_staircase(30.0)
    levels = [p.value(30.0 * k + 1.0) for k in range(21)]
    assert levels[:11] == pytest.approx([-2.5 + 0.5 * i for i in range(11)])
    assert levels[10:] == pytest.approx([2.5 - 0.5 * i for i in range(11)])
    assert p.duration_s == 21 * 30.0


@pytest.mark.parametrize(
    ("spec", "pattern"),
    [({"pitch": {"shape": "triangle"}}, r"profiles\.pitch\.shape: unknown shape 'triangle'"),
     ({"yaw": {"shape": "staircase", "levels": [0, 1], "dwell_s": -5}}, r"profiles\.yaw\.dwell_s: a duration or time must be >= 0"),
     ({"yaw": {"shape": "step", "final": 1, "durration": 2}}, r"profiles\.yaw\.durration: not a field of shape 'step'"),
     ({"roll": {"shape": "step"}}, "unknown axis or channel 'roll'"),
     ({"pitch": {"shape": "ramp", "t0": 5, "t1": 2}}, r"t1: must be >= t0")],
)
def test_bad_profiles_are_refused_naming_the_field(spec, pattern):
    with pytest.raises(ProfileError, match=pattern):
        profiles_from_mapping(spec)
