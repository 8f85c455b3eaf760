"""
Discrete PID position control with the habits of a good servo PID.

The derivative acts on the measured speed (low-pass filtered), never on a
differentiated setpoint: the rate error is desired speed of the generated
trajectory minus filtered measured speed, so a step in ``reference`` gives no
kick. Anti-windup by conditional integration: the integral stops growing
while the output is saturated in the direction the error pushes.

Against stiction, three habits that stop integral hunting (each can be
turned off, which gives the plain PID of a ros2_control ``pid_controller``):
a deadband keeps errors within it out of the integral; once the trajectory
stands still, the stored integral force decays inside the deadband
(``deadband_release``), since in position that force only makes the carriage
creep, and the integral is zeroed when the error changes sign (a Clegg
reset), so the force wound up while stuck does not carry the carriage on past
the target after break-away.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..model.measurement import Measurement
from ..model.ops import backend_for
from ..params import param
from .trajectory import Desired


@dataclass(frozen=True)
class PIDGains:
    """PID gains; the names are the ROS parameters under ``gains.``."""

    kp: float = param(1.5e5, 'N/m', 'proportional gain', 0.0, 1e9)
    ki: float = param(1.5e6, 'N/(m s)', 'integral gain', 0.0, 1e12)
    kd: float = param(1500.0, 'N s/m', 'derivative gain, on the measured speed', 0.0, 1e7)
    derivative_cutoff: float = param(
        150.0, 'Hz', 'cutoff of the first-order filter on the measured speed', 0.1, 1e5
    )
    deadband: float = param(
        2.5e-6,
        'm',
        'position errors up to this are not integrated (half a count: only a '
        'zero reading of the 5 um transducer is in position); 0 turns it off',
        0.0,
        1e-2,
    )
    reset_on_crossing: bool = param(
        True,
        '',
        'zero the integral when the error changes sign (Clegg reset): '
        'the force stored while stuck does not push the carriage on past the target',
    )
    deadband_release: float = param(
        0.1,
        's',
        'time constant at which the integral decays inside the deadband '
        '(its stored force only makes the carriage creep); 0 keeps it',
        0.0,
        100.0,
    )


def in_band(error, deadband: float):
    """
    Error with values inside the deadband (m) set to zero.

    A quantised reading lands on whole counts only up to float rounding, so the
    band is widened by one part in a million.
    """
    xp = backend_for(error)
    return xp.where(xp.abs(error) <= deadband * (1.0 + 1e-6), 0.0 * error, error)


def low_pass_coefficient(cutoff_hz: float, dt: float) -> float:
    """Share of the new sample in a first-order discrete low-pass (exact pole exp(-2 pi fc dt))."""
    return 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt)


class StictionIntegral:
    """
    Integral action (a force, N) with the anti-hunting habits of :class:`PIDGains`.

    ``ki`` in N/(m s); ``update()`` after the output is known, for the
    conditional anti-windup. Shared by the PID and the sliding-mode law.
    """

    def __init__(self, gains: PIDGains, ki: float, dt: float):
        self.dt = dt
        self.configure(gains, ki)
        self.reset()

    def configure(self, gains: PIDGains, ki: float) -> None:
        self.gains, self.ki = gains, ki
        self.release = (
            math.exp(-self.dt / gains.deadband_release) if gains.deadband_release > 0 else 1.0
        )

    def reset(self) -> None:
        self.value = 0.0   # N
        self.side = 0.0    # sign of the last non-zero error

    def update(self, error, raw, output, at_rest: bool = True) -> None:
        """
        Integrate the position error (m) given the unclamped and clamped force (N).

        Release and reset act only ``at_rest`` (the trajectory standing still):
        while tracking, the integral carries the friction the move needs.
        """
        g, xp = self.gains, backend_for(error)
        e = in_band(error, g.deadband)
        grow = self.ki * self.dt * e
        # conditional integration: no growth while saturated in the direction of the error
        value = self.value + xp.where((output == raw) | (grow * raw < 0), grow, 0.0 * grow)
        if not at_rest:
            self.value = value
            return
        if g.deadband_release > 0:   # in position: let go of the stored force, friction holds
            value = xp.where(e == 0.0, value * self.release, value)
        if g.reset_on_crossing:
            sign = xp.sign(error)
            value = xp.where(sign * self.side < 0, 0.0 * value, value)
            self.side = xp.where(sign != 0, sign, self.side)
        self.value = value


class PID:
    """PID on the carriage position error; ``step()`` returns the force in N."""

    def __init__(self, gains: PIDGains, dt: float, effort_limit: float):
        self.dt = dt
        self.integral = StictionIntegral(gains, gains.ki, dt)
        self.configure(gains, effort_limit)
        self.reset()

    def configure(self, gains: PIDGains, effort_limit: float) -> None:
        """Take new gains between samples; the integral (a force, N) carries over."""
        self.gains, self.limit = gains, effort_limit
        self.beta = low_pass_coefficient(gains.derivative_cutoff, self.dt)
        self.integral.configure(gains, gains.ki)

    def reset(self) -> None:
        self.integral.reset()
        self.rate = None         # filtered measured speed, m/s

    def step(self, des: Desired, meas: Measurement, feedforward=0.0):
        """Force (N) for this sample; ``feedforward`` (N) is added inside the saturation."""
        g = self.gains
        e = des.position - meas.position
        if self.rate is None:
            self.rate = meas.velocity
        self.rate = self.rate + self.beta * (meas.velocity - self.rate)
        raw = g.kp * e + self.integral.value + g.kd * (des.velocity - self.rate) + feedforward
        u = backend_for(raw).clip(raw, -self.limit, self.limit)
        self.integral.update(e, raw, u, des.velocity == 0.0)
        return u
