"""
The identification experiment suite as one discrete-time schedule (no ROS).

:class:`ExperimentSuite` decides, one sample at a time, the carriage actuator
force and the drive speed of the paper's "sets of simple experiments", on a
rig whose drive is a velocity source and whose actuator acts on the carriage
(the default rig):

1. ``breakaway``: drive at rest, the carriage force ramped slowly in each
   direction until the carriage slips (static friction Fs), then held while it slips on the
   belt and sticks again (a transient through the Stribeck curve, to which vs is fitted);
2. ``presliding``: drive at rest, a small force square wave that never breaks
   the contact (at most a tenth of the break-away force), about the force that
   unloads the belt the ramps left stretched;
   the accelerometer rings at the bristle frequency sqrt(sigma0/m);
3. ``mass``: a sinusoidal speed about a sliding mean (inertia from force against
   acceleration, desired and measured); where its own mass estimate is not
   precise enough (a light carriage on a stiff belt), a second run sized from
   that estimate follows;
4. ``staircase``: drive and carriage together at a staircase of constant
   speeds in both directions (each lowered to spread its transducer counts
   over the samples), the carriage held on the profile by a PID whose speed
   gain is sized from the mass estimate (the friction-velocity map and, from
   the traverse, its position dependence).

The drive follows the desired carriage speed, so the belt keeps its stretch
and its pull ``k (xd - x) + c1 (vd - v)`` stays small and known. The
estimators in :mod:`.detection` need none of these labels: they find the
experiments in the data, so a bag of this run gives the same result.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ..control.pid import PID, PIDGains
from ..control.trajectory import Desired
from ..model.measurement import Measurement
from ..model.ops import SCALAR
from ..params import check, param
from ..rig.config import RigConfig
from ..rig.sim import SimRig
from .data import ExperimentData, ExperimentRecorder, Knowns
from .estimators import MassFit, estimate_mass
from .rig_facts import SETS


def _libm(fn, x: np.ndarray) -> np.ndarray:
    """
    Return ``fn`` (a function of :mod:`math`) of each element of ``x``: the C library's result.

    numpy's own sin and cos take a CPU's SIMD path (AVX-512 or not), whose results differ in the
    last bit from one CPU to the next; the C library's do not, so the suite commands the same
    forces on every x86-64 machine (its pin is a hash of every sample).
    """
    return np.fromiter(map(fn, x), float, len(x))


GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0   # 0.618..., the fraction worst approximated by ratios


def spread_speed(speed: float, count: float, dt: float) -> float:
    """
    Return the fastest speed up to ``speed`` (m/s) whose count pattern spreads over a count.

    A steady step at a speed of a simple ratio of counts per sample (``count`` m, sample period
    ``dt`` s) reads the same few quantisation errors over and over, and their mean does not average
    out: 15.54 counts a sample, near 31/2, left a 1.4 um bias in the belt's stretch, a friction
    error of 33 mN on a 74 kN/m belt. The speed returned advances n + 1/(m + 0.618...) counts a
    sample (n >= 0, m >= 1: a continued fraction ending in ones, the slowest to repeat), so the
    errors of a step fall evenly over the count and their mean shrinks as the step lengthens.
    """
    if count <= 0 or speed <= 0:
        return speed
    advance = speed * dt / count
    whole = math.floor(advance)
    part = advance - whole
    if part * (1.0 + GOLDEN) < 1e-9:   # on a whole count: the next pattern below it
        whole, part = whole - 1, 1.0
    if whole < 0:
        return speed
    m = max(1, math.ceil(1.0 / part - GOLDEN - 1e-12))
    return (whole + 1.0 / (m + GOLDEN)) * count / dt


@dataclass(frozen=True)
class ExperimentParams:
    """The suite's settings; the names are the ROS parameters under ``experiment.``."""

    max_effort: float = param(
        30.0, 'N', 'largest actuator force an experiment may command', 0.1, 1e4
    )
    max_speed: float = param(
        0.1, 'm/s', 'abort when the carriage moves faster than this', 1e-5, 10.0
    )
    travel: float = param(
        0.15,
        'm',
        'abort when the carriage leaves its start position by more than this',
        1e-4,
        10.0,
    )
    settle: float = param(0.3, 's', 'rest between experiments', 0.0, 10.0)
    ramp_rate: float = param(4.0, 'N/s', 'rise of the break-away force ramp', 1e-3, 1e3)
    breakaway_distance: float = param(
        1.5e-5,
        'm',
        'a move this far (3 counts) within breakaway_window, or twice this far from the start '
        'of the ramp, is break-away',
        1e-9,
        1e-2,
    )
    breakaway_window: float = param(
        0.02, 's', 'time in which the break-away move must happen', 1e-3, 1.0
    )
    breakaway_hold: float = param(
        0.2, 's',
        'carriage set: the break-away force held this long after the slip, while the carriage '
        'slips on the belt and sticks (released early should it pass half of max_speed); 0 '
        'releases it at once', 0.0, 10.0)
    presliding_amplitude: float = param(
        1.0,
        'N',
        'half the peak-to-peak of the pre-sliding square wave '
        '(at most a tenth of the break-away force the ramps meet)',
        1e-3,
        1e3,
    )
    presliding_period: float = param(
        0.05, 's', 'period of the pre-sliding square wave', 1e-3, 10.0
    )
    presliding_duration: float = param(1.0, 's', 'length of the pre-sliding experiment', 0.0, 60.0)
    # each staircase speed is lowered to the nearest that spreads its transducer counts over the
    # samples (spread_speed): by less than one count a sample; the default speeds by 0.3-16 %
    speed_min: float = param(
        7e-4, 'm/s', 'slowest speed of the staircase (each lowered to spread its counts)',
        1e-7, 10.0)
    speed_max: float = param(
        0.0777, 'm/s', 'fastest speed of the staircase (each lowered to spread its counts)',
        1e-6, 10.0)
    speed_steps: int = param(10, '', 'speeds of the staircase per direction (log-spaced)', 0, 100)
    step_distance: float = param(
        0.01, 'm', 'travel per staircase step, within step_min_time..step_max_time', 1e-5, 1.0
    )
    step_min_time: float = param(0.45, 's', 'shortest staircase step', 0.05, 60.0)
    step_max_time: float = param(2.0, 's', 'longest staircase step', 0.05, 600.0)
    # The tracking of the staircase and the inertia experiment closes through the topics, two
    # processes, so on a busy machine its commands come some ms late. The default is a velocity
    # loop: kd damps the belt mode (omega0 = sqrt(k/m) = 63 rad/s on the default rig) and a slow
    # integral keeps the carriage on the profile. Delayed velocity feedback damps that mode until
    # the delay nears a quarter of its period (25 ms): with every command 20 ms late the suite
    # still slides steadily at 12 of its 20 speeds (16 in lockstep). A stiff loop (1.5e5 N/m, 1.5e6
    # N/(m s), 1500 N s/m) holds 18 in lockstep and rejects friction ripple, but loses its phase
    # margin at 3 ms: 5 ms left no speed.
    tracking_kp: float = param(
        0.0,
        'N/m',
        'position gain of the tracking loop (stiff loops need a prompt '
        'loop: lockstep or a quiet machine)',
        0.0,
        1e9,
    )
    tracking_ki: float = param(3e4, 'N/(m s)', 'integral gain of the tracking loop', 0.0, 1e12)
    tracking_kd: float = param(
        150.0, 'N s/m',
        'speed gain of the tracking loop (damping added to the belt; at least 30 rad/s times the '
        'estimated mass, less the belt damping)', 0.0, 1e7
    )
    mass_speed: float = param(0.025, 'm/s', 'mean speed of the inertia experiment', 0.0, 10.0)
    mass_amplitude: float = param(
        0.015, 'm/s', 'speed amplitude of the inertia experiment (below mass_speed)', 0.0, 10.0
    )
    mass_frequency: float = param(3.0, 'Hz', 'frequency of the inertia experiment', 0.01, 100.0)
    mass_duration: float = param(2.0, 's', 'length of the inertia experiment', 0.0, 60.0)
    set: str = param(
        'auto', '',
        'which experiments: carriage (an actuator on the carriage, the drive a speed source), '
        "motor (the motor on the drive the only actuator, the paper's rig), or auto, chosen "
        "from the rig's own parameters", choices=SETS)
    # through the motor (identification.motor_suite): the rig's only actuator drives the belt
    resonance_share: float = param(
        0.15, '',
        'motor set: amplitude of the random-step motor force with the carriage stuck, as a share '
        'of the smaller break-away force (the belt force peaks at three times it at most)',
        1e-3, 0.3)
    resonance_duration: float = param(
        2.0, 's', 'motor set: length of the excitation with the carriage stuck', 0.1, 60.0)
    perturbation_share: float = param(
        0.3, '',
        'motor set: random-step motor force added to the inertia run, as a share of the smaller '
        'break-away force (it rings the drive and the carriage against each other), at most '
        'what swings the drive on the belt by half the run\'s slowest speed', 0.0, 2.0)
    drive_bandwidth: float = param(
        20.0, 'Hz', 'motor set: bandwidth of the drive servo that carries the inertia run',
        1.0, 200.0)

    def validate(self) -> 'ExperimentParams':
        check(self, 'experiment.')
        if self.speed_min > self.speed_max:
            raise ValueError(
                f'experiment.speed_min ({self.speed_min}) must not exceed experiment.speed_max '
                f'({self.speed_max})'
            )
        if self.mass_amplitude >= self.mass_speed > 0:
            raise ValueError(
                'experiment.mass_amplitude must stay below experiment.mass_speed, so the carriage '
                'slides one way throughout the inertia experiment'
            )
        if max(self.speed_max, self.mass_speed + self.mass_amplitude) > self.max_speed:
            raise ValueError(
                'the staircase or the inertia experiment exceeds experiment.max_speed'
            )
        if self.step_min_time > self.step_max_time:
            raise ValueError('experiment.step_min_time must not exceed experiment.step_max_time')
        return self

    def speeds(self) -> np.ndarray:
        """Return the staircase speeds of one direction, m/s (log-spaced, slowest first)."""
        return (
            np.geomspace(self.speed_min, self.speed_max, self.speed_steps)
            if self.speed_steps
            else np.zeros(0)
        )

    def step_time(self, speed: float) -> float:
        """Length of the staircase step at ``speed`` (m/s), s."""
        return float(np.clip(self.step_distance / speed, self.step_min_time, self.step_max_time))

    def duration(self, dt: float) -> float:
        """
        Return an upper bound of the suite's length in s.

        The break-away ramps end when the carriage moves.
        """
        ramps = 2 * (self.max_effort / self.ramp_rate + self.breakaway_hold + 2 * self.settle)
        stairs = 2 * sum(self.step_time(v) + 0.1 for v in self.speeds())
        return (
            6 * self.settle
            + ramps
            + self.presliding_duration
            + 2 * (self.mass_duration + 0.4)   # a second, sized inertia run where it needs one
            + stairs
            + 10 * dt
        )


