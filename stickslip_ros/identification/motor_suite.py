"""
The identification experiments through the motor alone, as one discrete-time schedule (no ROS).

For the paper's own rig: the motor force on the drive is the only actuator (``actuator: drive``,
``drive.mode: force``), the rig's sensors are the carriage transducer, the accelerometer and the
drive encoder, and nothing about the belt or the drive is taken from a data sheet.
:class:`MotorSuite` decides the motor force one sample at a time:

1. ``rest``: the accelerometer's noise at rest;
2. ``breakaway``: the motor force ramped slowly in each direction until the carriage slips; the
   drive hardly moves, so the force at the slip is the belt's, the static friction Fs. The force
   then falls to naught with the drive's speed damped (``RELEASE_DAMPING``): the belt's spring
   back, Fs / sqrt(k md), had reached 1 m/s on a soft belt under a light drive;
3. ``resonance``: the carriage stuck, a random-step motor force of ``resonance_share`` of the
   smaller break-away force (the belt's force then peaks at three times that at most, well below
   Fs): the drive rings on the belt at sqrt(k / md), seen by its encoder
   (:func:`~.two_mass_fit.drive_resonance`). A carriage that slips under it gets the amplitude
   halved and the experiment again, twice at most, and the run says so;
4. ``mass``: the drive servoed along a sinusoidal speed about a sliding mean (a PD on its
   encoder, sized from the ring's drive mass) with a random-step motor force of
   ``perturbation_share`` of Fs added, which rings the two masses against each other on the
   accelerometer: the whole two-mass model is fitted to it and the ring
   (:func:`~.two_mass_fit.fit_two_mass`);
5. ``staircase``: the carriage carried along the staircase of speeds of the carriage set by the
   ``two_mass`` cascade itself, commissioned from that model (:mod:`..control.commissioning`):
   the friction map. The cascade damps the carriage, so it slides steadily where the drive
   alone, a speed source through the belt, would stick-slip (below v_c).

As with the carriage set, the estimators (:func:`.motor_detection.identify_motor`) find the
experiments in the data without these labels, so a bag of the run gives the same result.
"""

from __future__ import annotations

import math
import threading

import numpy as np

from ..control.commissioning import Drive, two_mass_settings
from ..control.pid import PIDGains
from ..control.trajectory import Desired
from ..control.two_mass import HOLD, TwoMass, TwoMassParams
from ..model.friction import FrictionParams
from ..model.measurement import Measurement
from ..model.plant import BeltParams
from ..model.sensors import COUNT
from ..params import with_changes
from ..rig.config import RigConfig
from ..rig.sim import SimRig
from .data import ExperimentData, ExperimentRecorder, Knowns
from .experiments import (
    Command,
    ExperimentAborted,
    ExperimentParams,
    Schedule,
    _libm,
    spread_speed,
)
from .two_mass_fit import (
    DriveResonance,
    ReadingNoise,
    TwoMassModel,
    drive_resonance,
    fit_two_mass,
    sliding_segments,
    starting_model,
)

RELEASE_DAMPING = 50.0     # N s/m on the drive's speed while the belt lets go after a slip
RELEASE_TIME = 0.5         # s
SETTLE_CAP = 2.0           # the staircase's last settle, at most this many experiment.settle
RESONANCE_DWELL = (0.015, 0.06)   # s: shortest and longest hold of one level of the random steps
RESONANCE_SEED = 12345     # of the random steps (the same forces on every run)
PERTURBATION_DWELL = (0.003, 0.02)   # s, of the inertia run's random steps
PERTURBATION_SEED = 777
# the inertia run winds the belt at an accelerating creep that reaches this share of
# experiment.max_speed where the belt force reaches the break-away force (the resolved ring's
# k, else CREEP_STIFFNESS); it gives up at CREEP_LIMIT times the creep's time (its square in
# the wind)
CREEP_SHARE = 0.05
CREEP_STIFFNESS = 5e3      # N/m: the softest belt the experiments are sized for
CREEP_LIMIT = 3.0
# the inertia run's random steps swing the drive on the belt by F / sqrt(k md) (the resolved
# ring's k and md): at most this share of the run's slowest speed, so the carriage never stops
# in it. A 0.47 kg drive on 18 kN/m swung by 0.3 of a 32 N break-away went +-100 mm/s, and the
# carriage stuck and broke away again, past max_speed
PERTURBATION_SPEED_SHARE = 0.5
RESONANCE_LEAD = 0.05      # s of rest before the excitation that go into its fit
RESONANCE_RETRIES = 2      # halvings of the amplitude after a slip
# a slip under the resonance excitation: the carriage this many counts off where it stood, or the
# accelerometer beyond this many noise deviations for three samples
SLIP_COUNTS = 2.0
SLIP_SIGMAS = 10.0
# encoder counts the ring must span to join the two-mass fit: over fewer its quantisation is no
# white noise of a count / sqrt(12) (6 counts had pulled md 1.7 % off at a stated 0.2 %); below,
# it only starts the fit
MIN_COUNTS = 10.0
SERVO_MASS_FLOOR = 0.1     # kg: the drive mass the servo is sized for without a ring
SERVO_DAMPING = 0.9        # damping ratio of the drive servo
SERVO_INTEGRAL = 5.0       # rad/s: the servo's integral corner, under its bandwidth
DRIVE_SPEED_FACTOR = 4.0   # the drive may run this many times experiment.max_speed
FIT_TIME = 2.0             # s of rig time the servo holds the drive while the model is fitted
RING_FIT_TIME = 0.5        # s of rig time the drive rests while its ring is fitted


