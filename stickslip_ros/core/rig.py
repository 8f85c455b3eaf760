"""The rig as the driver sees it: configuration, the simulated backend, one sample at a time.

:class:`RigConfig` is the whole parameter set of ``rig_node`` (dotted names
as in DESIGN.md). :class:`SimRig` is the simulated rig: plant, sensors and the
actuator guard behind one ``read()`` / ``write()`` pair, stepped one sample
period at a time.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from . import theory
from .friction import FrictionParams, stiction_drop
from .plant import ACTUATORS, BeltParams, CarriageParams, DriveParams, Mechanics, Plant
from .params import NodeParameters, check, nested, param
from .safety import ActuatorGuard, LimitParams
from .sensors import SensorParams, Sensors

BUILTIN_BACKENDS = ('sim', 'serial', 'nidaqmx')
ENTRY_POINTS = 'stickslip_ros.backends'   # group where third-party backends register a class


def backend_names() -> tuple[str, ...]:
    """The built-in backends and those installed under the entry-point group."""
    from importlib.metadata import entry_points
    return BUILTIN_BACKENDS + tuple(sorted(ep.name for ep in entry_points(group=ENTRY_POINTS)
                                           if ep.name not in BUILTIN_BACKENDS))


BACKENDS = backend_names()


@dataclass(frozen=True)
class SimParams:
    """Settings of the simulated backend."""

    max_substep: float = param(5e-5, 's', 'longest integrator sub-step inside one sample', 1e-7, 1e-2)
    seed: int = param(0, '', 'seed of the sensor noise', 0, 2**31 - 1)


@dataclass(frozen=True)
class SerialParams:
    """The ``serial`` backend: an I/O board on a serial port (protocol in :mod:`stickslip_ros.backends.protocol`)."""

    port: str = param('/dev/ttyACM0', '', 'serial device of the board', read_only=True)
    baud: int = param(921600, 'bit/s', 'baud rate (ignored by USB CDC boards)', 1200, 12000000, read_only=True)
    timeout: float = param(0.05, 's', 'no valid sample for this long is a stalled link: zero force, ERROR',
                           1e-3, 10.0)
    reconnect_period: float = param(0.5, 's', 'how often a lost port is reopened', 0.01, 60.0)
    max_bad_frames: int = param(10, '', 'corrupt frames per second above which the link is faulty: zero force, '
                                'ERROR', 0, 100000)


@dataclass(frozen=True)
class DaqParams:
    """The ``nidaqmx`` backend: channels and scaling of an NI DAQ device, as on the paper's rig."""

    device: str = param('Dev1', '', 'NI-DAQmx device name', read_only=True)
    effort_channel: str = param('ao0', '', 'analog output to the actuator amplifier', read_only=True)
    volts_per_newton: float = param(0.2, 'V/N', 'amplifier input per newton of actuator force', 1e-6, 1e3)
    max_volts: float = param(10.0, 'V', 'limit of the actuator analog output', 0.01, 10.0)
    drive_channel: str = param('', '', 'analog output to the drive speed controller; empty: none', read_only=True)
    volts_per_mps: float = param(50.0, 'V/(m/s)', 'drive speed controller input per m/s', 1e-6, 1e6)
    position_channel: str = param('ai0', '', 'analog input of the linear position transducer', read_only=True)
    meters_per_volt: float = param(0.01, 'm/V', 'transducer scale', 1e-9, 1e3)
    drive_position_channel: str = param('', '', 'analog input of the drive position; empty: integrate the '
                                        'commanded drive speed', read_only=True)
    accel_channel: str = param('ai1', '', 'IEPE analog input of the accelerometer', read_only=True)
    accel_sensitivity: float = param(0.0102, 'V/(m/s^2)', 'accelerometer sensitivity (100 mV/g)', 1e-9, 1e3)
    iepe_current: float = param(0.004, 'A', 'IEPE excitation current', 0.0, 0.02, read_only=True)
    encoder_counter: str = param('', '', 'counter input of an optional linear encoder (replaces the '
                                 'transducer); empty: none', read_only=True)
    encoder_meters_per_count: float = param(5e-6, 'm', 'encoder count size', 1e-12, 1.0)


@dataclass(frozen=True)
class RigConfig(NodeParameters):
    """All parameters of the rig driver."""

    backend: str = param('sim', '', 'rig backend', choices=BACKENDS, read_only=True)
    rate_hz: float = param(1000.0, 'Hz', 'sample rate of the rig', 1.0, 20000.0, read_only=True)
    lockstep: bool = param(False, '', 'sim only: publish /clock and wait for each command', read_only=True)
    actuator: str = param('carriage', '', 'where the actuator force acts', choices=ACTUATORS)
    command_timeout: float = param(0.1, 's', 'zero force when no effort_command came for this long', 1e-3, 60.0)
    carriage: CarriageParams = nested(CarriageParams)
    belt: BeltParams = nested(BeltParams)
    drive: DriveParams = nested(DriveParams)
    friction: FrictionParams = nested(FrictionParams)
    sensor: SensorParams = nested(SensorParams)
    limits: LimitParams = nested(LimitParams)
    sim: SimParams = nested(SimParams)
    serial: SerialParams = nested(SerialParams)
    daq: DaqParams = nested(DaqParams)

    def mechanics(self) -> Mechanics:
        return Mechanics(self.carriage, self.belt, self.drive, self.friction, self.actuator)

    def validate(self) -> 'RigConfig':
        check(self)
        self.mechanics().validate()
        self.limits.validate()
        if self.lockstep and self.backend != 'sim':
            raise ValueError(f'lockstep needs the sim backend, not {self.backend!r}: hardware keeps its own time')
        return self