@dataclass
class Command:
    """What the suite asks of the rig for the next period."""

    effort: float = 0.0           # carriage actuator force, N
    drive_velocity: float = 0.0   # drive speed, m/s
    desired: Desired = field(default_factory=Desired)
    phase: str = 'idle'


# a move of this many breakaway_distance from the start of a ramp is a break-away too (stiff belts)
FAR = 2.0
# the share of max_speed at which the break-away force held after the slip is let go: a soft belt
# with a large drop from Fs to Fc slips at about (Fs - Fc) / sqrt(k m), up to 0.24 m/s across the
# identification study's population, and the hold must not trip the suite's own limit
HOLD_RELEASE = 0.5
# relative standard error of the mass that the inertia experiment aims for: a run whose first
# estimate is less precise is followed by a second one with its acceleration scaled up to match
# (2.4 kg on a 108 kN/m belt: 1.2 % at the default 15 mm/s and 3 Hz, 0.6 % at 30 mm/s, 0.4 % at
# 30 mm/s and 5 Hz; a higher frequency alone brought little, 1.4 % at 7.8 Hz)
MASS_PRECISION = 0.005
# the pre-sliding wave's amplitude at most this share of the break-away force the ramps met: the
# bristles' deflection is then a tenth of its most, where the LuGre contact is nearly the linear
# spring the ring fit takes it for (1 N on Fs 2.4 N gave sigma0 -24 %, sigma1 +99 %; 0.24 N gave
# -2 % and +24 %)
PRESLIDING_SHARE = 0.1
MASS_SPEED_SHARE = 0.8    # a sized inertia run's peak speed stays below this share of max_speed,
MASS_BELT_SHARE = 0.15    # its frequency below this share of the belt resonance,
MASS_EFFORT_SHARE = 0.5   # its inertia force below this share of max_effort less friction,
MASS_TRAVEL_SHARE = 0.8   # and its travel below this share of what experiment.travel leaves
# rad/s: least speed bandwidth (tracking_kd + belt damping) / m of the staircase's tracking loop;
# the default rig has 42, and 14.4 kg on a 5.7 kN/m belt with 10 slid steadily at none of the 20
# speeds (at 30, at 12 of 20)
TRACKING_BANDWIDTH = 30.0


