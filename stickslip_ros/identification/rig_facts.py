"""
Which experiment set a rig can take, from the rig's own parameters: :func:`choose_set`.

The carriage set (:mod:`.experiments`) needs an actuator on the carriage and a drive that is a
speed source; the motor set (:mod:`.motor_suite`) needs the motor force on the drive as the only
actuator. ``identification_node`` reads the rig's parameters through its parameter services
(``ros2 param get`` does the same) and refuses, before any force, a rig no set can serve.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ..model.sensors import COUNT
from .data import Knowns

SETS = ('auto', 'carriage', 'motor')
# the rig parameters read, by field of RigFacts
RIG_PARAMETERS = {
    'actuator': 'actuator',
    'drive_mode': 'drive.mode',
    'resolution': 'sensor.position_resolution',
    'drive_resolution': 'sensor.drive_resolution',
    'position_noise': 'sensor.position_noise',
    'effort_limit': 'limits.max_effort',
    'position_min': 'limits.position_min',
    'position_max': 'limits.position_max',
}


@dataclass(frozen=True)
class RigFacts:
    """What the experiments need to know of the rig (its parameters by those names, SI)."""

    actuator: str = 'carriage'
    drive_mode: str = 'velocity'
    resolution: float = COUNT
    drive_resolution: float = COUNT
    position_noise: float = 1e-6
    effort_limit: float = math.inf
    position_min: float = -math.inf
    position_max: float = math.inf

    @classmethod
    def from_parameters(cls, values: dict) -> 'RigFacts':
        """From the rig's parameters by their ROS names; a name missing keeps the default."""
        return cls(**{field: values[name] for field, name in RIG_PARAMETERS.items()
                      if values.get(name) is not None})

    def knowns(self, base: Knowns) -> Knowns:
        """Return ``base`` with the rig's counts and position noise."""
        return replace(base, resolution=self.resolution, drive_resolution=self.drive_resolution,
                       position_noise=self.position_noise)


def choose_set(wanted: str, facts: RigFacts) -> str:
    """
    Return the set of experiments for the rig of ``facts``: ``'carriage'`` or ``'motor'``.

    ``wanted``: ``experiment.set`` (``auto`` chooses from the facts). ValueError with the reason
    where the rig cannot take what is wanted, or any set.
    """
    if wanted not in SETS:
        raise ValueError(f'experiment.set = {wanted!r} is not one of {", ".join(SETS)}')
    carriage = facts.actuator == 'carriage' and facts.drive_mode == 'velocity'
    motor = facts.actuator == 'drive' and facts.drive_mode == 'force'
    if facts.actuator == 'drive' and facts.drive_mode == 'velocity':
        raise ValueError('the rig has its actuator on the drive and the drive is a speed source '
                         '(drive.mode velocity): no force reaches the mechanics to identify it by')
    if facts.actuator == 'carriage' and facts.drive_mode == 'force':
        raise ValueError('the rig has its actuator on the carriage and a drive of drive.mode '
                         'force, which nothing drives: the carriage set needs the drive as a '
                         'speed source (drive.mode velocity), the motor set the actuator on the '
                         'drive (actuator drive)')
    if wanted == 'carriage' and not carriage:
        raise ValueError('experiment.set carriage needs an actuator on the carriage and the drive '
                         f'a speed source; the rig has actuator {facts.actuator}, drive.mode '
                         f'{facts.drive_mode}: experiment.set motor (or auto) identifies it '
                         'through the motor')
    if wanted == 'motor' and not motor:
        raise ValueError('experiment.set motor needs the motor on the drive as the only actuator '
                         f'(actuator drive, drive.mode force); the rig has actuator '
                         f'{facts.actuator}, drive.mode {facts.drive_mode}')
    return 'motor' if motor else 'carriage'