class _Background:
    """``fn(*args)`` on a thread of its own; :meth:`result` waits for it and returns or raises."""

    def __init__(self, fn, *args):
        self._out: list = []
        self._thread = threading.Thread(target=self._run, args=(fn, args), daemon=True)
        self._thread.start()

    def _run(self, fn, args) -> None:
        try:
            self._out.append((True, fn(*args)))
        except Exception as e:   # raised in result(), on the suite's thread
            self._out.append((False, e))

    @property
    def done(self) -> bool:
        return not self._thread.is_alive()

    def result(self):
        self._thread.join()
        ok, value = self._out[0]
        if not ok:
            raise value
        return value


def travel_needed(p: ExperimentParams, dt: float) -> tuple[float, float]:
    """
    How far (m) the sliding experiments take the carriage from where they start: (low, high).

    The inertia run goes back by its mean speed over its length and its ramps, the staircase
    forward by its steps and back again.
    """
    back = p.mass_speed * (p.mass_duration + 0.2) if p.mass_duration > 0 else 0.0
    stairs = sum(spread_speed(v, COUNT, dt) * (p.step_time(v) + 0.1) for v in p.speeds())
    return -back, max(0.0, stairs - back)


def duration(p: ExperimentParams, dt: float) -> float:
    """Return an upper bound of the suite's length, s (the break-away ramps end at the slip)."""
    ramps = 2 * (p.max_effort / p.ramp_rate + RELEASE_TIME + p.settle)
    resonance = (RESONANCE_RETRIES + 1) * (p.resonance_duration + RELEASE_TIME + p.settle)
    stairs = 2 * sum(p.step_time(v) + 0.1 for v in p.speeds())
    mass = p.mass_duration + 0.4 + max(p.settle, FIT_TIME)
    return 4 * p.settle + ramps + resonance + mass + stairs + 10 * dt


def random_steps(n: int, dwell: tuple[float, float], dt: float, seed: int) -> np.ndarray:
    """
    Return ``n`` samples of +-1, each level held a random time within ``dwell`` (s).

    A seeded numpy generator: the same sequence on every machine. Broadband up to about
    1 / (2 pi dwell[0]), with no period for a resonance to build up on.
    """
    rng = np.random.default_rng(seed)
    lo, hi = (max(1, int(round(d / dt))) for d in dwell)
    out, i, level = np.empty(n), 0, 1.0
    while i < n:
        d = int(rng.integers(lo, hi + 1))
        out[i:i + d] = level
        level, i = -level, i + d
    return out


def rigid_body(effort: np.ndarray, acceleration: np.ndarray, velocity: np.ndarray,
               frequency: float, dt: float) -> tuple[float, float, float]:
    """
    Return the moved mass (kg), mean friction (N) and damping (N s/m) of an inertia run.

    The belt taken rigid, the motor force over the carriage acceleration at the run's own
    ``frequency`` (Hz) is m - j b / omega: its in-phase part the mass, its quadrature part the
    damping b of the moved mass (sigma2 and the drive's together). The random steps added to the
    run, broadband, hardly reach that one frequency, where a regression over every sample had
    taken them for inertia (0.6 kg for 6).
    """
    t = np.arange(effort.size) * dt
    basis = np.column_stack([np.sin(2 * math.pi * frequency * t),
                             np.cos(2 * math.pi * frequency * t), np.ones_like(t)])
    cu = np.linalg.lstsq(basis, effort, rcond=None)[0]
    ca = np.linalg.lstsq(basis, acceleration, rcond=None)[0]
    phasor = complex(cu[0], cu[1]) / complex(ca[0], ca[1])
    return float(phasor.real), float(abs(cu[2])), float(-2.0 * math.pi * frequency * phasor.imag)


