"""
Positioning through the belt, acting only on the motor.

The two-mass servo of the paper's own rig (Fig. 5).

Eq. (8) says a carriage that breaks away slips by 2 dF/k when the belt end
stands still; a drive that reacts within milliseconds changes that. The law
is a cascade with an endgame for the last microns:

- **tension loop** (inner): the motor force sets the belt stretch
  xd - x to T*/k with a PD on the drive position at ``inner_bandwidth``,
  the belt's pull on the drive and the drive damping compensated, so the
  carriage feels the commanded tension T* within a few ms. The drive speed
  comes from an observer on the drive encoder driven by the known motor force.
- **move** (outer): T* is a PD on the carriage at ``outer_bandwidth`` plus
  friction and inertia feed-forward at the desired motion.
- **endgame**, once the profile has ended and the accelerometer is quiet: the
  mean reading error over ``window`` (the transducer noise dithers the count,
  so the mean resolves fractions of one); beyond ``tolerance`` the belt is
  wound toward the target from ``wind_start`` of the break-away force at
  ``wind_rate``; break-away is seen on the accelerometer (two samples above
  ``breakaway_acceleration``; a carriage that then slows under the held tension
  only rang on its contact, and the wind goes on); speed and travel since then
  are integrated from the accelerometer, and the tension is released (T* = 0,
  the tension loop at full motor force) once travel plus speed times the
  stopping time reaches the mean error (or after ``coast_time``). The stopping
  time and the break-away force are learned per machine from each step the
  next mean reading saw. A break-away not seen by
  ``wind_max`` times the break-away force ends the step at zero tension.
  With a reading missing or replaced (``Measurement.complete`` false: no
  accelerometer, no drive encoder) there is no endgame: a correction under
  way ends at zero tension, and none starts until the readings are back.

A batch of machines runs one state machine each: the endgame is a compiled kernel
(:mod:`..model.jit`) on one machine's floats, looped over a batch's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.friction import FrictionParams
from ..model.jit import kernel
from ..model.measurement import Measurement
from ..model.ops import backend_for
from ..model.plant import BeltParams
from ..model.sensors import SpeedObserver
from ..params import param
from .feedforward import friction_feedforward
from .pid import PID, PIDGains
from .trajectory import Desired

MOVE, HOLD, WIND, COAST, RELEASE = range(5)   # the endgame's states, per machine


@dataclass(frozen=True)
class TwoMassParams:
    """The two-mass law; the names are the ROS parameters under ``two_mass.``."""

    drive_mass: float = param(
        1.0,
        'kg',
        'drive mass md of the model (motor and pulley reflected to the belt); '
        'the carriage is mass minus this',
        1e-4,
        1e4,
    )
    drive_damping: float = param(5.0, 'N s/m', 'drive viscous damping bd of the model', 0.0, 1e6)
    inner_bandwidth: float = param(
        60.0, 'Hz', 'bandwidth of the belt-tension loop on the drive mass', 1.0, 1e3
    )
    inner_damping: float = param(1.0, '', 'damping ratio of the belt-tension loop', 0.1, 5.0)
    drive_observer_bandwidth: float = param(
        150.0, 'Hz', 'bandwidth of the drive speed observer', 1.0, 1e4
    )
    outer_bandwidth: float = param(
        10.0, 'Hz', 'bandwidth of the carriage loop during a move', 0.1, 100.0
    )
    outer_damping: float = param(0.8, '', 'damping ratio of the carriage loop', 0.1, 5.0)
    breakaway_acceleration: float = param(
        0.08,
        'm/s^2',
        'carriage acceleration toward the target that, two '
        'samples in a row, is a break-away (well above the accelerometer '
        'noise)',
        1e-4,
        100.0,
    )
    window: float = param(
        0.015, 's', 'time over which the reading error is averaged before a correction', 1e-3, 1.0
    )
    settle_time: float = param(
        0.007, 's', 'quiet accelerometer time after which the carriage stands', 1e-3, 1.0
    )
    tolerance: float = param(
        2.5e-6, 'm', 'mean error beyond which the endgame corrects (half a count)', 0.0, 1e-3
    )
    wind_start: float = param(
        0.5, '', 'tension a correction starts from, as a share of the break-away force', 0.0, 1.0
    )
    wind_rate: float = param(
        400.0, 'N/s', 'rate at which the belt is wound up toward break-away', 1.0, 1e5
    )
    wind_max: float = param(
        1.6,
        '',
        'tension (share of the break-away force) at which a correction gives up',
        1.0,
        10.0,
    )
    coast_time: float = param(
        0.05,
        's',
        'longest the tension is held after a break-away before the release '
        '(a break-away the carriage did not follow)',
        1e-3,
        1.0,
    )
    stop_time: float = param(
        0.015, 's', 'initial stopping time after the release (learned per machine)', 1e-4, 0.05
    )
    learning_rate: float = param(
        0.5,
        '',
        'share of each step\'s measured stopping time and break-away force '
        'taken into the estimates',
        0.0,
        1.0,
    )


@kernel
def endgame(s, T, quiet, n, esum, mean, direction, count, speed, travel, aim, breakaway,
            release_speed, release_travel, stop_time, seen, t_move, e, a, at_rest, complete,
            breakaway_acceleration, settle, window, tolerance, wind_start, wind_rate, wind_max,
            coast, learning_rate, dt):
    """
    One sample of one machine's endgame state machine; its new state.

    State s (MOVE .. RELEASE), tension T* N, the counters (samples), the error sum m and mean
    error m, the correction's direction (+-1), speed m/s and travel m since the break-away, the
    aim m, the learned break-away force N and stopping time s, the speed and travel at the
    release, the tension N at a break-away the readings have yet to confirm; ``t_move`` the
    outer loop's tension N, ``e`` the reading error m, ``a`` the accelerometer m/s^2,
    ``at_rest`` whether the profile has ended, ``complete`` every reading there. A state
    entered in this sample runs its own part of it too.
    """
    calm = abs(a) < breakaway_acceleration
    # move: the outer loop owns the tension until the profile has ended and the carriage stands
    if s == MOVE:
        quiet = quiet + 1 if (at_rest and calm) else 0.0
        T = t_move
        if quiet > settle:   # (a correction the move cut short teaches nothing)
            s, T, quiet, n, esum, seen = HOLD, 0.0, 0.0, 0.0, 0.0, 0.0
    if not complete:   # no endgame without every reading: a correction under way lets go
        if s == WIND or s == COAST or s == RELEASE:
            s, T, quiet, seen = HOLD, 0.0, 0.0, 0.0
        if s == HOLD:
            n, esum = 0.0, 0.0
    # hold: average the reading; a mean error beyond the tolerance starts a correction
    if s == HOLD and complete:
        esum, n = esum + e, n + 1
        if n >= window:
            before, mean = mean, esum / max(n, 1.0)
            esum, n = 0.0, 0.0
            # the last correction, once the readings saw its step (the mean error before less
            # the mean after): the tension it broke away at, and its stopping time (the step
            # less the travel at the release, over the speed there). A ring of a heavy carriage
            # on its contact as the wind starts is no step (learned from, it had taken an 18.6
            # kg carriage's 13.4 N down to 5.7, below wind_max of which no correction broke it
            # away)
            step = before - mean
            if seen > 0 and abs(step) > tolerance:
                breakaway = breakaway + learning_rate * (seen - breakaway)
                if abs(release_speed) > 1e-5:
                    measured = min(max((step - release_travel) / release_speed, 0.0), 0.05)
                    stop_time = stop_time + learning_rate * (measured - stop_time)
            seen = 0.0
            if abs(mean) > tolerance:
                direction = 1.0 if mean > 0 else -1.0
                s, T = WIND, direction * wind_start * breakaway
                count, speed, travel = 0.0, 0.0, 0.0
    # wind: raise the tension until the accelerometer says the carriage broke away
    if s == WIND:
        T = T + direction * wind_rate * dt
        count = count + 1 if direction * a > breakaway_acceleration else 0.0
        speed = speed + a * dt if count > 0 else 0.0
        travel = travel + speed * dt if count > 0 else 0.0
        if count >= 2:
            aim, s, seen = mean, COAST, abs(T)
        elif abs(T) > wind_max * breakaway:   # gives up
            s, T, esum, n = HOLD, 0.0, 0.0, 0.0
    # coast: keep the tension until the predicted stop lies on the target
    if s == COAST:
        speed = speed + a * dt
        travel = travel + speed * dt
        count = count + 1   # samples since the break-away
        if direction * a < -breakaway_acceleration:
            # slowing under the held tension: the contact's ring, no break-away; wind on
            s, count, speed, travel, seen = WIND, 0.0, 0.0, 0.0, 0.0
        elif (direction * (travel + speed * stop_time) >= direction * aim
                or direction * speed < 0 or count > coast):
            s, T, quiet = RELEASE, 0.0, 0.0
            release_speed, release_travel = speed, travel
    # release: zero tension until the carriage stands (what the step was, the hold's readings
    # say: the accelerometer, sampled, misses the jump of the stick, and its integral then
    # drifts at that speed while the carriage stands)
    if s == RELEASE:
        quiet = quiet + 1 if calm else 0.0
        T = 0.0
        if quiet > settle:
            s, esum, n = HOLD, 0.0, 0.0
    return (s, T, quiet, n, esum, mean, direction, count, speed, travel, aim, breakaway,
            release_speed, release_travel, stop_time, seen)


@kernel
def endgame_batch(s, T, quiet, n, esum, mean, direction, count, speed, travel, aim, breakaway,
                  release_speed, release_travel, stop_time, seen, t_move, e, a, at_rest,
                  complete, breakaway_acceleration, settle, window, tolerance, wind_start,
                  wind_rate, wind_max, coast, learning_rate, dt):
    """Run :func:`endgame` for each machine of a batch, its state arrays updated in place."""
    for i in range(s.size):
        (s[i], T[i], quiet[i], n[i], esum[i], mean[i], direction[i], count[i], speed[i],
         travel[i], aim[i], breakaway[i], release_speed[i], release_travel[i], stop_time[i],
         seen[i]) = (
            endgame(s[i], T[i], quiet[i], n[i], esum[i], mean[i], direction[i], count[i],
                    speed[i], travel[i], aim[i], breakaway[i], release_speed[i],
                    release_travel[i], stop_time[i], seen[i], t_move[i], e[i], a[i],
                    at_rest[i], complete, breakaway_acceleration, settle, window, tolerance,
                    wind_start, wind_rate, wind_max, coast, learning_rate, dt))


class TwoMass:
    """
    One ``step()`` per sample.

    The motor force (N) that puts the carriage on target through the belt.
    """

    def __init__(
        self,
        p: TwoMassParams,
        friction: FrictionParams,
        belt: BeltParams,
        gains: PIDGains,
        smooth_velocity: float,
        mass: float,
        dt: float,
        effort_limit: float,
    ):
        self.dt = dt
        self.observer = SpeedObserver(dt, p.drive_observer_bandwidth)
        self.outer = PID(gains, dt, effort_limit)
        self.configure(p, friction, belt, gains, smooth_velocity, mass, effort_limit)
        self.reset()

    def configure(
        self,
        p: TwoMassParams,
        friction: FrictionParams,
        belt: BeltParams,
        gains: PIDGains,
        smooth_velocity: float,
        mass: float,
        effort_limit: float,
    ) -> None:
        """Take new parameters between samples; the learned estimates carry over."""
        self.p, self.friction, self.belt, self.limit = p, friction, belt, effort_limit
        self.smooth_velocity = smooth_velocity
        self.carriage_mass = max(mass - p.drive_mass, 1e-3)
        w_in, w_out = 2.0 * math.pi * p.inner_bandwidth, 2.0 * math.pi * p.outer_bandwidth
        self.kp_in, self.kd_in = (
            p.drive_mass * w_in**2,
            2.0 * p.inner_damping * w_in * p.drive_mass,
        )
        self.outer.configure(PIDGains(kp=self.carriage_mass * w_out ** 2, ki=0.0,
                                      kd=2.0 * p.outer_damping * w_out * self.carriage_mass,
                                      derivative_cutoff=gains.derivative_cutoff), effort_limit)
        self.observer.set_bandwidth(p.drive_observer_bandwidth)
        self.window = max(1, round(p.window / self.dt))
        self.settle = max(1, round(p.settle_time / self.dt))
        self.coast = max(1, round(p.coast_time / self.dt))
        # the endgame kernel's settings, after its state and readings
        self.endgame_constants = (p.breakaway_acceleration, self.settle, self.window, p.tolerance,
                                  p.wind_start, p.wind_rate, p.wind_max, self.coast,
                                  p.learning_rate, self.dt)

    def reset(self) -> None:
        """
        Start afresh (a new law takes over).

        The learned stopping time and break-away force stay.
        """
        self.outer.reset()
        self.observer.reset()
        self.u = 0.0                    # motor force of the last sample, N
        self.state = np.asarray(MOVE)
        self.tension = 0.0              # T*, N
        self.quiet = self.n = 0         # samples
        self.error_sum = self.mean = self.direction = 0.0
        self.count = 0                  # accelerometer samples above the break-away level in a row
        self.speed = self.travel = self.aim = self.release_speed = self.release_travel = 0.0
        self.seen = 0.0                 # the tension at a break-away not yet confirmed, N
        if not hasattr(self, 'stop_time'):
            self.stop_time, self.breakaway = self.p.stop_time, self.friction.static

    def set_reference(self) -> None:
        """Start a new move: every machine back to the move state."""
        self.state = np.zeros_like(self.state)

    def _tension_loop(self, meas: Measurement, tension, drive_speed, acceleration, velocity):
        """
        Motor force (N) that holds the belt stretch at tension / k.

        The drive moves as asked.
        """
        b = self.belt
        pull = b.stiffness * (meas.drive_position - meas.position) + b.damping * (
            drive_speed - meas.velocity
        )
        stretch = meas.position + tension / b.stiffness - meas.drive_position
        return (pull + self.p.drive_damping * drive_speed + self.p.drive_mass * acceleration
                + self.kp_in * stretch + self.kd_in * (velocity - drive_speed))

    def _drive_speed(self, meas: Measurement):
        """
        Drive speed (m/s).

        The encoder observer, driven by the drive's acceleration from the known force.
        """
        obs, b, p = self.observer, self.belt, self.p
        if obs.x is None:
            obs.reset(meas.drive_position)
            self.carriage_before = (meas.position, meas.velocity)
        # the belt's pull over the last sample, from its start: the estimate and the carriage
        # reading of one instant (the carriage read a sample later skews it by k v dt, 9 N at
        # 50 mm/s on a 190 kN/m belt, and the drive speed by half the carriage's)
        x, v = self.carriage_before
        self.carriage_before = (meas.position, meas.velocity)
        pull = b.stiffness * (obs.x - x) + b.damping * (obs.v - v)
        return obs.update(
            meas.drive_position, (self.u - pull - p.drive_damping * obs.v) / p.drive_mass
        )

    def step(self, des: Desired, target, meas: Measurement):
        """
        Motor force (N) for this sample, toward ``target`` (m).

        Along the desired motion ``des``.
        """
        vd = self._drive_speed(meas)
        ff = (friction_feedforward(self.friction, des, self.smooth_velocity)
              + self.carriage_mass * des.acceleration)
        t_move = self.outer.step(des, meas, ff)
        e = target - meas.position
        at_rest = ((np.abs(des.velocity) < 1e-12) & (np.abs(des.acceleration) < 1e-12)
                   & (np.abs(des.position - target) < 1e-12))
        state = (self.state, self.tension, self.quiet, self.n, self.error_sum, self.mean,
                 self.direction, self.count, self.speed, self.travel, self.aim, self.breakaway,
                 self.release_speed, self.release_travel, self.stop_time, self.seen)
        const = self.endgame_constants
        complete = bool(meas.complete)
        if np.ndim(e) == 0 and np.ndim(self.state) == 0:   # one machine: the kernel on floats
            state = endgame(int(self.state), *map(float, state[1:]), float(t_move), float(e),
                            float(meas.acceleration), bool(at_rest), complete, *const)
        else:   # a batch: the same kernel, machine by machine
            shape = np.broadcast_shapes(np.shape(e), np.shape(t_move), np.shape(meas.acceleration),
                                        *map(np.shape, state))

            def flat(x, dtype=float):
                return np.array(np.broadcast_to(x, shape), dtype=dtype).reshape(-1)
            cols = [flat(state[0], np.int64)] + [flat(x) for x in state[1:]]
            endgame_batch(*cols, flat(t_move), flat(e), flat(meas.acceleration),
                          flat(at_rest, bool), complete, *const)
            state = [c.reshape(shape) for c in cols]
        (s, T, self.quiet, self.n, self.error_sum, self.mean, self.direction, self.count,
         self.speed, self.travel, self.aim, self.breakaway, self.release_speed,
         self.release_travel, self.stop_time, self.seen) = state
        self.state, self.tension = s, T

        moving = s == MOVE
        u = self._tension_loop(meas, T, vd, np.where(moving, des.acceleration, 0.0),
                               np.where(moving, des.velocity, 0.0))
        u = backend_for(u).clip(u, -self.limit, self.limit)
        self.u = u if np.ndim(u) else float(u)
        return self.u
