"""
The actuator guard: what stands between a command and the plant, on any backend.

Non-finite commands never pass, forces saturate at the limit, a stale command
times out to zero force, the travel limits refuse force that pushes further
out, and an emergency stop latches zero force and a stopped drive until reset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..params import check, check_below, param
from .ops import ARRAY, backend_for

OK, WARN, ERROR = 0, 1, 2


@dataclass(frozen=True)
class LimitParams:
    """Safety limits; the names are the ROS parameters under ``limits.``."""

    max_effort: float = param(
        50.0, 'N', 'largest actuator force magnitude passed to the plant', 0.0, 1e5
    )
    position_min: float = param(
        -0.2, 'm', 'low travel limit: no force further out below it', -100.0, 100.0
    )
    position_max: float = param(
        0.2, 'm', 'high travel limit: no force further out above it', -100.0, 100.0
    )
    max_drive_velocity: float = param(
        0.2, 'm/s', 'largest drive speed of the velocity source', 0.0, 100.0
    )

    def validate(self) -> 'LimitParams':
        check(self, 'limits.')
        check_below(self, 'limits.', 'position_min', 'position_max')
        return self


class ActuatorGuard:
    """
    Conditions each command; ``conditions`` says what it is doing and how serious it is.

    Commands and positions are floats for one rig or numpy arrays for a batch
    of simulated machines (one element each); the rules are the same.
    """

    def __init__(self, limits: LimitParams, command_timeout: float):
        self.configure(limits, command_timeout)
        self.reset()

    def configure(self, limits: LimitParams, command_timeout: float) -> None:
        self.limits = limits
        self.timeout = command_timeout

    def reset(self) -> None:
        """Clear the e-stop latch and all faults; forget the last command."""
        self.estop = False
        # (command N, time s), replaced in one assignment
        self.latest: tuple[object, float] | None = None
        self.rejected = 0
        self.last_rejected = False
        self.conditions: dict[str, tuple[int, str]] = {}

    @property
    def stamp(self) -> float:
        """Time (s) of the latest command; -inf before the first."""
        return -math.inf if self.latest is None else self.latest[1]

    def emergency_stop(self) -> None:
        self.estop = True

    def accept(self, command, now: float) -> bool:
        """
        Take a new effort command (N) at time ``now`` (s).

        A non-finite one is refused (zero force held).
        """
        xp = backend_for(command)
        finite = xp.isfinite(command)
        bad = not xp.all(finite)
        if bad:
            self.rejected += 1
        self.last_rejected = bad
        self.latest = (xp.where(finite, command, 0.0 * finite) if xp is ARRAY else
                       (float(command) if finite else 0.0), now)
        return not bad

    def effort(self, x, now: float):
        """Return the force (N) the actuator may apply now, carriage at x (m)."""
        c: dict[str, tuple[int, str]] = {}
        lim = self.limits
        latest = self.latest
        u = 0.0
        if self.estop:
            c['estop'] = (ERROR, 'emergency stop latched: zero force, drive stopped')
        elif latest is not None:
            command, stamp = latest
            if now - stamp > self.timeout:
                c['timeout'] = (
                    ERROR,
                    f'no effort_command for more than {self.timeout} s: zero force',
                )
            else:
                u = command
        if self.last_rejected:
            c['nonfinite'] = (
                ERROR,
                f'non-finite effort_command refused ({self.rejected} so far): zero force',
            )
        xp = backend_for(u, x)
        over = abs(u) > lim.max_effort
        if xp.any(over):
            c['saturation'] = (WARN, f'effort saturated at {lim.max_effort} N')
            u = xp.minimum(xp.maximum(u, -lim.max_effort), lim.max_effort)
        outward = ((x >= lim.position_max) & (u > 0)) | ((x <= lim.position_min) & (u < 0))
        if xp.any(outward):
            c['travel'] = (ERROR, 'carriage beyond a travel limit: outward force refused')
            u = xp.where(outward, 0.0 * u, u)
        self.conditions = c
        return u

    def drive_velocity(self, v: float, x):
        """Return the drive speed (m/s) the velocity source may run at now, carriage at x (m)."""
        lim = self.limits
        if self.estop:
            return 0.0
        if not math.isfinite(v):
            self.conditions['nonfinite_drive'] = (
                ERROR,
                'non-finite drive_velocity refused: drive stopped',
            )
            return 0.0
        if abs(v) > lim.max_drive_velocity:
            self.conditions['drive_saturation'] = (
                WARN,
                f'drive speed {v:.3g} m/s limited to {lim.max_drive_velocity}',
            )
            v = math.copysign(lim.max_drive_velocity, v)
        xp = backend_for(x)
        outward = ((x >= lim.position_max) & (v > 0)) | ((x <= lim.position_min) & (v < 0))
        if xp.any(outward):
            self.conditions['travel'] = (ERROR, 'carriage beyond a travel limit: drive stopped')
            return xp.where(outward, 0.0 * x, v)
        return v