class ExperimentAborted(RuntimeError):
    """An experiment cannot go on; the suite commands zero force from then on."""


class Schedule:
    """
    A suite of experiments stepped once per sample: ``step(measurement)`` returns the Command.

    The common part of the two suites (:class:`ExperimentSuite`, and through the motor
    :class:`~.motor_suite.MotorSuite`): the plan is a generator of one :class:`Command` per
    sample (``_suite()``); ``done`` turns True at its end; ``aborted`` holds the reason when a
    limit stopped it (force and drive speed zero from then on). Every command's force is kept
    within ``limit``, N.
    """

    def __init__(self, params: ExperimentParams, dt: float, knowns: Knowns = Knowns()):
        self.params = params.validate()
        self.dt, self.knowns = dt, knowns
        self.limit = params.max_effort
        self.sized: dict[str, object] = {}   # what the suite sized from its estimates, for the log
        self.done = False
        self.aborted: str | None = None
        self.phase = 'idle'
        self.start: float | None = None
        self._meas = Measurement()

    def _stop(self, meas: Measurement) -> str | None:
        """Why the experiments must stop at this sample, or None: the travel and the speed."""
        p = self.params
        if abs(meas.position - self.start) > p.travel:
            return f'the carriage left its start by more than experiment.travel = {p.travel:g} m'
        if abs(meas.velocity) > p.max_speed:
            return f'the carriage ran faster than experiment.max_speed = {p.max_speed:g} m/s'
        return None

    def step(self, meas: Measurement) -> Command:
        if self.start is None:
            self.start = meas.position
            self._plan = self._suite()
        self._meas = meas
        if self.done:
            return Command(phase=self.phase)
        why = self._stop(meas)
        if why:
            return self._abort(why)
        try:
            cmd = next(self._plan)
        except StopIteration:
            self.done, self.phase = True, 'done'
            return Command(phase='done')
        except ExperimentAborted as e:
            return self._abort(str(e))
        cmd.effort = SCALAR.clip(float(cmd.effort), -self.limit, self.limit)
        self.phase = cmd.phase
        return cmd

    def _abort(self, reason: str) -> Command:
        self.done, self.aborted, self.phase = True, reason, 'aborted'
        return Command(phase='aborted')

    def _samples(self, duration: float) -> range:
        return range(int(round(duration / self.dt)))

    def _rest(self, duration: float):
        for _ in self._samples(duration):
            yield Command(phase='rest')

    def _ramp_to_slip(self, sign: float, limit: float, refused: str):
        """
        Ramp the force ``sign``-wards at ``experiment.ramp_rate`` until the carriage slips.

        A slip is a move of ``breakaway_distance`` within ``breakaway_window``, or ``FAR`` times
        that from where the ramp began; return the force (N) it slipped at. Past ``limit`` (N):
        ExperimentAborted with ``refused``.
        """
        p = self.params
        window = max(1, int(round(p.breakaway_window / self.dt)))
        recent, start, u = [self._meas.position], self._meas.position, 0.0
        reach = p.breakaway_distance * (1 - 1e-6)
        while (sign * (self._meas.position - recent[0]) < reach
               and sign * (self._meas.position - start) < FAR * reach):
            u += sign * p.ramp_rate * self.dt
            if abs(u) > limit:
                raise ExperimentAborted(refused)
            yield Command(effort=u, phase='breakaway')
            recent = (recent + [self._meas.position])[-window:]
        return u

    def _ramp(self, v0: float, v1: float, duration: float) -> np.ndarray:
        """Speeds from v0 to v1 (m/s) along a half cosine: no step in the desired acceleration."""
        n = max(1, int(round(duration / self.dt)))
        s = np.arange(1, n + 1) / n
        return v0 + (v1 - v0) * 0.5 * (1.0 - _libm(math.cos, math.pi * s))

    def _suite(self):
        raise NotImplementedError