class MotorSuite(Schedule):
    """
    The experiments through the motor, one ``step(measurement, applied force)`` per sample.

    ``done`` turns True at the end; ``aborted`` holds the reason when a limit stopped it (zero
    force from then on); ``notes`` what it changed on the way (an amplitude lowered).
    """

    def __init__(self, params: ExperimentParams, dt: float, knowns: Knowns = Knowns(),
                 effort_limit: float = math.inf,
                 soft_limits: tuple[float, float] = (-math.inf, math.inf)):
        """
        Schedule ``params`` at the sample period ``dt`` (s) on a rig whose motor is limited.

        ``effort_limit``: the rig's own force limit (its ``limits.max_effort``, N); the
        experiments keep within it and ``experiment.max_effort``. ``soft_limits``: the rig's
        travel limits (``limits.position_min/max``, m), which the sliding experiments must fit
        within from where the carriage stands at the first sample. ValueError where
        ``experiment.travel`` is too short for them.
        """
        super().__init__(params, dt, knowns)
        self.soft_limits = soft_limits
        self.needed = low, high = travel_needed(params, dt)
        if max(-low, high) > params.travel:
            raise ValueError(
                f'experiment.travel = {params.travel:g} m is shorter than the sliding experiments '
                f'go from the start ({low * 1e3:.0f} to {high * 1e3:+.0f} mm): raise it, or '
                f'shorten experiment.mass_duration or experiment.step_distance')
        self.limit = min(params.max_effort, effort_limit)
        self.limit_names = ('experiment.max_effort' if params.max_effort <= effort_limit
                            else "the rig's limits.max_effort")
        self.breakaway: dict[float, float] = {}
        self.resonance: DriveResonance | None = None   # the ring, where the encoder resolves it
        self.ring: DriveResonance | None = None        # the ring as fitted, resolved or not
        self.ring_data: tuple[np.ndarray, np.ndarray] | None = None   # its force and encoder
        self.model: TwoMassModel | None = None
        self.notes: list[str] = []
        self.rest_accel: list[float] = []
        self._applied = 0.0
        # True: a fit not done after its fixed hold is waited for (the same samples every run,
        # where the rig waits for the answer: simulation, lockstep); False: the hold goes on
        # until it is (a rig in real time, which waits for nobody)
        self.wait_for_fits = True

    # --- stepping -------------------------------------------------------------------------
    def step(self, meas: Measurement, applied: float = 0.0) -> Command:
        """Return the command for the next period; ``applied``: the motor force of this sample."""
        self._applied = applied
        return super().step(meas)

    def _stop(self, meas: Measurement) -> str | None:
        """Check the carriage's travel and speed, the drive's speed, the rig's travel limits."""
        if self.phase == 'idle':   # the first sample: where the sliding experiments would go
            lo, hi = self.soft_limits
            if not lo <= meas.position + self.needed[0] <= meas.position + self.needed[1] <= hi:
                return (f'the sliding experiments go from {self.needed[0] * 1e3:.0f} to '
                        f'{self.needed[1] * 1e3:+.0f} mm of where the carriage stands '
                        f'({meas.position * 1e3:.1f} mm), beyond the rig\'s soft travel limits '
                        f'limits.position_min/max [{lo:g}, {hi:g}] m: move the carriage, or '
                        'shorten experiment.mass_duration or experiment.step_distance')
        limit = DRIVE_SPEED_FACTOR * self.params.max_speed
        if abs(meas.drive_velocity) > limit:
            return (f'the drive ran faster than {DRIVE_SPEED_FACTOR:g} x experiment.max_speed = '
                    f'{limit:g} m/s')
        return super()._stop(meas)

    def describe_sizing(self) -> str:
        """Say what the suite sized or changed from what it measured."""
        parts = list(self.notes)
        if 'servo_mass' in self.sized:
            parts.append(f'the drive servo sized for {self.sized["servo_mass"]:.3g} kg')
        if 'perturbation_amplitude' in self.sized:
            parts.append(f'the inertia run\'s random steps +- '
                         f'{self.sized["perturbation_amplitude"]:.3g} N (the drive\'s swing on '
                         'the belt)')
        if 'resonance_amplitude' in self.sized:
            parts.append(f'the resonance excitation +- {self.sized["resonance_amplitude"]:.3g} N')
        return ', '.join(parts)

    # --- the experiments, generators of one Command per sample ------------------------------
    def _suite(self):
        p = self.params
        for _ in self._samples(p.settle):
            self.rest_accel.append(self._meas.acceleration)
            yield Command(phase='rest')
        for sign in (1.0, -1.0):
            yield from self._breakaway(sign)
        yield from self._resonance()
        yield from self._rest(p.settle)
        yield from self._mass()
        yield from self._rest(p.settle)
        for sign in (1.0, -1.0):
            yield from self._staircase(sign)
            yield from self._rest(p.settle)

    def _release(self):
        """
        Let the belt go: naught force, then the drive's speed damped, then a rest.

        The first sample's naught ends the ramp in the record too (:mod:`.motor_detection`).
        """
        yield Command(phase='rest')
        for _ in self._samples(RELEASE_TIME):
            yield Command(effort=-RELEASE_DAMPING * self._meas.drive_velocity, phase='rest')
        yield from self._rest(self.params.settle)

    def _breakaway(self, sign: float):
        """Ramp the motor force until the carriage slips, as the carriage set's ramps do."""
        u = yield from self._ramp_to_slip(
            sign, self.limit,
            f'no break-away through the belt below {self.limit_names} = {self.limit:g} N')
        self.breakaway[sign] = abs(u)
        yield from self._release()

    def _noise(self) -> ReadingNoise:
        kn = self.knowns
        return ReadingNoise.of(kn.resolution, kn.drive_resolution, kn.position_noise,
                               float(np.std(self.rest_accel)) if self.rest_accel else 0.01)

    def _resonance(self):
        """Ring the drive on the belt against the stuck carriage; halve the force after a slip."""
        p = self.params
        amplitude = p.resonance_share * min(self.breakaway.values())
        noise = self._noise()
        for attempt in range(RESONANCE_RETRIES + 1):
            steps = amplitude * random_steps(int(round(p.resonance_duration / self.dt)),
                                             RESONANCE_DWELL, self.dt, RESONANCE_SEED)
            u_log, xd_log = [], []
            for _ in self._samples(RESONANCE_LEAD):
                yield Command(phase='resonance')
                u_log.append(self._applied)
                xd_log.append(self._meas.drive_position)
            x0, loud = self._meas.position, 0
            slipped = False
            for u in steps:
                yield Command(effort=float(u), phase='resonance')
                u_log.append(self._applied)
                xd_log.append(self._meas.drive_position)
                jolt = abs(self._meas.acceleration) > SLIP_SIGMAS * noise.acceleration
                loud = loud + 1 if jolt else 0
                if (abs(self._meas.position - x0) > SLIP_COUNTS * self.knowns.resolution
                        or loud >= 3):
                    slipped = True
                    break
            if not slipped:
                break
            yield from self._release()
            if attempt == RESONANCE_RETRIES:
                raise ExperimentAborted(
                    f'the carriage slipped under the resonance excitation at every amplitude '
                    f'down to +-{amplitude:.3g} N (experiment.resonance_share)')
            self.notes.append(f'the carriage slipped under the resonance excitation at '
                              f'+-{amplitude:.3g} N: repeated at +-{amplitude / 2:.3g} N')
            amplitude /= 2.0
        self.sized['resonance_amplitude'] = amplitude
        for _ in self._samples(0.1):   # the ring of the last step dies out
            yield Command(phase='resonance')
            u_log.append(self._applied)
            xd_log.append(self._meas.drive_position)
        fit = _Background(drive_resonance, np.array(u_log), np.array(xd_log), self.dt, noise)
        for _ in self._while_fitting(fit, RING_FIT_TIME):
            yield Command(phase='resonance')
        try:
            self.ring = ring = fit.result()
        except ValueError as e:
            self.notes.append(f'no ring to fit ({e})')
            return
        if ring.counts >= MIN_COUNTS:
            self.resonance, self.ring_data = ring, (np.array(u_log), np.array(xd_log))
        else:
            self.notes.append(f'the drive ring spans {ring.counts:.1f} encoder counts: the '
                              'model comes from the sliding data')

    def _mass(self):
        """
        Servo the drive along a sinusoidal speed with random motor steps added; fit the model.

        The servo is a PD with a slow integral on the drive encoder, collocated with the motor,
        so it is stable for any belt and carriage (within the sample delay, which the drive mass
        it is sized for bounds); it does not cancel the belt, whose model it does not yet have.
        """
        p = self.params
        # the ring's drive mass, resolved or not (within a factor of two at two counts)
        servo_mass = self.ring.drive_mass if self.ring else SERVO_MASS_FLOOR
        self.sized['servo_mass'] = servo_mass
        w = 2.0 * math.pi * p.drive_bandwidth
        kx, kv = servo_mass * w * w, 2.0 * SERVO_DAMPING * w * servo_mass
        t = np.arange(1, int(round(p.mass_duration / self.dt)) + 1) * self.dt
        wave = -(p.mass_speed
                 + p.mass_amplitude * _libm(math.sin, 2 * math.pi * p.mass_frequency * t))
        amplitude = p.perturbation_share * min(self.breakaway.values())   # N
        ring = self.resonance   # resolved: k and md known within a few per cent
        if ring:
            swing = PERTURBATION_SPEED_SHARE * (p.mass_speed - p.mass_amplitude) * math.sqrt(
                ring.belt_stiffness * ring.drive_mass)
            if swing < amplitude:
                amplitude = self.sized['perturbation_amplitude'] = swing
        rows = []
        x_ref, previous, integral = self._meas.drive_position, 0.0, 0.0

        def servo(v: float, kick: float = 0.0) -> Command:
            nonlocal x_ref, previous, integral
            x_ref += v * self.dt
            error = x_ref - self._meas.drive_position
            integral += SERVO_INTEGRAL * kx * error * self.dt
            u = (servo_mass * (v - previous) / self.dt + kv * (v - self._meas.drive_velocity)
                 + kx * error + integral + kick)
            accel, previous = (v - previous) / self.dt, v
            # the desired state published is the drive servo's
            return Command(effort=u, desired=Desired(x_ref, v, accel), phase='mass')

        def record() -> None:
            m = self._meas
            rows.append((self._applied, m.position, m.velocity, m.drive_position,
                         m.drive_velocity, m.acceleration))
        # the belt wound at a creep until the carriage breaks away: the slip starts from a
        # creeping drive and peaks near dF / sqrt(k m), not that on top of the wave's speed
        creep = -CREEP_SHARE * p.max_speed
        stretch = min(self.breakaway.values()) / (ring.belt_stiffness if ring else
                                                  CREEP_STIFFNESS)
        rate = creep * creep / (2.0 * stretch)   # m/s^2: at the creep speed when wound to Fs
        start, v = self._meas.position, 0.0
        for _ in self._samples(CREEP_LIMIT * abs(creep) / rate):
            if abs(self._meas.position - start) >= SLIP_COUNTS * self.knowns.resolution:
                break
            v -= rate * self.dt
            yield servo(v)
            record()
        else:
            raise ExperimentAborted(
                f'the carriage did not break away in the inertia run: the drive wound the belt '
                f'{CREEP_LIMIT ** 2:g} times as far as the break-away force needs')
        speeds = np.concatenate([self._ramp(v, wave[0], 0.2), wave,
                                 self._ramp(wave[-1], 0.0, 0.2)])
        kicks = amplitude * random_steps(speeds.size, PERTURBATION_DWELL, self.dt,
                                         PERTURBATION_SEED)
        for v, kick in zip(speeds, kicks):
            yield servo(v, kick)
            record()
        # the fit on a thread of its own while the servo holds the drive where it is
        fit = _Background(self._fit, np.array(rows))
        for _ in self._while_fitting(fit, max(self.params.settle, FIT_TIME)):
            error = x_ref - self._meas.drive_position
            yield Command(effort=kx * error + integral - kv * self._meas.drive_velocity,
                          phase='mass')
        self.model = fit.result()

    def _while_fitting(self, fit: _Background, hold: float):
        """
        Yield once per sample of the hold of ``hold`` s while ``fit`` runs on its thread.

        Then, unless :attr:`wait_for_fits`, on until the fit is done: a rig in real time is
        answered every sample however long the fit takes on the machine.
        """
        yield from self._samples(hold)
        while not (self.wait_for_fits or fit.done):
            yield None

    def _fit(self, rows: np.ndarray) -> TwoMassModel:
        u, x, v, xd, vd, a = rows.T
        segments = sliding_segments(v)
        if not segments:
            raise ExperimentAborted(
                f'the inertia run did not slide one way above the fit\'s floor (carriage speed '
                f'{np.abs(v).max() * 1e3:.3g} mm/s at most)')
        # the run's middle, from its first to its last full cycle: the sinusoid alone
        middle = slice(segments[0][0], segments[-1][1])
        mass, friction, damping = rigid_body(u[middle], a[middle], v[middle],
                                             self.params.mass_frequency, self.dt)
        if not mass > 0:
            raise ExperimentAborted('the inertia run gives no positive moved mass')
        start = starting_model(self.ring, mass, friction, damping)
        try:
            return fit_two_mass(u, x, v, xd, vd, a, self.dt, self._noise(), start, segments,
                                self.ring_data)
        except ValueError as e:
            raise ExperimentAborted(f'the two-mass model could not be fitted: {e}') from None

    def cascade(self) -> TwoMass:
        """Return the ``two_mass`` law commissioned from the fitted model and the break-away."""
        m, kn = self.model, self.knowns
        static = min(self.breakaway.values())
        drive = Drive(m.moved_mass, m.drive_mass, m.belt_stiffness, m.coulomb, static,
                      kn.resolution, self._noise().acceleration, self.limit, self.dt)
        settings = {k.removeprefix('two_mass.'): v for k, v in two_mass_settings(drive).items()}
        params = with_changes(TwoMassParams(drive_mass=m.drive_mass,
                                            drive_damping=m.drive_damping), settings)
        # the friction feed-forward: Coulomb and viscous, no Stribeck rise (not known yet)
        friction = FrictionParams(model='stribeck', coulomb=m.coulomb, static=m.coulomb,
                                  viscous=max(m.viscous, 0.0))
        return TwoMass(params, friction, BeltParams(m.belt_stiffness, m.belt_damping),
                       PIDGains(), 5e-5, m.moved_mass, self.dt, self.limit)

    def _staircase(self, sign: float):
        """Carry the carriage along the speed staircase of one direction by the cascade."""
        law, count = self.cascade(), self.knowns.resolution
        pieces, v = [], 0.0
        for speed in (spread_speed(s, count, self.dt) for s in self.params.speeds()):
            pieces += [self._ramp(v, sign * speed, 0.1),
                       np.full(int(round(self.params.step_time(speed) / self.dt)), sign * speed)]
            v = sign * speed
        pieces.append(self._ramp(v, 0.0, 0.1))
        speeds = np.concatenate(pieces)
        x = self._meas.position
        target = x + float(np.sum(speeds)) * self.dt
        previous = 0.0
        for k, v in enumerate(speeds):
            x = x + v * self.dt if k < speeds.size - 1 else target
            des = Desired(x, v, (v - previous) / self.dt)
            previous = v
            yield Command(effort=float(law.step(des, target, self._meas)), desired=des,
                          phase='staircase')
        # the cascade brings it to a stand, and finishes a correction under way: the rest that
        # follows lets the motor go, and a belt left wound (20 N on a 6.9 kN/m belt and a
        # 2.6 kg drive) flung the carriage past max_speed
        for k in self._samples(SETTLE_CAP * self.params.settle):
            if k >= self.params.settle / self.dt and int(law.state) == HOLD:
                break
            yield Command(effort=float(law.step(Desired(target), target, self._meas)),
                          desired=Desired(target), phase='staircase')


def simulate_motor_suite(rig: RigConfig, params: ExperimentParams = ExperimentParams(),
                         delay: int = 0) -> tuple[ExperimentData, str, MotorSuite]:
    """
    Run the suite through the motor on the simulated rig without ROS, timed as in lockstep.

    Returns the samples as the topics carry them, the suite's end (``'done'`` or why it
    stopped) and the suite (its notes, model and sizing).
    """
    sim = SimRig(rig)
    s = rig.sensor
    suite = MotorSuite(params, rig.dt, Knowns(resolution=s.position_resolution,
                                              drive_resolution=s.drive_resolution,
                                              position_noise=s.position_noise),
                       rig.limits.max_effort)
    rows = ExperimentRecorder()
    pending = [Command()] * (delay + 1)
    k = 0
    while not suite.done:
        now = k * rig.dt
        cmd = pending[0]
        sim.command(cmd.effort, now)
        sample = sim.step(cmd.drive_velocity, now)
        answer = suite.step(sample.measurement(), sample.drive_effort)
        pending = pending[1:] + [answer]
        rows.add(sample, answer.desired.acceleration, answer.desired.velocity)
        k += 1
    return rows.data(), suite.aborted or 'done', suite
