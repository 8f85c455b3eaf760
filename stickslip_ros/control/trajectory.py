"""
Reference steps as motion profiles: desired position, velocity and acceleration per sample.

A step of the ``reference`` topic becomes a time-optimal trapezoidal profile
under a velocity limit (m/s) and an acceleration limit (m/s^2): accelerate,
cruise, decelerate to rest exactly at the target. A new target while moving is
planned from the current desired position and velocity, so the profile stays
continuous in position and velocity. The profile is evaluated in closed form,
so the final desired position is the target exactly (no accumulated rounding).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..params import check, check_below, param


@dataclass(frozen=True)
class TrajectoryLimits:
    """Limits of the generated motion; the names are the ROS parameters under ``trajectory.``."""

    max_velocity: float = param(0.05, 'm/s', 'largest desired speed of a move', 1e-7, 10.0)
    max_acceleration: float = param(
        0.5, 'm/s^2', 'largest desired acceleration of a move', 1e-6, 1e3
    )
    position_min: float = param(
        -0.2, 'm', 'lowest reference accepted (the rig\'s soft travel limit)', -1e3, 1e3
    )
    position_max: float = param(
        0.2, 'm', 'highest reference accepted (the rig\'s soft travel limit)', -1e3, 1e3
    )

    def validate(self) -> 'TrajectoryLimits':
        check(self, 'trajectory.')
        check_below(self, 'trajectory.', 'position_min', 'position_max')
        return self

    def refuses(self, target: float) -> str:
        """Why the reference ``target`` (m) is refused, or '' when it may be followed."""
        if not math.isfinite(target):
            return f'non-finite reference {target}'
        if not self.position_min <= target <= self.position_max:
            return (
                f'reference {target:.6g} m outside the travel [{self.position_min:g}, '
                f'{self.position_max:g}] m '
                f'(trajectory.position_min/max)'
            )
        return ''


@dataclass(frozen=True)
class Desired:
    """Where the carriage should be at one sample (SI)."""

    position: float = 0.0       # m
    velocity: float = 0.0       # m/s
    acceleration: float = 0.0   # m/s^2


class Trapezoid:
    """Trapezoidal move generator, stepped one sample period ``dt`` (s) at a time."""

    def __init__(self, limits: TrajectoryLimits, dt: float, position: float = 0.0):
        self.limits = limits
        self.dt = dt
        self.reset(position)

    def reset(self, position: float) -> None:
        """Stand still at ``position`` (m)."""
        self.target = float(position)
        self.t = 0.0
        # segments: (start time s, start position m, start velocity m/s, acceleration m/s^2)
        self.segments = [(0.0, self.target, 0.0, 0.0)]
        self.end = 0.0
        self.current = Desired(self.target)

    def set_limits(self, limits: TrajectoryLimits) -> None:
        """Take new limits; a move in progress is replanned from where the profile is now."""
        self.limits = limits
        if self.t < self.end:
            self.plan(self.target)

    def plan(self, target: float) -> None:
        """Plan a move from the current desired state to rest at ``target`` (m)."""
        p0, v0 = self.current.position, self.current.velocity
        a, vmax = self.limits.max_acceleration, self.limits.max_velocity
        self.target, self.t = float(target), 0.0
        d = self.target - p0
        stop = v0 * abs(v0) / (2.0 * a)          # travel if braking now
        sigma = math.copysign(1.0, d - stop) if d != stop else math.copysign(1.0, v0 or 1.0)
        dist, u = sigma * d, sigma * v0           # in the move direction
        vp = min(math.sqrt(max(a * dist + 0.5 * u * u, 0.0)), vmax)
        t1 = abs(vp - u) / a                      # reach the peak (or cruise) speed
        s1 = 0.5 * (vp + u) * t1
        t3 = vp / a                               # brake to rest
        s3 = 0.5 * vp * t3
        t2 = max(0.0, (dist - s1 - s3) / vp) if vp > 0 else 0.0
        acc1 = sigma * a * (1.0 if vp >= u else -1.0)
        segs = [(0.0, p0, v0, acc1)]
        p, v = p0 + sigma * s1, sigma * vp
        segs.append((t1, p, v, 0.0))
        p += v * t2
        segs.append((t1 + t2, p, v, -sigma * a))
        self.end = t1 + t2 + t3
        segs.append((self.end, self.target, 0.0, 0.0))
        self.segments = segs

    def step(self) -> Desired:
        """Advance one period and return the desired state there."""
        self.t += self.dt
        if self.t >= self.end:
            self.current = Desired(self.target)
            return self.current
        for t0, p, v, acc in reversed(self.segments):
            if self.t >= t0:
                tau = self.t - t0
                self.current = Desired(p + v * tau + 0.5 * acc * tau * tau, v + acc * tau, acc)
                break
        return self.current
