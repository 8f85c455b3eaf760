"""
The controller as ``controller_node`` runs it: parameter set, trajectory, the mode in use.

:class:`ControllerConfig` is the whole parameter set (dotted names, as the
ROS parameters). :class:`Controller` turns one measurement into one force per
sample in the selected ``mode``:

- ``pid``: :class:`~.pid.PID` alone;
- ``pid_ff``: PID plus friction and inertia feed-forward (:mod:`.feedforward`);
- ``adaptive_ff``: PID plus the adaptive FIR feed-forward (:mod:`.adaptive_ff`);
- ``smc``: discrete-time sliding mode (:mod:`.sliding_mode`);
- ``active_damping``: the optimum added damping below v_c (:mod:`.active_damping`);
  the reference is not followed in this mode;
- ``two_mass``: through the belt, acting only on the motor (actuator on the drive):
  the belt-tension cascade with the break-away endgame (:mod:`.two_mass`);
- ``idle``: zero force, the actuator at rest (an auxiliary damper waiting for
  stick-slip: ``controller_node``'s ``active_damping.auto``).

The motion followed is the ``reference``'s trapezoid (:meth:`Controller.set_reference`) or the
timed points of a ``joint_trajectory`` (:meth:`Controller.follow`), whichever came last; a
reference within ``trajectory.same_target`` of the target followed changes nothing, so a
setpoint streamed at any rate is one move.

A mode switch is bumpless: the force difference between the old and the new
law at the switch is faded out over ``bumpless_time``. Measurements may be
arrays (a batch of machines): every law is elementwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.friction import FrictionParams
from ..model.measurement import Measurement
from ..model.ops import backend_for
from ..model.plant import BeltParams
from ..params import NodeParameters, check, nested, param
from .active_damping import ActiveDamping, ActiveDampingParams
from .adaptive_ff import AdaptiveFeedforward, AdaptiveParams
from .feedforward import (
    FeedforwardParams,
    belt_compensation,
    friction_feedforward,
    inertia_feedforward,
)
from .pid import PID, PIDGains
from .sliding_mode import SlidingMode, SlidingModeParams
from .trajectory import Desired, Points, PointTrajectory, TrajectoryLimits, Trapezoid
from .two_mass import TwoMass, TwoMassParams

MODES = ('pid', 'pid_ff', 'adaptive_ff', 'smc', 'active_damping', 'two_mass', 'idle')


def plant_mismatch(mode: str, actuator: str, drive_mode: str) -> str:
    """
    Why the law ``mode`` cannot drive a rig of that ``actuator`` and ``drive_mode``; '' if it can.

    ``two_mass`` pulls the carriage through the belt with the motor: the force must act on a
    drive that is a mass (actuator drive, drive.mode force). ``active_damping`` adds damping at
    the carriage: through the belt it would be a force on the motor instead. On a drive that is a
    velocity source (actuator drive, drive.mode velocity) the force moves nothing at all.
    """
    rig = f'the rig has actuator {actuator}, drive.mode {drive_mode}'
    if actuator == 'drive' and drive_mode == 'velocity' and mode != 'idle':
        return (f'mode {mode} commands a force and the actuator is a velocity-source drive: '
                f'no force reaches anything ({rig})')
    if mode == 'two_mass' and (actuator, drive_mode) != ('drive', 'force'):
        return (f'two_mass moves the carriage through the belt with the motor: it needs actuator '
                f'drive and drive.mode force ({rig})')
    if mode == 'active_damping' and actuator != 'carriage':
        return (f'active_damping adds damping at the carriage: it needs actuator carriage, not a '
                f'force on the motor behind the belt ({rig})')
    return ''


@dataclass(frozen=True)
class ControllerConfig(NodeParameters):
    """All parameters of the controller node."""

    mode: str = param('smc', '', 'control law', choices=MODES)
    enabled: bool = param(
        True,
        '',
        'false: publish no effort_command and hold (another node, e.g. '
        'identification, owns the actuator)',
    )
    rig_node: str = param(
        'rig', '',
        "the rig node whose actuator and drive.mode the mode must fit (read through its "
        "parameter services, followed on /parameter_events); empty: not checked")
    claim_grace: float = param(
        1.0, 's',
        'wall time the middleware may take to show another commander: the actuator is taken only '
        'once the rig has been in the graph this long with no other effort_command publisher, '
        'and commanded zero force until a look 0.2 s later still finds none; 0 '
        'takes it at once (nodes of one process, which discover each other at once)',
        0.0, 60.0, read_only=True)
    rate_hz: float = param(
        1000.0,
        'Hz',
        'sample rate the discrete laws are designed for (the rig rate)',
        1.0,
        20000.0,
        read_only=True,
    )
    effort_limit: float = param(50.0, 'N', 'largest force commanded', 0.0, 1e5)
    mass: float = param(
        5.0,
        'kg',
        'moved mass m of the model (inertia feed-forward, smc, active damping)',
        1e-3,
        1e4,
    )
    measurement_timeout: float = param(
        0.1, 's', 'zero force when no joint_states came for this long', 1e-3, 60.0
    )
    belt_compensation: bool = param(
        True,
        '',
        'cancel the measured belt pull on the carriage in pid_ff and smc '
        '(actuator on the carriage; off when the actuator drives the belt)',
    )
    bumpless_time: float = param(
        0.05, 's', 'time constant that fades out the force step of a mode switch', 1e-4, 10.0
    )
    publish_decimation: int = param(
        1,
        '',
        'publish tracking_error, friction_compensation and reference_state on one answered '
        'sample in this many (effort_command on every one)',
        1,
        1000,
    )
    loop_priority: int = param(
        40,
        '',
        'SCHED_FIFO priority asked for every thread of the controller_node process (its '
        "callbacks' and the middleware's) in real time where the OS permits it, below the rig's "
        'sampling thread; 0 keeps normal priority; none under use_sim_time',
        0,
        99,
        read_only=True,
    )
    gains: PIDGains = nested(PIDGains)
    feedforward: FeedforwardParams = nested(FeedforwardParams)
    trajectory: TrajectoryLimits = nested(TrajectoryLimits)
    friction: FrictionParams = nested(FrictionParams)
    belt: BeltParams = nested(BeltParams)
    smc: SlidingModeParams = nested(SlidingModeParams)
    adaptive: AdaptiveParams = nested(AdaptiveParams)
    active_damping: ActiveDampingParams = nested(ActiveDampingParams)
    two_mass: TwoMassParams = nested(TwoMassParams)

    def validate(self) -> 'ControllerConfig':
        """
        Check the whole set; ValueError with the reason.

        The sliding-mode law's discrete stability (its speed gain against the mass) only binds
        where it runs: an identified file gives a light rig's mass, under which the shipped smc
        settings chatter, and two_mass must not be refused for a law it does not use.
        """
        check(self)
        self.friction.validate()
        if self.mode == 'smc':
            self.smc.validate(self.dt, self.mass)
        else:
            check(self.smc, 'smc.')
        return self


@dataclass
class Output:
    """What one control step produced."""

    effort: object                 # force command, N
    desired: Desired               # the trajectory at this sample
    error: object                  # desired minus measured position, m
    friction_compensation: object  # friction feed-forward in the force, N (0 outside pid_ff)


class Controller:
    """One ``step()`` per measurement; ``set_reference()`` starts a move."""

    def __init__(self, cfg: ControllerConfig, position: float = 0.0):
        self.cfg = cfg.validate()
        dt, lim = cfg.dt, cfg.effort_limit
        self.trapezoid = Trapezoid(cfg.trajectory, dt, position)
        # the motion followed: the reference's trapezoid or a joint_trajectory's points
        self.trajectory: Trapezoid | PointTrajectory = self.trapezoid
        self.pid = PID(cfg.gains, dt, lim)
        self.smc = SlidingMode(cfg.smc, cfg.gains, cfg.mass, dt, lim)
        self.adaptive = AdaptiveFeedforward(cfg.adaptive, cfg.gains, cfg.trajectory,
                                            cfg.feedforward.smooth_velocity, cfg.mass, dt)
        self.damping = ActiveDamping(cfg.active_damping, cfg.friction, cfg.belt, cfg.mass, dt, lim)
        self.two_mass = TwoMass(
            cfg.two_mass,
            cfg.friction,
            cfg.belt,
            cfg.gains,
            cfg.feedforward.smooth_velocity,
            cfg.mass,
            dt,
            lim,
        )
        self.mode = cfg.mode
        self.last_effort = 0.0
        self.offset = 0.0
        self.last_position = None
        self.fresh = True    # the next step starts a law: take over bumplessly

    def configure(self, cfg: ControllerConfig) -> None:
        """Apply a validated parameter set between samples; a changed mode switches bumplessly."""
        lim = cfg.effort_limit
        self.trapezoid.set_limits(cfg.trajectory)
        self.pid.configure(cfg.gains, lim)
        self.smc.configure(cfg.smc, cfg.gains, cfg.mass, lim)
        self.adaptive.configure(
            cfg.adaptive, cfg.gains, cfg.trajectory, cfg.feedforward.smooth_velocity, cfg.mass
        )
        self.damping.configure(cfg.active_damping, cfg.friction, cfg.belt, cfg.mass, lim)
        self.two_mass.configure(
            cfg.two_mass,
            cfg.friction,
            cfg.belt,
            cfg.gains,
            cfg.feedforward.smooth_velocity,
            cfg.mass,
            lim,
        )
        if cfg.mode != self.mode:
            # the old target is stale: position control starts in place
            if self.mode == 'active_damping':
                self._stand(
                    self.trajectory.current.position
                    if self.last_position is None
                    else float(np.mean(self.last_position))
                )
            self.mode = cfg.mode
            self.fresh = True
        self.cfg = cfg

    def set_reference(self, target: float) -> bool:
        """
        Move to ``target`` (m) along the trapezoidal profile, from the desired state now.

        A target within ``trajectory.same_target`` of the one followed (a setpoint re-sent)
        changes nothing, the endgame of ``two_mass`` included. Whether a move started.
        """
        if abs(target - self.trajectory.target) <= self.cfg.trajectory.same_target:
            return False
        self.trapezoid.plan(target, self.trajectory.current)
        self.trajectory = self.trapezoid
        self.two_mass.set_reference()
        return True

    def follow(self, points: Points) -> str:
        """
        Follow timed ``points`` from the desired state now; '' or why they are refused.

        Refused, whole (points that do not fit together, or a path outside the travel or the
        speed and acceleration limits), nothing changes.
        """
        why = points.refuses(self.cfg.trajectory)
        if why:
            return why
        path = PointTrajectory(points, self.trajectory.current, self.cfg.dt)
        why = path.refuses(self.cfg.trajectory)
        if not why:
            self.trajectory = path
            self.two_mass.set_reference()
        return why

    def _stand(self, position: float) -> None:
        """Follow the trapezoid at rest at ``position`` (m) from now on."""
        self.trapezoid.reset(position)
        self.trajectory = self.trapezoid

    def hold(self, position) -> None:
        """Stand still at ``position`` (m): the trajectory restarts there, laws start afresh."""
        self._stand(float(np.mean(position)))
        self.suspend()

    def suspend(self) -> None:
        """
        Note that the force was held at zero outside the law.

        The next step takes over from zero.
        """
        self.fresh = True
        self.last_effort = 0.0

    def _belt(self, meas: Measurement):
        """Return the belt-pull compensation (N), when it is on."""
        return belt_compensation(self.cfg.belt, meas) if self.cfg.belt_compensation else 0.0

    def _law(self, des: Desired, meas: Measurement, error):
        """Force (N) and its friction feed-forward part (N) of the selected mode."""
        cfg = self.cfg
        if self.mode == 'pid':
            return self.pid.step(des, meas), 0.0
        if self.mode == 'pid_ff':
            f = cfg.feedforward
            comp = f.friction_gain * friction_feedforward(cfg.friction, des, f.smooth_velocity)
            ff = comp + f.inertia_gain * inertia_feedforward(cfg.mass, des) + self._belt(meas)
            return self.pid.step(des, meas, ff), comp
        if self.mode == 'adaptive_ff':
            return self.pid.step(des, meas, self.adaptive.step(des, error)), 0.0
        if self.mode == 'smc':
            return self.smc.step(des, meas, self._belt(meas) if cfg.smc.use_model else 0.0), 0.0
        if self.mode == 'two_mass':
            return self.two_mass.step(des, self.trajectory.target, meas), 0.0
        if self.mode == 'idle':
            return 0.0 * meas.position, 0.0
        return self.damping.step(meas), 0.0

    def step(self, meas: Measurement) -> Output:
        self.last_position = meas.position
        des = self.trajectory.step()
        error = des.position - meas.position
        if self.fresh:
            for law in (self.pid, self.smc, self.adaptive, self.damping, self.two_mass):
                law.reset()
        u, comp = self._law(des, meas, error)
        if self.fresh:   # the new law takes over where the force was
            self.offset = self.last_effort - u
            self.fresh = False
        else:
            self.offset = self.offset * math.exp(-self.cfg.dt / self.cfg.bumpless_time)
        u = backend_for(u).clip(u + self.offset, -self.cfg.effort_limit, self.cfg.effort_limit)
        self.last_effort = u
        return Output(u, des, error, comp)
