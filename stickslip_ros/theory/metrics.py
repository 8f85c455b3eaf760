"""
Measures of a motion record: stick phases, stick-slip cycles, jumps, periods.

Work on sampled arrays (times s, positions m, speeds m/s), measured or true.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def stick_phases(v, threshold: float, min_samples: int = 3) -> list[tuple[int, int]]:
    """Index ranges [i, j) where |v| stays below ``threshold`` (m/s) for at least min_samples."""
    low = np.abs(np.asarray(v)) < threshold
    edges = np.diff(np.concatenate(([0], low.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [(int(i), int(j)) for i, j in zip(starts, ends) if j - i >= min_samples]


@dataclass(frozen=True)
class StickSlipStats:
    cycles: int              # complete stick-slip cycles seen
    period: float            # mean cycle period, s (nan without two cycles)
    jump: float              # mean carriage travel per cycle, m
    jump_std: float          # spread of the travel per cycle, m
    peak_velocity: float     # highest carriage speed, m/s
    stick_phases: int        # number of stick phases
    stick_fraction: float    # share of the time spent sticking


def stick_slip_stats(
    t,
    x,
    v,
    drive_speed: float,
    stick_ratio: float = 0.1,
    slip_ratio: float = 1.0,
    min_samples: int = 3,
    slip_speed: float | None = None,
    stick_speed: float | None = None,
) -> StickSlipStats:
    """
    Cycle statistics of a record at drive speed ``drive_speed`` (m/s).

    A stick is a stretch with |v| < stick_ratio * drive_speed (at least min_samples long); a
    break-away is the first rise above slip_ratio * drive_speed after a stick (the hysteresis keeps
    speed-estimate noise from counting as cycles); ``slip_speed`` and ``stick_speed`` (m/s) set the
    two levels directly, for measured speeds whose noise exceeds a slow drive speed. A cycle runs
    from one break-away to the next; its jump is the carriage travel over it, so the mean is immune
    to transducer quantisation.
    """
    t, x, v = (np.asarray(a, dtype=float) for a in (t, x, v))
    vd = abs(drive_speed)
    phases = stick_phases(v, stick_ratio * vd if stick_speed is None else stick_speed, min_samples)
    slip = slip_ratio * vd if slip_speed is None else slip_speed
    breaks = []
    for _, end in phases:
        above = np.flatnonzero(v[end:] > slip)
        if above.size and (not breaks or end + above[0] > breaks[-1]):
            breaks.append(end + int(above[0]))
    breaks = np.array(breaks, dtype=int)
    stuck = sum(j - i for i, j in phases)
    if breaks.size >= 2:
        periods = np.diff(t[breaks])
        jumps = np.diff(x[breaks])
        period, jump, jstd = float(periods.mean()), float(jumps.mean()), float(jumps.std())
    else:
        period = jump = jstd = float('nan')
    return StickSlipStats(
        max(0, breaks.size - 1),
        period,
        jump,
        jstd,
        float(np.max(np.abs(v))) if v.size else 0.0,
        len(phases),
        stuck / max(1, len(t)),
    )
