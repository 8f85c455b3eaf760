"""One rig sample: what the sensors read, the forces applied, and (simulated) the truth."""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..model.measurement import Measurement


@dataclass
class Sample:
    """One rig sample: what the sensors read, the forces applied, and the simulated truth."""

    t: float                     # s
    position: float              # measured carriage position, m
    velocity: float              # estimated carriage speed, m/s
    acceleration: float          # accelerometer, m/s^2
    drive_position: float        # measured drive position, m
    drive_velocity: float        # estimated drive speed, m/s
    carriage_effort: float       # actuator force at the carriage, N
    drive_effort: float          # force at the drive, N
    true_position: float = math.nan
    true_velocity: float = math.nan
    friction: float = math.nan   # true friction force, N (sim only)

    def measurement(self) -> Measurement:
        """Return what a controller sees of this sample."""
        return Measurement(self.position, self.velocity, self.acceleration, self.drive_velocity,
                           self.drive_position)
