"""
The experiments through the motor found in a run's samples, and fitted: :func:`identify_motor`.

As :mod:`.detection` does for the carriage set, without labels, from the motor force
(``drive_effort``), the readings and the desired speed of ``reference_state``: a bag of a run
gives what the run gave online.

- rest: force naught, carriage and drive still: the accelerometer's noise;
- break-away ramps: the slow motor ramps that ended in a slip (:func:`.detection.breakaway`);
- the stuck ring: the longest stretch of random motor steps of one size, the carriage still;
- the inertia run: one-way sliding under a varying desired speed;
- the staircase: steps of constant desired speed.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.optimize import minimize_scalar

from ..control.commissioning import Drive, two_mass_settings
from .data import ExperimentData, Knowns, TooLittleExcitation
from .detection import AT_REST, breakaway, friction_map, friction_points, MIN_SAMPLES
from .estimators import covariance, steady_segments
from .motor_suite import MIN_COUNTS, RESONANCE_LEAD, rigid_body
from .result import MotorIdentification
from .two_mass_fit import (
    TwoMassModel,
    ReadingNoise,
    drive_resonance,
    fit_two_mass,
    sliding_segments,
    starting_model,
)

MIN_REST = 50           # samples of rest that give the accelerometer's noise
# Through a belt in series the motor force ramps the contact like a force source, with no belt
# to hold a creep back, and the LuGre contact lets go on the falling part of its curve a little
# before its Fs: the break-away came 0-3 % below the curve's Fs over the identification study's
# rigs (RMS 1.1 %), which the stated error carries as this share of it
BREAKAWAY_MODEL = 0.015
# the friction map's Coulomb level is stated to this share of itself at least: its line stated
# 0.001-0.02 % on rigs where it came out up to 0.5 % off (the steps' settling, the bristles)
COULOMB_FLOOR = 1e-3
MIN_STEPS = 20          # level changes of the random steps of the stuck ring
RING_TAIL = 0.1         # s of naught force after the steps in which the ring dies out
STEADY_TOLERANCE = 1e-9   # relative: the staircase's desired speed is constant to the last bits
MIN_STEADY = 0.2        # s of a steady step beyond Knowns.settle
MIN_INERTIA = 200       # samples of the inertia run


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return list(zip(edges[::2], edges[1::2]))


def accelerometer_noise(d: ExperimentData, kn: Knowns) -> float:
    """
    Return the accelerometer's standard deviation over the first rest (m/s^2).

    The first stretch of naught motor force over which the carriage reading stays within two
    counts (and its noise): the suite's opening rest, before anything has moved.
    """
    still = 2 * kn.resolution + 6 * kn.position_noise
    runs = [(i, j) for i, j in _runs(d.drive_effort == 0)
            if j - i >= MIN_REST and np.ptp(d.position[i:j]) <= still * (1 + 1e-6)]
    if not runs:
        raise TooLittleExcitation('the accelerometer noise',
                                  'no rest with naught motor force (experiment "rest")')
    i, j = runs[0]
    return float(np.std(d.acceleration[i:j]))


def stuck_ring(d: ExperimentData, kn: Knowns, dt: float) -> slice | None:
    """
    Return the samples of the random-step motor force with the carriage still, or None.

    Its lead of naught force before and the ring's tail after included; the longest such
    stretch (an attempt the carriage slipped under is not still).
    """
    u = d.drive_effort
    level = np.abs(u)
    same = (level > 0) & np.isclose(level, np.roll(level, 1), rtol=1e-12, atol=0.0)
    best = None
    for i, j in _runs(same):
        i = max(i - 1, 0)
        flips = int(np.sum(np.diff(np.sign(u[i:j])) != 0))
        if flips < MIN_STEPS:
            continue
        lead, tail = int(round(RESONANCE_LEAD / dt)), int(round(RING_TAIL / dt))
        a, b = max(0, i - lead), min(len(d), j + tail)
        if not (np.all(u[a:i] == 0) and np.all(u[j:b] == 0)):
            continue
        if np.ptp(d.position[a:b]) > 2 * kn.resolution * (1 + 1e-6):
            continue
        if best is None or b - a > best.stop - best.start:
            best = slice(a, b)
    return best


def inertia_run(d: ExperimentData, steady: list[tuple[int, int]]) -> slice:
    """Return the longest stretch of a moving desired speed outside the steady steps."""
    in_steady = np.zeros(len(d), bool)
    for i, j in steady:
        in_steady[i:j] = True
    moving = np.isfinite(d.desired_velocity) & (np.abs(d.desired_velocity) > AT_REST)
    runs = [r for r in _runs(moving & ~in_steady) if r[1] - r[0] >= MIN_INERTIA]
    if not runs:
        raise TooLittleExcitation('the two-mass model', 'no sliding under a varying desired '
                                  'speed (experiment "mass")')
    i, j = max(runs, key=lambda r: r[1] - r[0])
    return slice(i, j)


def dominant_frequency(v: np.ndarray, dt: float) -> float:
    """
    Return the frequency (Hz) of the strongest sinusoid in ``v`` (its mean taken off).

    The FFT's peak bin, then the frequency whose sine and cosine explain most of ``v`` near it:
    a run of 6.2 cycles had its bin at 3.23 Hz for 3 Hz, and the rigid-body mass projected at
    that frequency came out 5 times too small.
    """
    x = v - np.mean(v)
    spectrum = np.abs(np.fft.rfft(x))
    spectrum[0] = 0.0
    f0 = float(np.fft.rfftfreq(x.size, dt)[int(np.argmax(spectrum))])
    t = np.arange(x.size) * dt

    def unexplained(f: float) -> float:
        basis = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t)])
        return float(np.sum((x - basis @ np.linalg.lstsq(basis, x, rcond=None)[0]) ** 2))
    return float(minimize_scalar(unexplained, bounds=(0.7 * f0, 1.3 * f0),
                                 method='bounded').x)


def static_drive_damping(model: TwoMassModel, d: ExperimentData, steps: list[tuple[int, int]],
                         speeds: np.ndarray, motor_forces: np.ndarray,
                         weights: np.ndarray) -> TwoMassModel:
    """
    Return the model with the drive's damping from the steady steps (three or more).

    In steady sliding the motor force is the belt's plus bd times the speed, and the belt's is k
    times the stretch, which the encoders' mean over a step resolves far below a count: so the
    mean motor force less k times the mean stretch, against the speed, is a line of slope bd
    (its intercept k times the encoders' zero offset). The sliding fit sees bd only beside
    sigma2 (both damp the moved mass alike): 5 % off on the default rig, and 1 % as it stated;
    the line puts it within 1 %.
    """
    if len(steps) < 3 or np.ptp(speeds) <= 0:
        return model
    stretch = np.array([np.mean(d.drive_position[i:j] - d.position[i:j]) for i, j in steps])
    excess = motor_forces - model.belt_stiffness * stretch
    A = np.column_stack([speeds, np.ones_like(speeds)]) * weights[:, None]
    coef, *_ = np.linalg.lstsq(A, excess * weights, rcond=None)
    cov = covariance(A, A @ coef - excess * weights)
    # k's own error moves every step's belt force in proportion: its share of bd's error
    k_share = model.stderr['belt_stiffness'] * abs(np.polyfit(speeds, stretch, 1)[0])
    err = math.hypot(math.sqrt(abs(cov[0, 0])), k_share)
    # a damping below naught is noise about a small one: naught, its error stated
    return dataclasses.replace(model, drive_damping=max(float(coef[0]), 0.0),
                               stderr={**model.stderr, 'drive_damping': err})


def breakaway_through_belt(d: ExperimentData, model: TwoMassModel, noise: ReadingNoise,
                           kn: Knowns, dt: float) -> tuple[float, float, float]:
    """
    Fs in + and - direction (N) from the slow motor ramps, and its standard error (N).

    The ramps are those :func:`.detection.breakaway` finds (where no trajectory is followed);
    the force of each is the friction's peak over it: the motor force less the moved mass times
    the acceleration and the drive's damping, these averaged over the break-away window that
    ends at the sample (an average that reached into the slip had read a sharp break-away 0.7 %
    low). Where
    the contact lets go slowly (a small Stribeck drop spread over a wide vs), the carriage
    creeps on for tens of ms before the slip is sure, the ramp rising meanwhile, and the motor
    force at the slip had read Fs 7-10 % high; the friction itself peaks at Fs.
    """
    u = d.drive_effort
    inertia = model.moved_mass * d.acceleration + model.drive_damping * d.drive_velocity

    def peak(i: int, k: int, sign: float, lag: int) -> float:
        # the inertia over the window that ends at each sample (none of a slip yet to come)
        csum = np.concatenate([[0.0], np.cumsum(inertia[i:k + 1])])
        n = np.minimum(np.arange(1, k - i + 2), lag)
        past = (csum[1:] - csum[np.arange(1, k - i + 2) - n]) / n
        return float(np.max(sign * (u[i:k + 1] - past)))
    # the motor force is the belt's (the drive hardly moves), and no belt is known to subtract
    motor = dataclasses.replace(d, effort=u)
    bare = dataclasses.replace(kn, belt_stiffness=0.0, belt_damping=0.0)
    plus, minus, _ = breakaway(motor, u, np.diff(u, prepend=u[0]), bare, dt,
                               rest=~(np.abs(d.desired_velocity) > AT_REST), peak=peak)
    lag = max(1, int(round(kn.breakaway_window / dt)) - 1)
    # the accelerometer's noise over a window of mass, and the directions' difference
    spread = model.moved_mass * noise.acceleration / math.sqrt(lag)
    return plus, minus, max(abs(plus - minus) / 2.0, 2.0 * spread,
                            BREAKAWAY_MODEL * 0.5 * (plus + minus))


def identify_motor(data: ExperimentData, knowns: Knowns = Knowns(),
                   effort_limit: float = math.inf) -> MotorIdentification:
    """
    Find the experiments of :class:`~.motor_suite.MotorSuite` in ``data`` and fit each.

    ``effort_limit``: the motor limit of the rig (N), for the derived settings and the
    controller's own limit (inf: unknown, left out). Raises
    :class:`TooLittleExcitation` naming the experiment that is missing.
    """
    if len(data) < MIN_SAMPLES:
        raise TooLittleExcitation('any experiment', f'only {len(data)} samples')
    d, kn = data, knowns
    dt = float(np.median(np.diff(d.t)))
    noise = ReadingNoise.of(kn.resolution, kn.drive_resolution, kn.position_noise,
                            accelerometer_noise(d, kn))
    u = d.drive_effort
    # the ring and the two-mass model
    wave = stuck_ring(d, kn, dt)
    ring = None
    if wave is not None:
        try:
            ring = drive_resonance(u[wave], d.drive_position[wave], dt, noise)
        except ValueError:
            ring = None
    desired = np.where(np.isfinite(d.desired_velocity), d.desired_velocity, 0.0)
    steady = [(i + int(round(kn.settle / dt)), j) for i, j in steady_segments(
        d.t, desired, min_duration=kn.settle + MIN_STEADY, tolerance=STEADY_TOLERANCE,
        floor=AT_REST, persist=3) if abs(np.median(desired[i:j])) > AT_REST]
    run = inertia_run(d, steady)
    segments = [(s + run.start, e + run.start, g)
                for s, e, g in sliding_segments(d.velocity[run])]
    if not segments:
        raise TooLittleExcitation('the two-mass model', 'no one-way sliding in the inertia run')
    middle = slice(segments[0][0], segments[-1][1])
    mass, friction, damping = rigid_body(u[middle], d.acceleration[middle],
                                         d.velocity[middle],
                                         dominant_frequency(desired[middle], dt), dt)
    if not mass > 0:
        raise TooLittleExcitation('the two-mass model', 'the inertia run gives no positive mass')
    start = starting_model(ring, mass, friction, damping)
    resolved = ring is not None and ring.counts >= MIN_COUNTS
    try:
        model = fit_two_mass(u, d.position, d.velocity, d.drive_position, d.drive_velocity,
                             d.acceleration, dt, noise, start, segments,
                             (u[wave], d.drive_position[wave]) if resolved else None)
    except ValueError as e:
        raise TooLittleExcitation('the two-mass model', str(e)) from None
    fs_plus, fs_minus, static_stderr = breakaway_through_belt(d, model, noise, kn, dt)
    static = 0.5 * (fs_plus + fs_minus)
    # the friction map: the motor force less the drive's damping drives the moved mass as one
    along = dataclasses.replace(d, drive_velocity=desired)   # each step's speed is the desired
    speeds, motor_forces, weights, rejected, _, _, accepted = friction_points(
        along, u, steady, model.moved_mass, kn, dt)
    model = static_drive_damping(model, d, accepted, speeds, motor_forces, weights)
    forces = motor_forces - model.drive_damping * speeds
    fit, bounded = friction_map(speeds, forces, weights, static, rejected, kn,
                                float(static_stderr))
    # sigma2 is the map's slope less the drive's damping: its error carries the damping's
    fit = dataclasses.replace(fit, stderr={
        **fit.stderr, 'viscous': math.hypot(fit.stderr['viscous'], model.stderr['drive_damping']),
        'coulomb': max(fit.stderr['coulomb'], COULOMB_FLOOR * fit.coulomb)})
    drive = Drive(model.moved_mass, model.drive_mass, model.belt_stiffness, fit.coulomb, static,
                  kn.resolution, noise.acceleration, effort_limit, dt)
    return MotorIdentification(model, ring if resolved else None, fit, (fs_plus, fs_minus),
                               float(static_stderr), speeds, forces, rejected, bounded,
                               two_mass_settings(drive),
                               float(effort_limit) if math.isfinite(effort_limit) else None)