class ExperimentSuite(Schedule):
    """
    The carriage set, stepped once per sample: ``step(measurement)`` returns the :class:`Command`.

    ``done`` turns True at the end; ``aborted`` holds the reason when a safety
    limit stopped it (force and drive speed zero from then on).
    """

    def __init__(self, params: ExperimentParams, dt: float, knowns: Knowns = Knowns()):
        """
        Schedule ``params`` at the sample period ``dt`` (s).

        ``knowns``: the belt (from its data sheet) and the transducer count; the pre-sliding wave
        takes the belt's pull off the contact, and a second inertia run and the tracking loop are
        sized with the belt's resonance and damping.
        """
        super().__init__(params, dt, knowns)
        self.pid = self._tracking(params.tracking_kd)
        self.breakaway = math.inf   # N: the least ramp force at which the carriage broke away

    def describe_sizing(self) -> str:
        """Say what the suite sized from its estimates (wave, second inertia run, tracking kd)."""
        parts = []
        if 'inertia' in self.sized:
            f, amplitude, mean, duration = self.sized['inertia']
            parts.append(f'a second inertia run at {f:.3g} Hz, {mean * 1e3:.3g} +- '
                         f'{amplitude * 1e3:.3g} mm/s for {duration:.3g} s')
        if 'presliding_amplitude' in self.sized:
            parts.append(f'the pre-sliding wave +- {self.sized["presliding_amplitude"]:.3g} N')
        if 'tracking_kd' in self.sized:
            parts.append(f'tracking_kd {self.sized["tracking_kd"]:.4g} N s/m')
        return ', '.join(parts)

    # --- the experiments, as generators yielding one Command per sample ------------------
    def _tracking(self, kd: float) -> PID:
        """Return the tracking loop of the staircase and the inertia runs with speed gain kd."""
        p = self.params
        gains = PIDGains(kp=p.tracking_kp, ki=p.tracking_ki, kd=kd, deadband=0.0,
                         reset_on_crossing=False, deadband_release=0.0)
        return PID(gains, self.dt, p.max_effort)

    def _suite(self):
        p = self.params
        yield from self._rest(p.settle)
        for sign in (1.0, -1.0):
            yield from self._breakaway(sign)
            yield from self._rest(p.settle)
        yield from self._presliding()
        yield from self._rest(p.settle)
        mass = yield from self._mass(-1.0)
        yield from self._rest(p.settle)
        self._size_tracking(mass)
        yield from self._staircase(1.0)
        yield from self._rest(p.settle)
        yield from self._staircase(-1.0)
        yield from self._rest(p.settle)

    def _size_tracking(self, mass: MassFit | None) -> None:
        """
        Raise the tracking loop's speed gain to ``TRACKING_BANDWIDTH`` at the estimated mass.

        The belt's damping counts towards it. A heavy carriage on a soft belt needs more than the
        default (sized for 5 kg).
        """
        if mass is None or not mass.mass > 0:
            return
        kd = TRACKING_BANDWIDTH * mass.mass - self.knowns.belt_damping
        if kd > self.params.tracking_kd:
            self.pid = self._tracking(kd)
            self.sized['tracking_kd'] = kd

    def _breakaway(self, sign: float):
        """
        Ramp the force until the carriage slips, hold it for ``breakaway_hold``, relax the belt.

        A slip is a move of ``breakaway_distance`` its way within
        ``breakaway_window``, or of ``FAR`` times that from where the ramp
        started. Mostly the fast move: under a force below break-away a LuGre
        contact creeps, and a reading on a count boundary flickers by a count.
        But a stiff belt takes up the slip (the friction drop over k is under a
        count) and the carriage then follows the force slowly, k counts per N:
        with 166 kN/m and Fs 3.5 N no fast move came below 30 N; the far move
        came at 5.9 N, with the pull net of the belt at Fs.
        """
        p = self.params
        u = yield from self._ramp_to_slip(
            sign, p.max_effort, f'no break-away below experiment.max_effort = {p.max_effort:g} N')
        self.breakaway = min(self.breakaway, abs(u))
        if p.breakaway_hold <= 0:
            return
        for _ in self._samples(p.breakaway_hold):
            if abs(self._meas.velocity) > HOLD_RELEASE * p.max_speed:
                break
            yield Command(effort=u, phase='breakaway')
        # the slip left the belt stretched: its pull would load the contact of the next ramp and
        # the pre-sliding wave. The drive takes it up, at one speed over the settle time, while
        # the carriage stays stuck under a pull that only falls (below the drop Fs - Fc twice)
        m = self._meas
        n = max(1, len(self._samples(p.settle)))
        speed = (m.position - m.drive_position) / (n * self.dt)
        for _ in range(n):
            yield Command(drive_velocity=speed, phase='breakaway')

    def _presliding(self):
        """
        Square-wave the force about the one that cancels the belt's pull on the carriage.

        After the break-away ramps friction holds the belt stretched, and its pull added to the
        wave's: on a 178 kN/m belt it was 1.8 N, and with the wave's 1 N the contact (Fs 3.2 N)
        slipped.
        """
        p = self.params
        m = self._meas
        centre = -self.knowns.belt_stiffness * (m.drive_position - m.position)
        amplitude = min(p.presliding_amplitude, PRESLIDING_SHARE * self.breakaway)
        if amplitude < p.presliding_amplitude:
            self.sized['presliding_amplitude'] = amplitude
        half = max(1, int(round(p.presliding_period / (2 * self.dt))))
        for k in self._samples(p.presliding_duration):
            sign = 1.0 if (k // half) % 2 == 0 else -1.0
            yield Command(effort=centre + sign * amplitude, phase='presliding')

    def _track(self, speeds, phase: str):
        """
        Carriage on the integrated speed profile ``speeds`` (m/s per sample).

        The drive moves along with it.
        """
        self.pid.reset()
        x = self._meas.position
        previous = 0.0
        for v in speeds:
            x += v * self.dt
            des = Desired(x, v, (v - previous) / self.dt)
            previous = v
            yield Command(
                effort=float(self.pid.step(des, self._meas)),
                drive_velocity=v,
                desired=des,
                phase=phase,
            )

    def _staircase(self, sign: float):
        pieces, v = [], 0.0
        count = self.knowns.resolution
        for speed in (spread_speed(v, count, self.dt) for v in self.params.speeds()):
            pieces += [self._ramp(v, sign * speed, 0.1),
                       np.full(int(round(self.params.step_time(speed) / self.dt)), sign * speed)]
            v = sign * speed
        pieces.append(self._ramp(v, 0.0, 0.1))
        yield from self._track(np.concatenate(pieces), 'staircase')

    def _mass(self, sign: float):
        """
        Run the inertia experiment, and a second run sized from its mass estimate if needed.

        Returns the more precise of their mass estimates (None when none fits).
        """
        p = self.params
        if p.mass_duration <= 0:
            return None
        first = yield from self._inertia_run(
            sign, p.mass_frequency, p.mass_amplitude, p.mass_speed, p.mass_duration
        )
        sized = self._sized_inertia(first, sign)
        if sized is None:
            return first
        self.sized['inertia'] = sized
        yield from self._rest(p.settle)
        second = yield from self._inertia_run(sign, *sized)
        return min((f for f in (first, second) if f is not None),
                   key=lambda f: f.stderr / f.mass if f.mass > 0 else math.inf)

    def _inertia_run(self, sign: float, frequency: float, amplitude: float, mean: float,
                     duration: float):
        """
        Track ``sign`` (mean + amplitude sin(2 pi frequency t)) (m/s, Hz) for ``duration`` s.

        Returns the mass fitted to the run (force against the accelerometer), None if none fits.
        """
        t = np.arange(1, int(round(duration / self.dt)) + 1) * self.dt
        wave = sign * (mean + amplitude * _libm(math.sin, 2 * math.pi * frequency * t))
        ramp = int(round(0.2 / self.dt))
        speeds = np.concatenate(
            [self._ramp(0.0, wave[0], 0.2), wave, self._ramp(wave[-1], 0.0, 0.2)]
        )
        kn, rows = self.knowns, []
        for cmd in self._track(speeds, 'mass'):
            yield cmd
            m = self._meas   # the sample that ends the period over which cmd acted
            pull = cmd.effort + kn.belt_force(m.position, m.velocity, m.drive_position,
                                              m.drive_velocity)
            rows.append((pull, m.acceleration, cmd.desired.acceleration, m.velocity))
        pull, measured, desired, v = np.array(rows[ramp:ramp + t.size]).T
        try:   # without an accelerometer, against the desired acceleration
            return estimate_mass(pull, measured if np.all(np.isfinite(measured)) else desired, v)
        except (ValueError, np.linalg.LinAlgError):
            return None

    def release_speed(self, mass: float, sliding: float) -> float:
        """
        Return the speed (m/s) a break-away from stiction adds through the belt.

        The belt holds the excess of the break-away force over the sliding friction ``sliding``
        (N) as 0.5 dF^2 / k, which the carriage of ``mass`` (kg) takes up as 0.5 m dv^2: dv =
        dF / sqrt(k m). On a 5.1 kg carriage on 7 kN/m (Fs 42 N, Fc 36 N) it is 32 mm/s, and a
        second inertia run sized to 67 mm/s without it reached the 0.1 m/s limit. No belt: 0.
        """
        k = self.knowns.belt_stiffness
        excess = self.breakaway - sliding
        if not (k > 0 and mass > 0 and math.isfinite(excess)) or excess <= 0:
            return 0.0
        return excess / math.sqrt(k * mass)

    def _sized_inertia(self, first: MassFit | None, sign: float) -> tuple | None:
        """
        Return (frequency Hz, amplitude m/s, mean m/s, duration s) of a second inertia run.

        None when the first's relative standard error is ``MASS_PRECISION`` or less; else its
        acceleration is scaled by their ratio (the error falls as the acceleration rises). The
        speeds rise first (mean and amplitude alike, up to ``MASS_SPEED_SHARE`` of
        ``max_speed``), then the frequency (up to ``MASS_BELT_SHARE`` of the belt resonance at
        the first mass estimate), within ``max_effort`` and the travel left that way (the
        staircase after it goes the other way first and comes back). None as well when that
        leaves less than half a run, or when the first had no mean speed or no oscillation to
        scale (``mass_speed`` or ``mass_amplitude`` 0).
        """
        p, kn = self.params, self.knowns
        if first is None or not first.mass > 0 or not (p.mass_speed > 0 and p.mass_amplitude > 0):
            return None
        precision = first.stderr / first.mass
        if precision <= MASS_PRECISION:
            return None
        room = MASS_EFFORT_SHARE * (p.max_effort - abs(first.offset)) / first.mass   # m/s^2
        gain = min(precision / MASS_PRECISION,
                   room / (2 * math.pi * p.mass_frequency * p.mass_amplitude))
        if gain <= 1.0:   # no force to spare for more acceleration
            return None
        # the run starts from rest: the carriage sticks while the drive goes on and stretches
        # the belt, and breaks away with the excess of break-away over sliding friction stored
        # in it, which it gives up as speed over the profile's (m/s)
        release = self.release_speed(first.mass, abs(first.offset))
        top = (MASS_SPEED_SHARE * p.max_speed - release) / (p.mass_speed + p.mass_amplitude)
        if top <= 1.0:   # no speed to spare above the first run's
            return None
        scale = float(np.clip(gain, 1.0, top))
        belt = (MASS_BELT_SHARE * math.sqrt(kn.belt_stiffness / first.mass) / (2 * math.pi)
                if kn.belt_stiffness > 0 else 0.05 / self.dt)   # Hz
        frequency = p.mass_frequency * float(np.clip(gain / scale, 1.0,
                                                     max(1.0, belt / p.mass_frequency)))
        mean = scale * p.mass_speed
        ahead = p.travel - sign * (self._meas.position - self.start)   # m left that way
        duration = min(p.mass_duration, (MASS_TRAVEL_SHARE * ahead - 0.2 * mean) / mean)
        if duration < 0.5 * p.mass_duration:
            return None
        return frequency, scale * p.mass_amplitude, mean, duration


def simulate_suite(rig: RigConfig, params: ExperimentParams = ExperimentParams(),
                   delay: int = 0) -> tuple[ExperimentData, str]:
    """
    Run the suite on the simulated rig without ROS, timed as ``rig_node`` in lockstep.

    ``delay``: samples by which each command comes later than in lockstep (a
    loop through the topics on a busy machine; 0: the answer to a sample acts
    over the next period). Returns the samples as the topics would carry them
    and the suite's end (``'done'`` or the reason it aborted).
    """
    sim = SimRig(rig)
    suite = ExperimentSuite(params, rig.dt, Knowns(rig.belt.stiffness, rig.belt.damping,
                                                   rig.sensor.position_resolution))
    rows = ExperimentRecorder()
    # commands on their way, oldest first
    pending = deque([Command()] * (delay + 1), maxlen=delay + 1)
    k = 0
    while not suite.done:
        now = k * rig.dt
        cmd = pending[0]
        sim.command(cmd.effort, now)
        s = sim.step(cmd.drive_velocity, now)
        answer = suite.step(s.measurement())
        pending.append(answer)
        rows.add(s, answer.desired.acceleration)
        k += 1
    return rows.data(), suite.aborted or 'done'
