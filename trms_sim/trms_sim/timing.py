"""Timing of a real-time loop as the plant sees it: state -> command latency and missed periods.

The simulator (or a hardware bridge) publishes the state of period k at wall time w_k and the
controllers answer with commands stamped like that state. :class:`LoopTiming` pairs them: the
latency of period k is the wall time from w_k until the last expected channel's command for k
arrived. A period is missed when two ticks are more than 1.5 periods apart (every whole period in
the gap but one counts). Plain Python, wall times in s from any monotonic clock.
"""

from __future__ import annotations

from collections import OrderedDict, deque
from dataclasses import dataclass

import numpy as np

__all__ = ["LoopTiming", "TimingSummary"]

PENDING_LIMIT = 100  # states still waiting for an answer; older ones count as unanswered
SILENT_PERIODS = 50  # a channel without any answer for this many periods is not waited for (one controller running)


@dataclass(frozen=True)
class TimingSummary:
    """Latency percentiles in ms over the answered periods, and the counts."""

    periods: int
    answered: int
    unanswered: int
    missed_periods: int
    latency_ms_p50: float
    latency_ms_p99: float
    latency_ms_max: float
    over_deadline: int = 0
    deadline_ms: float = 2.0

    def line(self) -> str:
        """One log line."""
        return (f"{self.periods} periods, state->command latency p50 {self.latency_ms_p50:.3f} ms, "
                f"p99 {self.latency_ms_p99:.3f} ms, max {self.latency_ms_max:.3f} ms "
                f"({self.answered} answered, {self.unanswered} not; {self.over_deadline} over {self.deadline_ms:g} ms), "
                f"{self.missed_periods} missed periods")


class LoopTiming:
    """Collects state -> command latencies (s) and missed periods of a loop with period ``period_s``.

    ``deadline_s``: the latency a real-time loop must keep; the summary counts the periods over it.
    """

    def __init__(self, period_s: float, channels: set[int], history: int = 1_000_000, deadline_s: float = 0.002) -> None:
        if not period_s > 0:
            raise ValueError(f"period_s must be positive, got {period_s!r}")
        self.period_s = float(period_s)
        self.deadline_s = float(deadline_s)
        self.channels = frozenset(channels)
        self.latencies: deque[float] = deque(maxlen=history)
        self.periods = 0
        self.missed = 0
        self.unanswered = 0
        self._last_tick: float | None = None
        self._pending: OrderedDict[int, tuple[float, set[int]]] = OrderedDict()
        self._last_answer: dict[int, int] = {}  # channel -> period of its last answer

    def tick(self, wall_s: float) -> None:
        """A period started at ``wall_s``."""
        if self._last_tick is not None:
            gap = wall_s - self._last_tick
            if gap > 1.5 * self.period_s:
                self.missed += max(1, round(gap / self.period_s) - 1)
        self._last_tick = wall_s
        self.periods += 1

    def hold(self) -> None:
        """The loop is paused: the next tick starts afresh (the pause is no missed period)."""
        self._last_tick = None

    def sent(self, key: int, wall_s: float) -> None:
        """The state stamped ``key`` (ns) went out at ``wall_s``."""
        self._pending[key] = (wall_s, set())
        while len(self._pending) > PENDING_LIMIT:
            self._pending.popitem(last=False)
            self.unanswered += 1

    def answered(self, key: int, channel: int, wall_s: float) -> float | None:
        """A command for the state ``key`` on ``channel`` arrived; the period's latency (s) once all channels did."""
        entry = self._pending.get(key)
        if entry is None:
            return None
        sent_s, seen = entry
        seen.add(channel)
        self._last_answer[channel] = self.periods
        if not self.expected_channels() <= seen:
            return None
        del self._pending[key]
        for old in [k for k in self._pending if k < key]:  # older states will not be answered any more
            del self._pending[old]
            self.unanswered += 1
        latency = wall_s - sent_s
        self.latencies.append(latency)
        return latency

    def expected_channels(self) -> frozenset[int]:
        """The channels a period waits for: all of ``channels``, less those silent for :data:`SILENT_PERIODS`
        while another answers (a graph with one controller is timed on that controller alone)."""
        if self.periods < SILENT_PERIODS:
            return self.channels
        live = frozenset(c for c in self.channels if self.periods - self._last_answer.get(c, -SILENT_PERIODS) < SILENT_PERIODS)
        return live or self.channels

    def summary(self) -> TimingSummary:
        """Percentiles and counts since the start."""
        lat = np.fromiter(self.latencies, dtype=float) * 1e3
        pct = np.percentile(lat, [50, 99]) if lat.size else [np.nan, np.nan]
        return TimingSummary(self.periods, int(lat.size), self.unanswered, self.missed,
                             float(pct[0]), float(pct[1]), float(lat.max()) if lat.size else float("nan"),
                             int(np.sum(lat > self.deadline_s * 1e3)), self.deadline_s * 1e3)
