"""
The simulated rig: plant, sensors and the actuator guard behind one sample step.

Every simulated path runs through :meth:`SimRig.step`: ``rig_node``'s sim
backend, the closed loop without ROS (:mod:`stickslip_ros.control.closed_loop`),
the identification suite's simulation and the serial board emulator.
"""

from __future__ import annotations

import math

from ..model.plant import Plant
from ..model.safety import ERROR, ActuatorGuard
from ..model.sensors import Sensors
from .config import RigConfig
from .sample import Sample

# m/s: no 1-DOF rig moves its carriage or drive this fast; a plant that did has diverged
RUNAWAY = 1e3


class SimRig:
    """
    The simulated rig, one sample period per :meth:`step`; one rig or a batch of machines.

    ``command()`` hands the guard a new effort command whenever it arrives;
    ``step()`` lets the guard decide the force from the latest one, advances
    the plant one period with it held (zero-order hold) and reads the sensors.
    The ``sim`` backend of ``rig_node`` is stepped by the node (its timer, or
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
        self.diverged = ''   # why the plant was put back at rest, until a reset or new settings

    def configure(self, cfg: RigConfig) -> None:
        """Apply a new validated parameter set between samples (rate and backend stay)."""
        self.cfg = cfg
        self.diverged = ''
        self.plant.set_mechanics(cfg.mechanics())
        self.plant.set_substep(cfg.sim.max_substep)
        self.sensors.set_params(cfg.sensor)
        self.guard.configure(cfg.limits, cfg.command_timeout)

    @property
    def time(self) -> float:
        """Return the simulated time of the last sample, s."""
        return self.plant.state.t

    @property
    def position(self) -> float:
        """Carriage position, m (the simulated truth)."""
        return self.plant.state.x

    def close(self) -> None:
        """Nothing to release."""

    def faults(self) -> dict:
        """Return the simulation's own condition: ERROR once the plant diverged."""
        return {'simulation': (ERROR, self.diverged)} if self.diverged else {}

    def reset(self) -> None:
        self.diverged = ''
        self.plant.reset()
        self.sensors.reset()
        self.guard.reset()
        self.applied = 0.0
        self.drive_speed = 0.0

    def command(self, effort, now: float) -> bool:
        """
        Take a new effort (N) at rig time ``now`` (s).

        Return False if the guard refused it as non-finite.
        """
        return self.guard.accept(effort, now)

    def step(self, drive_velocity: float, now: float) -> Sample:
        """
        Take the one sample step.

        Decide the force at ``now`` (s), integrate one period, read the sensors.
        """
        self.decide(drive_velocity, now)
        return self.advance()

    def advance(self) -> Sample:
        """
        Integrate one sample period with the force and drive speed decided for it.

        The new sample.
        """
        s = self.plant.step(self.applied, self.drive_speed)
        if not self.plant.batch and not (abs(s.v) <= RUNAWAY and abs(s.vd) <= RUNAWAY
                                         and math.isfinite(s.x) and math.isfinite(s.xd)):
            # the explicit belt and drive updates are stable only for steps short enough
            # against the belt's stiffness and damping over the masses
            self.diverged = (
                f'the simulated plant diverged at t = {s.t:.3f} s (sim.max_substep '
                f'{self.cfg.sim.max_substep:g} s is too long for this stiff or damped a belt on '
                'these masses): put back at rest; lower sim.max_substep'
            )
            self.plant.reset(t=s.t)
        return self.read()

    def decide(self, drive_velocity: float, now: float):
        """Run the guard on the latest command; return the force (N) that acts next period."""
        x = self.plant.state.x
        self.applied = self.guard.effort(x, now)
        self.drive_speed = self.guard.drive_velocity(drive_velocity, x)
        if self.cfg.drive.mode == 'velocity' and self.cfg.actuator == 'drive':
            self.applied = 0.0   # an ideal speed source takes no force command
        return self.applied

    def read(self) -> Sample:
        """Return the sensors' reading of the plant's state now."""
        s = self.plant.state
        xm, vm, am, xdm, vdm = self.sensors.read(s.x, s.accel, s.xd)
        on_carriage = self.cfg.actuator == 'carriage'
        return Sample(t=s.t, position=xm, velocity=vm, acceleration=am, drive_position=xdm,
                      drive_velocity=vdm if self.cfg.drive.mode == 'force' else s.vd,
                      carriage_effort=self.applied if on_carriage else 0.0,
                      drive_effort=s.drive_force, true_position=s.x, true_velocity=s.v,
                      friction=s.friction)
