"""Timing of a real-time sample loop as the rig sees it: command latency, period jitter, late commands.

The rig calls :meth:`LoopTiming.tick` at each sample (before it applies the
latest command), :meth:`published` when the sample is out and
:meth:`command` when an ``effort_command`` arrives. The latency is sample
publication to the first command after it (the sensor-to-command round trip
through the controller); a sample whose answer had not arrived by the next
tick is a late command (the plant got the previous force once more); late
commands count once a controller has answered at all. A tick more than 1.5
periods after the previous one is a missed cycle: the simulated plant then
runs slower than the wall clock (it advances one period per tick).
"""
from __future__ import annotations

import time
from collections import deque

import numpy as np


class LoopTiming:
    """Percentiles over the last ``window`` samples, maxima over the run; times from ``time.perf_counter``."""

    def __init__(self, period: float, window: int = 30_000):
        self.period = period
        self.latency: deque[float] = deque(maxlen=window)    # s
        self.intervals: deque[float] = deque(maxlen=window)  # s between ticks
        self.last_tick: float | None = None
        self.sent: float | None = None
        self.late = 0
        self.missed = 0       # ticks that came more than 1.5 periods after the previous one
        self.worst_latency = 0.0    # s, over the whole run
        self.worst_interval = 0.0   # s, over the whole run

    def tick(self) -> None:
        now = time.perf_counter()
        if self.last_tick is not None:
            self.intervals.append(now - self.last_tick)
            self.worst_interval = max(self.worst_interval, now - self.last_tick)
            if now - self.last_tick > 1.5 * self.period:
                self.missed += 1
        self.last_tick = now
        if self.sent is not None and self.latency:   # answered before, but not the previous sample
            self.late += 1

    def published(self) -> None:
        self.sent = time.perf_counter()

    def command(self) -> None:
        if self.sent is not None:
            lat = time.perf_counter() - self.sent
            self.latency.append(lat)
            self.worst_latency = max(self.worst_latency, lat)
            self.sent = None

    def summary(self) -> dict[str, str]:
        """Diagnostic values: latency p50/p99/max and period jitter in us, late commands."""
        out = {'late_commands': str(self.late), 'missed_cycles': str(self.missed)}
        if self.latency:
            lat = np.array(self.latency) * 1e6
            out.update(latency_p50_us=f'{np.percentile(lat, 50):.0f}', latency_p99_us=f'{np.percentile(lat, 99):.0f}',
                       latency_max_us=f'{self.worst_latency * 1e6:.0f}')
        if self.intervals:
            dev = np.abs(np.array(self.intervals) - self.period) * 1e6
            out.update(period_jitter_p99_us=f'{np.percentile(dev, 99):.0f}',
                       period_jitter_max_us=f'{(self.worst_interval - self.period) * 1e6:.0f}')
        return out
