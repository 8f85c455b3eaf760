"""
Motion profiles: desired position, velocity and acceleration of the carriage per sample.

- :class:`Trapezoid`: a step of the ``reference`` topic becomes a time-optimal
  trapezoidal profile under a velocity limit (m/s) and an acceleration limit
  (m/s^2): accelerate, cruise, decelerate to rest exactly at the target. A new
  target while moving is planned from the current desired position and velocity,
  so the profile stays continuous in position and velocity.
- :class:`PointTrajectory`: the timed points of a ``joint_trajectory``
  (:class:`Points`), interpolated as ros2_controllers' joint_trajectory_controller
  does: linear between positions, cubic (Hermite) where both ends give velocities,
  quintic where both give accelerations too; the first segment starts from the
  desired state of the moment, and the last point is held.

Both are evaluated in closed form, so the final desired position is the target
exactly (no accumulated rounding).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..params import check, check_below, param


@dataclass(frozen=True)
class TrajectoryLimits:
    """Limits of the generated motion; the names are the ROS parameters under ``trajectory.``."""

    max_velocity: float = param(
        0.05, 'm/s', 'largest desired speed of a move (a joint_trajectory faster is refused)',
        1e-7, 10.0
    )
    max_acceleration: float = param(
        0.5, 'm/s^2',
        'largest desired acceleration of a move (a joint_trajectory beyond it is refused)',
        1e-6, 1e3
    )
    position_min: float = param(
        -0.2, 'm', 'lowest reference or trajectory position accepted (the rig\'s soft travel '
        'limit)', -1e3, 1e3
    )
    position_max: float = param(
        0.2, 'm', 'highest reference or trajectory position accepted (the rig\'s soft travel '
        'limit)', -1e3, 1e3
    )
    same_target: float = param(
        2.5e-6,
        'm',
        'a reference within this of the target followed is the same target: re-sent (a '
        'streaming setpoint), it changes nothing (half a count)',
        0.0,
        1e-2,
    )
    max_points: int = param(
        1000, '', 'most points a joint_trajectory may have', 1, 100000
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

    def plan(self, target: float, start: Desired | None = None) -> None:
        """
        Plan a move to rest at ``target`` (m).

        From the desired state ``start``, by default the profile's own current one.
        """
        if start is not None:
            self.current = start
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


@dataclass(frozen=True)
class Points:
    """
    The timed points of one joint, as a ``trajectory_msgs/JointTrajectory`` carries them.

    ``time``: s from the moment the trajectory is received (the node adds a stamp's offset);
    ``position`` m; ``velocity`` m/s and ``acceleration`` m/s^2, each None when not given.
    """

    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray | None = None
    acceleration: np.ndarray | None = None

    def refuses(self, limits: TrajectoryLimits) -> str:
        """Why these points cannot be followed as they stand, or ''."""
        n = self.time.size
        if n == 0:
            return 'no points'
        if n > limits.max_points:
            return f'{n} points, more than trajectory.max_points = {limits.max_points}'
        fields = {'time_from_start': self.time, 'positions': self.position,
                  'velocities': self.velocity, 'accelerations': self.acceleration}
        for name, values in fields.items():
            if values is None:
                continue
            if values.size != n:
                return f'{values.size} {name} for {n} points'
            bad = np.flatnonzero(~np.isfinite(values))
            if bad.size:
                return f'non-finite {name} at point {bad[0]} ({values[bad[0]]})'
        if self.acceleration is not None and self.velocity is None:
            return 'accelerations without velocities'
        if n > 1 and np.any(np.diff(self.time) <= 0.0):
            i = int(np.flatnonzero(np.diff(self.time) <= 0.0)[0])
            return (f'time_from_start not increasing: point {i + 1} at {self.time[i + 1]:.6g} s '
                    f'after point {i} at {self.time[i]:.6g} s')
        if self.time[-1] <= 0.0:
            return f'the trajectory ended {-self.time[-1]:.6g} s ago'
        for name, values in (('velocity', self.velocity), ('acceleration', self.acceleration)):
            if values is not None and values[-1] != 0.0:
                return f'the last point has {name} {values[-1]:g}: it must be at rest, it is held'
        return ''


def _segment(T: float, a: tuple, b: tuple, degree: int) -> np.ndarray:
    """
    Polynomial coefficients (c0 .. c5, rising powers of the time in the segment, s).

    From state ``a`` to ``b`` (position m, velocity m/s, acceleration m/s^2) in ``T`` s, of
    ``degree`` 1 (linear), 3 (cubic Hermite) or 5 (quintic).
    """
    (p0, v0, a0), (p1, v1, a1) = a, b
    d = p1 - p0
    if degree == 1:
        return np.array([p0, d / T, 0.0, 0.0, 0.0, 0.0])
    if degree == 3:
        return np.array([p0, v0, (3.0 * d - (2.0 * v0 + v1) * T) / T**2,
                         (-2.0 * d + (v0 + v1) * T) / T**3, 0.0, 0.0])
    return np.array([
        p0, v0, 0.5 * a0,
        (20.0 * d - (8.0 * v1 + 12.0 * v0) * T - (3.0 * a0 - a1) * T**2) / (2.0 * T**3),
        (-30.0 * d + (14.0 * v1 + 16.0 * v0) * T + (3.0 * a0 - 2.0 * a1) * T**2) / (2.0 * T**4),
        (12.0 * d - 6.0 * (v1 + v0) * T + (a1 - a0) * T**2) / (2.0 * T**5),
    ])


class PointTrajectory:
    """
    Timed points followed from a desired state, stepped one sample period ``dt`` (s) at a time.

    Points due at or before the start (a trajectory stamped in the past) are skipped, as
    joint_trajectory_controller skips the elapsed part; the first segment runs from ``start``
    to the first point still ahead. Each segment's degree is what both its ends give: the start
    state has position, velocity and acceleration.
    """

    def __init__(self, points: Points, start: Desired, dt: float):
        self.dt, self.t = dt, 0.0
        ahead = points.time > 0.0
        time = points.time[ahead]
        p = points.position[ahead]
        v = points.velocity[ahead] if points.velocity is not None else None
        a = points.acceleration[ahead] if points.acceleration is not None else None
        degree = 5 if a is not None else 3 if v is not None else 1
        states = [(start.position, start.velocity, start.acceleration)] + [
            (p[i], v[i] if v is not None else 0.0, a[i] if a is not None else 0.0)
            for i in range(time.size)]
        self.knots = np.concatenate(([0.0], time))   # s, segment i from knots[i] to knots[i+1]
        self.coefficients = np.array([
            _segment(self.knots[i + 1] - self.knots[i], states[i], states[i + 1], degree)
            for i in range(time.size)])
        self.target = float(p[-1])
        self.end = float(time[-1])
        self.segment = 0
        self.current = start

    def refuses(self, limits: TrajectoryLimits) -> str:
        """
        Why the path between the points leaves the limits, or ''.

        The travel ``position_min`` .. ``position_max`` and the speed and acceleration limits of
        the reference's profiles, on the whole interpolated path (at every extremum of each
        segment's polynomial, not only at the points).
        """
        P = np.polynomial.polynomial
        for i, c in enumerate(self.coefficients):
            T = self.knots[i + 1] - self.knots[i]
            dc = P.polyder(c)
            ddc = P.polyder(dc)
            ts = [0.0, T]
            for poly in (dc, ddc, P.polyder(ddc)):   # where p, v and a have their extremes
                poly = np.trim_zeros(poly, 'b')
                if poly.size > 1:
                    ts += [r.real for r in P.polyroots(poly) if abs(r.imag) < 1e-9 * max(T, 1.0)
                           and 0.0 < r.real < T]
            ts = np.array(ts)
            p, v, a = P.polyval(ts, c), P.polyval(ts, dc), P.polyval(ts, ddc)
            where = f'between point {i - 1} and point {i}' if i else 'to point 0'
            if p.min() < limits.position_min or p.max() > limits.position_max:
                x = p.min() if p.min() < limits.position_min else p.max()
                return (f'the path {where} reaches {x:.6g} m, outside the travel '
                        f'[{limits.position_min:g}, {limits.position_max:g}] m '
                        f'(trajectory.position_min/max)')
            if np.abs(v).max() > limits.max_velocity * (1.0 + 1e-9):
                return (f'the path {where} reaches {np.abs(v).max():.6g} m/s, above '
                        f'trajectory.max_velocity = {limits.max_velocity:g} m/s')
            if np.abs(a).max() > limits.max_acceleration * (1.0 + 1e-9):
                return (f'the path {where} reaches {np.abs(a).max():.6g} m/s^2, above '
                        f'trajectory.max_acceleration = {limits.max_acceleration:g} m/s^2')
        return ''

    def step(self) -> Desired:
        """Advance one period and return the desired state there."""
        self.t += self.dt
        if self.t >= self.end:
            self.current = Desired(self.target)
            return self.current
        while self.t >= self.knots[self.segment + 1]:
            self.segment += 1
        c = self.coefficients[self.segment]
        tau = self.t - self.knots[self.segment]
        p = c[0] + tau * (c[1] + tau * (c[2] + tau * (c[3] + tau * (c[4] + tau * c[5]))))
        v = c[1] + tau * (2 * c[2] + tau * (3 * c[3] + tau * (4 * c[4] + tau * 5 * c[5])))
        a = 2 * c[2] + tau * (6 * c[3] + tau * (12 * c[4] + tau * 20 * c[5]))
        self.current = Desired(float(p), float(v), float(a))
        return self.current
