"""The thesis's IOPID tables (4.2, 4.4) reproduced from its printed gains and models."""

from __future__ import annotations

import pytest

from trms_control.thesis_table import compare, format_table

# Rows that cannot agree (shared/notes/reference-facts.md): elevation NM-ISE prints PSO-ISE's gains
# with other times, and NM-ITSE's printed times do not follow from its gains; azimuth NM-ITAE
# prints a rise time (4.40 s) that its gains do not give (1.89 s).
EXPECTED_TO_DISAGREE = {"elevation": {"NM-ITSE", "NM-ISE"}, "azimuth": {"NM-ITAE"}}
TOLERANCE_PCT = 3.0


@pytest.fixture(scope="module")
def tables():
    return {axis: compare(axis) for axis in ("elevation", "azimuth")}


@pytest.mark.parametrize("axis", ["elevation", "azimuth"])
def test_rise_and_settling_times_agree_within_3_percent_except_the_named_rows(tables, axis):
    results = tables[axis]
    print("\n" + format_table(axis, results))
    agree, disagree = set(), set()
    for row, m in results:
        ok = all(abs(c - p) / p * 100 <= TOLERANCE_PCT for c, p in ((m.rise_time, row.rise_time), (m.settling_time, row.settling_time)))
        (agree if ok else disagree).add(row.name)
    assert disagree == EXPECTED_TO_DISAGREE[axis]
    assert len(agree) >= 10


def test_elevation_ga_iae_overshoot_matches_and_ga_itse_does_not(tables):
    by_name = {row.name: (row, m) for row, m in tables["elevation"]}
    row, m = by_name["GA-IAE"]
    assert m.overshoot == pytest.approx(row.overshoot, abs=0.5)
    row, m = by_name["GA-ITSE"]
    assert m.overshoot == pytest.approx(30.8, abs=0.2)  # printed 20.7 %: the table is inconsistent here
