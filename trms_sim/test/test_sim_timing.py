"""LoopTiming: state -> command latency pairing and missed periods, on made-up wall times."""

from __future__ import annotations

import math

import pytest

from trms_sim.timing import PENDING_LIMIT, SILENT_PERIODS, LoopTiming


def test_latency_waits_for_every_channel_and_ignores_unknown_stamps():
    timing = LoopTiming(0.01, {0, 1})
    timing.tick(0.0)
    timing.sent(10, 0.000)
    assert timing.answered(10, 0, 0.0004) is None  # one channel of two
    assert timing.answered(99, 1, 0.0005) is None  # a stamp that was never sent
    assert timing.answered(10, 1, 0.0007) == pytest.approx(0.0007)
    assert timing.answered(10, 1, 0.0009) is None  # a late duplicate counts once
    s = timing.summary()
    assert (s.periods, s.answered, s.unanswered, s.missed_periods) == (1, 1, 0, 0)
    assert s.latency_ms_p50 == pytest.approx(0.7) and s.latency_ms_max == pytest.approx(0.7)
    assert s.over_deadline == 0


def test_periods_over_the_deadline_are_counted_and_named_in_the_line():
    timing = LoopTiming(0.01, {0}, deadline_s=0.002)
    for k, latency in enumerate((0.001, 0.0021, 0.0019, 0.030)):
        timing.sent(k, 0.0)
        timing.answered(k, 0, latency)
    s = timing.summary()
    assert s.over_deadline == 2
    assert "(4 answered, 0 not; 2 over 2 ms)" in s.line()


def test_an_answer_to_a_newer_state_closes_the_older_ones_as_unanswered():
    timing = LoopTiming(0.01, {0})
    for k in range(3):
        timing.sent(k, 0.01 * k)
    timing.answered(2, 0, 0.0205)
    s = timing.summary()
    assert (s.answered, s.unanswered) == (1, 2)
    assert s.latency_ms_p99 == pytest.approx(0.5)


def test_pending_states_are_bounded():
    timing = LoopTiming(0.01, {0})
    for k in range(PENDING_LIMIT + 7):
        timing.sent(k, 0.0)
    assert timing.summary().unanswered == 7
    assert math.isnan(timing.summary().latency_ms_p50)  # nothing answered yet


def test_missed_periods_count_the_whole_periods_in_a_gap_and_a_pause_is_none():
    timing = LoopTiming(0.01, {0})
    for t in (0.0, 0.01, 0.02, 0.0349, 0.07):  # 14.9 ms: on time; 35.1 ms: three periods missed
        timing.tick(t)
    assert timing.summary().missed_periods == 3
    timing.hold()
    timing.tick(5.0)  # after a pause
    timing.tick(5.01)
    assert timing.summary().missed_periods == 3
    assert timing.summary().periods == 7


def test_a_non_positive_period_is_refused():
    with pytest.raises(ValueError, match="period_s"):
        LoopTiming(0.0, {0})



def test_a_channel_that_never_answers_is_not_waited_for_after_a_while():
    timing = LoopTiming(0.01, {0, 1})  # both rotors expected, only the pitch controller runs
    for k in range(200):
        timing.tick(0.01 * k)
        timing.sent(k, 0.01 * k)
        timing.answered(k, 0, 0.01 * k + 0.0005)
    s = timing.summary()
    assert s.answered >= 200 - SILENT_PERIODS - 1 and s.unanswered <= SILENT_PERIODS + 1
    assert s.latency_ms_p50 == pytest.approx(0.5)
