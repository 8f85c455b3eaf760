"""
The rig driver's parameter set: mechanics, friction, sensors, limits, and how the rig is clocked.

:class:`RigConfig` holds every parameter of ``rig_node`` that does not depend
on the backend (dotted names as the ROS parameters); a hardware backend
declares its own group beside it (:mod:`stickslip_ros.backends`).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..model.friction import FrictionParams
from ..model.plant import ACTUATORS, BeltParams, CarriageParams, DriveParams, Mechanics
from ..model.safety import LimitParams
from ..model.sensors import SensorParams
from ..params import NodeParameters, check, nested, param

LOOPS = ('thread', 'timer')   # how the real-time simulated rig is sampled


@dataclass(frozen=True)
class SimParams:
    """Settings of the simulated backend."""

    max_substep: float = param(
        4e-5, 's', 'longest integrator sub-step inside one sample', 1e-7, 1e-2
    )
    seed: int = param(0, '', 'seed of the sensor noise', 0, 2**31 - 1)


@dataclass(frozen=True)
class RigConfig(NodeParameters):
    """All parameters of the rig driver."""

    backend: str = param(
        'sim',
        '',
        'rig backend: sim (the simulated plant), serial, nidaqmx, or one installed '
        'under the entry-point group stickslip_ros.backends',
        read_only=True,
    )
    rate_hz: float = param(1000.0, 'Hz', 'sample rate of the rig', 1.0, 20000.0, read_only=True)
    lockstep: bool = param(
        False, '', 'sim only: publish /clock and wait for each command', read_only=True
    )
    lockstep_start: str = param(
        'commander',
        '',
        'lockstep: hold at t = 0, publishing nothing, until a commander is there and hears the '
        'samples (commander: the same run every time), or run free until then (free)',
        choices=('commander', 'free'),
        read_only=True,
    )
    loop: str = param(
        'thread',
        '',
        'real-time sim: sample on a thread of its own at absolute deadlines (thread) '
        'or on an executor timer that catches up late ticks (timer, the baseline)',
        choices=LOOPS,
        read_only=True,
    )
    loop_priority: int = param(
        50,
        '',
        'SCHED_FIFO priority asked for the sampling thread (real-time sim and '
        "hardware backends), and rig_node's other threads, where the OS permits it; "
        '0 keeps normal priority',
        0,
        99,
        read_only=True,
    )
    actuator: str = param('carriage', '', 'where the actuator force acts', choices=ACTUATORS)
    command_timeout: float = param(
        0.1, 's', 'zero force when no effort_command came for this long', 1e-3, 60.0
    )
    publish_decimation: int = param(
        1,
        '',
        'publish friction_force on one sample in this many (the sample topics on every one)',
        1,
        1000,
    )
    carriage: CarriageParams = nested(CarriageParams)
    belt: BeltParams = nested(BeltParams)
    drive: DriveParams = nested(DriveParams)
    friction: FrictionParams = nested(FrictionParams)
    sensor: SensorParams = nested(SensorParams)
    limits: LimitParams = nested(LimitParams)
    sim: SimParams = nested(SimParams)

    def mechanics(self) -> Mechanics:
        return Mechanics(self.carriage, self.belt, self.drive, self.friction, self.actuator)

    def validate(self) -> 'RigConfig':
        check(self)
        self.mechanics().validate()
        self.limits.validate()
        if self.lockstep and self.backend != 'sim':
            raise ValueError(
                f'lockstep needs the sim backend, not {self.backend!r}: hardware keeps its own '
                'time'
            )
        return self