@dataclass(frozen=True)
class OperatingPoint:
    """The paper's quantities for a rig at drive speed v (velocity-source drive)."""

    velocity: float     # drive speed v, m/s
    delta_f: float      # Fo - F, N (break-away minus kinetic level)
    c2: float           # slope of the falling kinetic friction, N s/m (minus the viscous term)
    alpha: float        # (c1 - c2) / (2 sqrt(k m))
    a: float            # A = dF / (v sqrt(k m))
    critical_velocity: float  # exact v_c, m/s
    jump: float | None  # exact jump, m (None when sliding is continuous)


def operating_point(cfg: RigConfig, velocity: float) -> OperatingPoint:
    """Map the rig's parameters to eq. (1) at drive speed ``velocity`` (m/s).

    The paper's stiction model: Fo is the static friction Fs, F the kinetic
    level Fc (both scaled by the normal load), and the kinetic friction
    ``F - c2 x'`` has c2 = -sigma2 (viscous friction rises with speed). Exact
    for the Coulomb model; for Stribeck and LuGre it reads the Stribeck drop
    as the paper's sudden drop, which holds while vs is well below the slip
    speeds (about dF / sqrt(k m)).
    """
    f, k, m = cfg.friction, cfg.belt.stiffness, cfg.carriage.mass
    delta_f = stiction_drop(f)
    c2 = -f.viscous
    al = theory.alpha(cfg.belt.damping, c2, k, m)
    a = theory.a_number(delta_f, velocity, k, m)
    vc = theory.critical_velocity(delta_f, al, k, m, exact=True)
    jump = theory.jump(delta_f, k, m, al, velocity) if velocity < vc else None
    return OperatingPoint(velocity, delta_f, c2, al, a, vc, jump)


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


class SimRig:
    """The simulated rig: ``decide()`` the force, ``advance()`` one period, ``read()`` the sample.

    The ``sim`` backend of ``rig_node``: stepped by the node (its timer, or
    lockstep), where a hardware backend samples on its own clock.
    """

    simulated = True

    def __init__(self, cfg: RigConfig):
        self.cfg = cfg.validate()
        self.plant = Plant(cfg.mechanics(), cfg.dt, cfg.sim.max_substep)
        self.sensors = Sensors(cfg.sensor, cfg.dt, cfg.sim.seed)
        self.guard = ActuatorGuard(cfg.limits, cfg.command_timeout)
        self.applied = 0.0
        self.drive_speed = 0.0

    def configure(self, cfg: RigConfig) -> None:
        """Apply a new validated parameter set between samples (rate and backend stay)."""
        self.cfg = cfg
        self.plant.set_mechanics(cfg.mechanics())
        self.plant.set_substep(cfg.sim.max_substep)
        self.sensors.set_params(cfg.sensor)
        self.guard.configure(cfg.limits, cfg.command_timeout)

    @property
    def time(self) -> float:
        """Simulated time of the last sample, s."""
        return self.plant.state.t

    @property
    def position(self) -> float:
        """Carriage position, m (the simulated truth)."""
        return self.plant.state.x

    def close(self) -> None:
        """Nothing to release."""

    def reset(self) -> None:
        self.plant.reset()
        self.sensors.reset()
        self.guard.reset()
        self.applied = 0.0
        self.drive_speed = 0.0

    def advance(self) -> None:
        """Integrate one sample period with the force and drive speed decided for it."""
        self.plant.step(self.applied, self.drive_speed)

    def decide(self, drive_velocity: float, now: float) -> float:
        """Run the guard on the latest command; return the force (N) that acts next period."""
        x = self.plant.state.x
        self.applied = self.guard.effort(x, now)
        self.drive_speed = self.guard.drive_velocity(drive_velocity, x)
        if self.cfg.drive.mode == 'velocity' and self.cfg.actuator == 'drive':
            self.applied = 0.0   # an ideal speed source takes no force command
        return self.applied

    def read(self) -> Sample:
        s = self.plant.state
        xm, vm, am, xdm, vdm = self.sensors.read(s.x, s.accel, s.xd)
        on_carriage = self.cfg.actuator == 'carriage'
        return Sample(t=s.t, position=xm, velocity=vm, acceleration=am, drive_position=xdm,
                      drive_velocity=vdm if self.cfg.drive.mode == 'force' else s.vd,
                      carriage_effort=self.applied if on_carriage else 0.0,
                      drive_effort=s.drive_force, true_position=s.x, true_velocity=s.v,
                      friction=s.friction)

