"""
A live stick-slip monitor.

The cycles of :func:`~.metrics.stick_slip_stats` found sample by sample, and the theory's
prediction for the same operating point beside them.

:class:`StickSlipMonitor` takes one sample at a time (time s, position m,
speed m/s) with O(1) work and no allocation: a stick is a run of at least
``min_samples`` samples slower than ``stick_speed``, a break-away the first
sample faster than ``slip_speed`` after a stick, a cycle the motion from one
break-away to the next (its jump is the carriage travel over it, its period
the time). It keeps the last ``window`` cycles (jump, period, peak slip speed,
share of the cycle spent stuck) and the totals of the whole run, which equal
:func:`~.metrics.stick_slip_stats` over the same record.

:func:`prediction` is the theory at the rig's parameters and drive speed v:
A, A_c(alpha) exact and as published, the margin A_c / A (= v / v_c: below 1
the rig stick-slips), and the exact jump and period. :func:`status` sets the
two side by side as a diagnostics level: ERROR while the rig stick-slips,
WARN while it slides within ``NEAR`` of the boundary or beyond it (where the
undamped theory predicts stick-slip: active damping holds it), OK sliding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import equations as theory

NEAR = 0.10  # a margin A_c / A below 1 + NEAR is a WARN: within 10 % of the stability boundary
SLIP_SCALE = 0.3     # slip level as a share of the theory's slip speed dF / sqrt(k m)
OK, WARN, ERROR = 0, 1, 2   # diagnostic levels (as diagnostic_msgs/DiagnosticStatus)


def levels(delta_f: float, stiffness: float, mass: float, velocity: float) -> tuple[float, float]:
    """
    (stick, slip) speed levels in m/s for drive speed ``velocity``.

    A slip is faster than the drive and than 0.3 of dF / sqrt(k m) (the scale of the slip speed), a
    stick slower than a tenth of that (and than half the drive speed), so that a speed estimate's
    noise at a slow drive counts no cycles.
    """
    slip = max(abs(velocity), SLIP_SCALE * delta_f / math.sqrt(stiffness * mass))
    return min(0.1 * slip, 0.5 * abs(velocity)) if velocity else 0.1 * slip, slip


class StickSlipMonitor:
    """
    Stick-slip cycles found sample by sample.

    The last ``window`` of them, and totals over the run.
    """

    def __init__(
        self, stick_speed: float, slip_speed: float, min_samples: int = 3, window: int = 4
    ):
        self.window = window
        self.min_samples = min_samples
        self.jumps = np.zeros(window)      # m, the last cycles' carriage travel
        self.periods = np.zeros(window)    # s
        self.peaks = np.zeros(window)      # m/s, highest speed in each cycle
        self.stuck = np.zeros(window)      # share of each cycle spent in stick phases
        self.set_levels(stick_speed, slip_speed)
        self.reset()

    def set_levels(self, stick_speed: float, slip_speed: float) -> None:
        """Speed levels in m/s (e.g. from :func:`levels` when the drive speed changes)."""
        self.stick_speed, self.slip_speed = stick_speed, slip_speed

    def reset(self) -> None:
        self.cycles = 0                 # complete cycles since the reset
        self.samples = 0
        self.run = 0                    # samples in the current slow run
        self.stuck_samples = 0  # samples in stick phases (runs of min_samples or more), whole run
        self.armed = False              # a stick phase since the last break-away
        self.t_break = self.x_break = math.nan   # the last break-away, s and m
        self.first_break = self.first_x = math.nan
        self.peak = 0.0                 # m/s, highest speed since the last break-away
        self.cycle_stuck = 0            # stuck samples since the last break-away
        self.cycle_samples = 0
        self.peak_speed = 0.0           # m/s, highest speed of the run

    def update(self, t: float, x: float, v: float) -> bool:
        """One sample (s, m, m/s); True when it completes a cycle."""
        self.samples += 1
        self.cycle_samples += 1
        speed = abs(v)
        if speed > self.peak:
            self.peak = speed
        if speed > self.peak_speed:
            self.peak_speed = speed
        if speed < self.stick_speed:
            self.run += 1
            if self.run == self.min_samples:       # a stick phase: its first samples count now
                self.armed = True
                self.stuck_samples += self.min_samples
                self.cycle_stuck += self.min_samples
            elif self.run > self.min_samples:
                self.stuck_samples += 1
                self.cycle_stuck += 1
            return False
        self.run = 0
        if not (self.armed and v > self.slip_speed):
            return False
        self.armed = False                          # a break-away
        done = not math.isnan(self.t_break)
        if done:
            k = self.cycles % self.window
            self.jumps[k] = x - self.x_break
            self.periods[k] = t - self.t_break
            self.peaks[k] = self.peak
            self.stuck[k] = self.cycle_stuck / self.cycle_samples
            self.cycles += 1
        else:
            self.first_break, self.first_x = t, x
        self.t_break, self.x_break = t, x
        self.peak = speed
        self.cycle_stuck = self.cycle_samples = 0
        return done

    def _recent(self, values: np.ndarray) -> float:
        n = min(self.cycles, self.window)
        return float(values[:n].mean()) if n else math.nan

    @property
    def jump(self) -> float:
        """Mean jump of the last cycles, m (nan before the first)."""
        return self._recent(self.jumps)

    @property
    def period(self) -> float:
        """Mean period of the last cycles, s."""
        return self._recent(self.periods)

    @property
    def slip_peak(self) -> float:
        """Mean highest speed of the last cycles, m/s."""
        return self._recent(self.peaks)

    @property
    def stuck_fraction(self) -> float:
        """Share of the last cycles' time spent stuck."""
        return self._recent(self.stuck)

    @property
    def total_jump(self) -> float:
        """Mean jump over every cycle of the run, m (as :func:`~.metrics.stick_slip_stats`)."""
        return (self.x_break - self.first_x) / self.cycles if self.cycles else math.nan

    @property
    def total_period(self) -> float:
        """Mean period over every cycle of the run, s."""
        return (self.t_break - self.first_break) / self.cycles if self.cycles else math.nan

    def stick_slipping(self, t: float) -> bool:
        """
        Whether the rig stick-slips at time t (s).

        A cycle has completed, and the last break-away is no more than two mean periods old.
        """
        return self.cycles > 0 and t - self.t_break <= 2.0 * self.period


