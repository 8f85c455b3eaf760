"""The actuator guard: what stands between a command and the plant, on any backend.

Non-finite commands never pass, forces saturate at the limit, a stale command
times out to zero force, the travel limits refuse force that pushes further
out, and an emergency stop latches zero force and a stopped drive until reset.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .params import check, param

OK, WARN, ERROR = 0, 1, 2


@dataclass(frozen=True)
class LimitParams:
    """Safety limits; the names are the ROS parameters under ``limits.``."""

    max_effort: float = param(50.0, 'N', 'largest actuator force magnitude passed to the plant', 0.0, 1e5)
    position_min: float = param(-0.2, 'm', 'low travel limit: no force further out below it', -100.0, 100.0)
    position_max: float = param(0.2, 'm', 'high travel limit: no force further out above it', -100.0, 100.0)
    max_drive_velocity: float = param(0.2, 'm/s', 'largest drive speed of the velocity source', 0.0, 100.0)

    def validate(self) -> 'LimitParams':
        check(self, 'limits.')
        if self.position_min >= self.position_max:
            raise ValueError(f'limits.position_min ({self.position_min}) must be below '
                             f'limits.position_max ({self.position_max})')
        return self


class ActuatorGuard:
    """Conditions each command; ``conditions`` says what it is doing and how serious it is."""

    def __init__(self, limits: LimitParams, command_timeout: float):
        self.configure(limits, command_timeout)
        self.reset()

    def configure(self, limits: LimitParams, command_timeout: float) -> None:
        self.limits = limits
        self.timeout = command_timeout

    def reset(self) -> None:
        """Clear the e-stop latch and all faults; forget the last command."""
        self.estop = False
        self.command: float | None = None
        self.stamp = -math.inf
        self.rejected = 0
        self.last_rejected = False
        self.conditions: dict[str, tuple[int, str]] = {}

    def emergency_stop(self) -> None:
        self.estop = True

    def accept(self, command: float, now: float) -> bool:
        """Take a new effort command (N) at time ``now`` (s); a non-finite one is refused."""
        if not math.isfinite(command):
            self.rejected += 1
            self.last_rejected = True
            self.command, self.stamp = 0.0, now   # hold the safe force: none
            return False
        self.last_rejected = False
        self.command, self.stamp = float(command), now
        return True

    def effort(self, x: float, now: float) -> float:
        """The force (N) the actuator may apply now, carriage at x (m)."""
        c: dict[str, tuple[int, str]] = {}
        lim = self.limits
        u = 0.0
        if self.estop:
            c['estop'] = (ERROR, 'emergency stop latched: zero force, drive stopped')
        elif self.command is not None:
            if now - self.stamp > self.timeout:
                c['timeout'] = (ERROR, f'no effort_command for {now - self.stamp:.3f} s '
                                       f'(> {self.timeout} s): zero force')
            else:
                u = self.command
        if self.last_rejected:
            c['nonfinite'] = (ERROR, f'non-finite effort_command refused ({self.rejected} so far): zero force')
        if abs(u) > lim.max_effort:
            c['saturation'] = (WARN, f'effort {u:.3g} N saturated at {lim.max_effort} N')
            u = math.copysign(lim.max_effort, u)
        if (x >= lim.position_max and u > 0) or (x <= lim.position_min and u < 0):
            c['travel'] = (ERROR, f'carriage at {x:.6f} m beyond travel limit: outward force refused')
            u = 0.0
        self.conditions = c
        return u

    def drive_velocity(self, v: float, x: float) -> float:
        """The drive speed (m/s) the velocity source may run at now."""
        lim = self.limits
        if self.estop:
            return 0.0
        if not math.isfinite(v):
            self.conditions['nonfinite_drive'] = (ERROR, 'non-finite drive_velocity refused: drive stopped')
            return 0.0
        if abs(v) > lim.max_drive_velocity:
            self.conditions['drive_saturation'] = (WARN, f'drive speed {v:.3g} m/s limited to {lim.max_drive_velocity}')
            v = math.copysign(lim.max_drive_velocity, v)
        if (x >= lim.position_max and v > 0) or (x <= lim.position_min and v < 0):
            self.conditions['travel'] = (ERROR, f'carriage at {x:.6f} m beyond travel limit: drive stopped')
            return 0.0
        return v
