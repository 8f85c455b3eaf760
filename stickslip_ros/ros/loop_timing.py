"""
Timing of a real-time sample loop as the rig sees it.

Command latency, period jitter, late commands.

The rig calls :meth:`LoopTiming.tick` at each sample (before it applies the
latest command), :meth:`published` when the sample is out and
:meth:`command` when an ``effort_command`` arrives. The latency is sample
publication to the first command after it (the sensor-to-command round trip
through the controller); a sample whose answer had not arrived by the next
tick is a late command (the plant got the previous force once more); late
commands count while a controller answers (a command within the last
``ANSWERING`` periods). A tick more than 1.5 periods after the previous one
missed the cycles in between. :meth:`LoopTiming.health` judges the last
``HEALTH_WINDOW``: a WARN when more than ``WARN_SHARE`` of its samples were
late or any cycle was missed, an ERROR when late and missed samples are more
than ``ERROR_SHARE`` of it (the machine cannot keep the rate). Late answers
count there only from a per-sample controller (more than ``PER_SAMPLE``
commands per sample in the window): a node that commands at its own, lower
rate answers no sample.

Every figure is kept in O(1) per sample: percentiles come from a fixed
histogram of log-spaced bins (:class:`LogHistogram`), so reporting costs
the same after an hour as after a second.
"""

from __future__ import annotations

import math
import time
from collections import deque

import numpy as np

from ..model.safety import ERROR, WARN

HEALTH_WINDOW = 1.0   # s over which the loop's health is judged
# share of that window's samples answered late that makes a WARN (as does any missed cycle)
WARN_SHARE = 0.001
ERROR_SHARE = 0.05    # share of that window's samples late or missed that makes an ERROR
ANSWERING = 10  # periods after the last command during which an unanswered sample counts as late
# commands per sample in the window above which the commander is a per-sample controller
PER_SAMPLE = 0.5


class LogHistogram:
    """
    Counts of durations (s) in log-spaced bins from ``low`` to ``high``.

    Percentiles to one bin's width.

    ``per_decade`` bins per factor of ten: 50 gives percentiles within 5 %.
    Durations below ``low`` count in the first bin, above ``high`` in the last.
    """

    def __init__(self, low: float = 1e-6, high: float = 10.0, per_decade: int = 50):
        self.low, self.per_decade = low, per_decade
        self.counts = np.zeros(
            int(math.ceil(math.log10(high / low) * per_decade)) + 1, dtype=np.int64
        )
        self.n = 0

    def add(self, seconds: float) -> None:
        k = int(math.log10(seconds / self.low) * self.per_decade) if seconds > self.low else 0
        self.counts[min(k, self.counts.size - 1)] += 1
        self.n += 1

    def percentile(self, q: float) -> float:
        """
        Return the duration (s) below which ``q`` percent of the counts lie.

        The upper edge of its bin.
        """
        k = int(np.searchsorted(np.cumsum(self.counts), q / 100.0 * self.n))
        return self.low * 10 ** ((k + 1) / self.per_decade)


class LoopTiming:
    """Percentiles and maxima over the run; times from ``time.perf_counter``."""

    def __init__(self, period: float):
        self.period = period
        self.latency = LogHistogram()      # s, sample out to the command that answers it
        self.deviation = LogHistogram()    # s, |tick interval - period|
        self.last_tick: float | None = None
        self.sent: float | None = None
        self.late = 0
        self.missed = 0       # ticks that came more than 1.5 periods after the previous one
        self.worst_latency = 0.0    # s
        self.worst_interval = 0.0   # s
        self.last_command = -math.inf
        # (time s, late, missed) in the health window
        self.events: deque[tuple[float, int, int]] = deque()
        self.window_late = self.window_missed = 0               # their sums
        self.commands: deque[float] = deque()                   # times of the window's commands, s

    def tick(self, now: float | None = None) -> None:
        """Count a sample due now (``time.perf_counter()`` s unless given)."""
        now = time.perf_counter() if now is None else now
        missed = late = 0
        if self.last_tick is not None:
            interval = now - self.last_tick
            self.deviation.add(abs(interval - self.period))
            self.worst_interval = max(self.worst_interval, interval)
            if interval > 1.5 * self.period:
                missed = max(1, int(round(interval / self.period)) - 1)
        self.last_tick = now
        # answered before, but not the previous sample
        if (
            self.sent is not None
            and self.latency.n
            and now - self.last_command < ANSWERING * self.period
        ):
            late = 1
        if missed or late:
            self.missed += missed
            self.late += late
            self.events.append((now, late, missed))
            self.window_late += late
            self.window_missed += missed

    def published(self, now: float | None = None) -> None:
        """Note that the sample is out (now, s)."""
        self.sent = time.perf_counter() if now is None else now

    def command(self, now: float | None = None) -> None:
        """Note that an effort_command arrived (now, s)."""
        self.last_command = time.perf_counter() if now is None else now
        self.commands.append(self.last_command)
        if self.sent is not None:
            lat = self.last_command - self.sent
            self.latency.add(lat)
            self.worst_latency = max(self.worst_latency, lat)
            self.sent = None

    def health(self, now: float | None = None) -> tuple[int, str] | None:
        """
        (WARN or ERROR, why) by the late and missed samples of the last HEALTH_WINDOW.

        None when healthy.
        """
        now = time.perf_counter() if now is None else now
        while self.events and self.events[0][0] < now - HEALTH_WINDOW:
            _, late, missed = self.events.popleft()
            self.window_late -= late
            self.window_missed -= missed
        while self.commands and self.commands[0] < now - HEALTH_WINDOW:
            self.commands.popleft()
        expected = HEALTH_WINDOW / self.period
        per_sample = len(self.commands) > PER_SAMPLE * expected
        late, missed = self.window_late if per_sample else 0, self.window_missed
        if late + missed > ERROR_SHARE * expected:
            level, why = ERROR, 'the machine cannot keep the rate'
        elif late > WARN_SHARE * expected or missed:
            level, why = WARN, 'the machine is too busy for the rate'
        else:
            return None
        return level, (
            f'in the last {HEALTH_WINDOW:g} s, {late} of {expected:.0f} samples answered late and '
            f'{missed} cycles missed: {why}'
        )

    def summary(self) -> dict[str, str]:
        """Diagnostic values: latency p50/p99/max and period jitter in us, late commands."""
        out = {'late_commands': str(self.late), 'missed_cycles': str(self.missed)}
        if self.latency.n:
            out.update(latency_p50_us=f'{self.latency.percentile(50) * 1e6:.0f}',
                       latency_p99_us=f'{self.latency.percentile(99) * 1e6:.0f}',
                       latency_max_us=f'{self.worst_latency * 1e6:.0f}')
        if self.deviation.n:
            out.update(period_jitter_p99_us=f'{self.deviation.percentile(99) * 1e6:.0f}',
                       period_jitter_max_us=f'{(self.worst_interval - self.period) * 1e6:.0f}')
        return out