@dataclass(frozen=True)
class Prediction:
    """The theory at one operating point (the paper's eqs. 2-7; velocity-source drive)."""

    velocity: float        # drive speed v, m/s
    a: float               # A = dF / (v sqrt(k m))
    a_critical: float      # A_c(alpha), exact
    a_published: float     # A_c(alpha) as published
    margin: float          # A_c / A (= v / v_c): below 1 the rig stick-slips
    jump: float            # exact jump, m (nan while sliding)
    period: float          # exact period, s (nan while sliding)


def prediction(
    delta_f: float, stiffness: float, mass: float, alpha: float, velocity: float
) -> Prediction:
    """
    Return the theory for the rig's dF (N), k (N/m), m (kg) and alpha.

    At drive speed ``velocity`` (m/s).
    """
    v = abs(velocity)
    a = theory.a_number(delta_f, v, stiffness, mass) if v > 0 else math.inf
    a_c = theory.critical_a(alpha, exact=True)
    jump = period = math.nan
    if a > a_c and v > 0:
        jump = theory.jump(delta_f, stiffness, mass, alpha, v)
        period = jump / v
    # sliding at every speed (even at rest), or no stiction drop to stick-slip with
    margin = math.inf if math.isinf(a_c) or a == 0.0 else a_c / a
    return Prediction(v, a, a_c, theory.critical_a_published(alpha), margin, jump, period)


def level(monitor: StickSlipMonitor, predicted: Prediction, t: float) -> int:
    """
    ERROR stick-slipping, WARN sliding within NEAR of the boundary, OK sliding.

    WARN also beyond the boundary.
    """
    if monitor.stick_slipping(t):
        return ERROR
    return WARN if predicted.margin < 1.0 + NEAR else OK


def status(
    monitor: StickSlipMonitor, predicted: Prediction, t: float
) -> tuple[int, str, dict[str, str]]:
    """
    (level, message, key-values) for ``diagnostics``.

    The :func:`level`, and the measured cycles beside the predicted ones.
    """
    p = predicted
    values = {
        'jump_m': f'{monitor.jump:.6g}',
        'period_s': f'{monitor.period:.6g}',
        'slip_peak_m_s': f'{monitor.slip_peak:.6g}',
        'stuck_fraction': f'{monitor.stuck_fraction:.3f}',
        'cycles': str(monitor.cycles),
        'drive_speed_m_s': f'{p.velocity:.6g}',
        'A': f'{p.a:.4g}',
        'A_c': f'{p.a_critical:.4g}',
        'A_c_published': f'{p.a_published:.4g}',
        'margin': f'{p.margin:.4g}',
        'predicted_jump_m': f'{p.jump:.6g}',
        'predicted_period_s': f'{p.period:.6g}',
    }
    lv = level(monitor, predicted, t)
    if lv == ERROR:
        return (
            ERROR,
            (
                f'stick-slip: jump {monitor.jump * 1e3:.3f} mm every {monitor.period * 1e3:.0f} '
                'ms '
                f'(theory {p.jump * 1e3:.3f} mm, {p.period * 1e3:.0f} ms; A_c/A {p.margin:.2f})'
            ),
            values,
        )
    if p.margin < 1.0:
        return (
            WARN,
            f'sliding where the undamped theory predicts stick-slip (A_c/A {p.margin:.2f})',
            values,
        )
    if lv == WARN:
        return (
            WARN,
            f'sliding within {NEAR:.0%} of the stick-slip boundary (A_c/A {p.margin:.2f})',
            values,
        )
    return OK, f'sliding (A_c/A {p.margin:.2f})', values
