"""
Finding the experiments of the suite in a run's samples, and fitting each: :func:`identify`.

No labels are needed: break-away ramps, the pre-sliding square wave, steady
speeds and the inertia run are recognised from the drive speed, the force
and the carriage motion, so a bag of a run gives the result the run gave
online. Each step below finds one experiment and fits it; the thresholds are
named here with their units, or come from :class:`~.data.Knowns`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.optimize import least_squares

from ..model.friction import FrictionParams
from ..model.plant import STATE_COLUMNS, Plant
from ..params import iter_specs
from .data import ExperimentData, Knowns, TooLittleExcitation
from .experiments import FAR
from .estimators import (
    FrictionFit,
    MassFit,
    PreslidingFit,
    carriage_plant,
    covariance,
    estimate_mass,
    fit_friction_map,
    fit_presliding,
    position_dependence,
    steady_segments,
)
from .result import Identification
from .stribeck_fit import NotResolved, fit_stribeck

MIN_SAMPLES = 10               # a run shorter than this holds no experiment
AT_REST = 1e-9                 # m/s: a drive speed up to this is the drive at rest
STEADY_EXTRA = 0.2             # s: a steady speed must last this long beyond Knowns.settle
STEADY_TOLERANCE = 1e-3        # relative band of a commanded speed step
STEADY_PERSIST = 3             # samples outside the band that end a step
MIN_STEADY_SAMPLES = 20        # samples of a steady step left after settling
MAX_SPEED_MISMATCH = 0.05  # relative: carriage mean speed against the drive's in steady sliding
MAX_WOBBLE_COUNTS = 2          # counts: position scatter about the straight line of steady sliding
MIN_INERTIA_SAMPLES = 100      # samples of one-way sliding in the inertia run
# m/s^2: std of the acceleration that makes a run the inertia run (not a ramp)
MIN_INERTIA_ACCEL = 0.02
INERTIA_ALONG = 0.5  # share of the drive's travel that the carriage goes along in an inertia run
INERTIA_CORE = 0.3   # share of its median speed below which the ends of an inertia run are dropped
RAMP_MAX_STEP = 0.02           # N per sample, on average over the ramp: faster is no slow ramp
# samples of a ramp one catch-up step may bring at once (a 0.25 s stall of the loop)
RAMP_CATCH_UP = 250
MIN_RAMP_SAMPLES = 50          # samples of a break-away ramp
MIN_RAMP_RISING = 0.5          # share of the ramp's samples that rise
MIN_RAMP_RISE = 0.5            # N the ramp rises in all
MIN_CREEP_TURNS = 5   # new counts reached that make a break-away a creep, when reached slowly:
MIN_CREEP_INTERVAL = 3   # samples per count, on average, at most as fast as a creep moves
RAMP_TAIL = 5                  # samples after the ramp in which its slip may still show
SQUARE_MIN_STEP = 0.05         # N: a force step this large is a step of the pre-sliding wave
SQUARE_MAX_GAP = 0.1           # s between steps of one wave
SQUARE_MIN_STEPS = 6           # steps of a wave
SQUARE_ALTERNATING = 0.8       # share of steps that change sign from the one before
SQUARE_REGULARITY = 0.2        # std over mean of the step sizes and of the gaps
PRESLIDING_MAX_COUNTS = 2      # counts the carriage may move during the pre-sliding wave
# the Stribeck rise at the slowest speed over the residual RMS to count as seen
STRIBECK_SIGNIFICANCE = 3.0
STRIBECK_MAX_REL_ERROR = 0.5   # relative standard error of vs above which it is only a bound
# share of Fs - Fc the fitted rise must reach at the slowest steady speed for vs to be claimed:
# a rise of 0.2 % of it (0.013 N, at 16 vs) over a 2 mN residual had been claimed as vs, +546 %;
# a true one, 1.5 vs from the slowest speed, rose 9.6 % there (vs -4.3 %)
STRIBECK_MIN_SHARE = 0.02
MIN_RESIDUAL = 1e-6            # N: residual RMS floor in the bound on vs
# where the plant fit cannot run, a linear ring fit above this share of the Nyquist frequency, or
# with more than this damping ratio, is not resolved: a ring above the Nyquist frequency shows as
# its alias (910 Hz at 1 kHz was fitted at 29 Hz, damping ratio 3.1; 555 Hz at 448 Hz), and
# sigma0 is then given as the least stiffness whose ring is at that share (a lower bound)
RING_MAX_SHARE = 0.85
RING_MAX_DAMPING = 0.3
# the pre-sliding wave fitted on the simulated plant (fit_presliding_on_plant): the plant first
# rests this many samples under the wave's first force; the fit takes relative steps of this size
# in the logarithms of sigma0 and sigma1 for its Jacobian, and at most so many evaluations (5 to
# 14 were needed on the rigs tried); sigma1 starts at least at this (N s/m); the ring and its
# mirror about the Nyquist frequency are told apart where their sums of squares differ by this
# many residual variances (a 3-sigma difference): near the Nyquist frequency they do not (518 Hz
# at 1 kHz: 0.1 % apart in RMS)
PLANT_SETTLE = 200
PLANT_FIT_STEP = 1e-4
PLANT_FIT_EVALUATIONS = 40
SIGMA1_FLOOR = 1.0
# (sigma0 N/m, sigma1 N s/m) the plant fit stays within: the rig's own range of sigma0, and for
# sigma1 (whose range starts at 0, and the fit is in its logarithm) from SIGMA1_FLOOR / 1000
_SPECS = {name: spec for name, _, spec in iter_specs(FrictionParams())}
PLANT_FIT_RANGE = ((_SPECS['sigma0'].lo, 1e-3 * SIGMA1_FLOOR),
                   (_SPECS['sigma0'].hi, _SPECS['sigma1'].hi))
ALIAS_SEPARATION = 9.0
# a lower bound on sigma0 lies this many of its fit's standard errors below the fit: the lower of
# two that fit alike, taken as it came, had the truth 0.3-0.8 % below it in 4 of 10 bounded runs
# (the population's draw 1), the fit's own scatter
BOUND_SIGMAS = 3.0


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[i, j) index ranges where ``mask`` is True."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return list(zip(edges[::2], edges[1::2]))


def steady_steps(d: ExperimentData, kn: Knowns, dt: float) -> list[tuple[int, int]]:
    """Index ranges of constant non-zero drive speed, less ``kn.settle`` at the start of each."""
    out = []
    for i, j in steady_segments(d.t, d.drive_velocity, min_duration=kn.settle + STEADY_EXTRA,
                                tolerance=STEADY_TOLERANCE, floor=AT_REST, persist=STEADY_PERSIST):
        i = i + int(round(kn.settle / dt))
        if abs(np.median(d.drive_velocity[i:j])) > AT_REST and j - i > MIN_STEADY_SAMPLES:
            out.append((i, j))
    return out


def inertia(
    d: ExperimentData, pull: np.ndarray, steady: list[tuple[int, int]]
) -> dict[str, MassFit]:
    """
    Return the mass from the best stretch of one-way sliding with a varying speed.

    The stretch lies outside the steady steps; the best is the one whose fit against the
    accelerometer has the least relative standard error (the suite's second, sized run where it
    made one).

    ``'measured'`` from the accelerometer, ``'desired'`` from the desired acceleration where it is
    known.
    """
    in_steady = np.zeros(len(d), bool)
    for i, j in steady:
        in_steady[i:j] = True
    moving = np.abs(d.drive_velocity) > AT_REST
    # the carriage slides along with the drive (not the drive taking up the belt's stretch after
    # a break-away, the carriage stuck)
    runs = [(i, j) for i, j in _runs(moving & ~in_steady) if j - i >= MIN_INERTIA_SAMPLES
            and np.all(np.sign(d.drive_velocity[i:j]) == np.sign(d.drive_velocity[i]))
            and np.std(d.acceleration[i:j]) >= MIN_INERTIA_ACCEL
            and abs(d.position[j - 1] - d.position[i])
            >= INERTIA_ALONG * abs(d.drive_position[j - 1] - d.drive_position[i])]
    runs = [_sliding_core(d, *r) for r in runs]
    fits = {}
    if runs:
        i, j = min(runs, key=lambda r: _relative_stderr(pull, d, *r))
        for name, acc in (
            ('measured', d.acceleration[i:j]),
            ('desired', d.desired_acceleration[i:j]),
        ):
            if np.all(np.isfinite(acc)):
                fits[name] = estimate_mass(pull[i:j], acc, d.velocity[i:j])
    if 'measured' not in fits:
        raise TooLittleExcitation(
            'the inertia experiment',
            'no stretch of one-way sliding with a varying speed '
            'and the accelerometer (experiment "mass")',
        )
    return fits


def _sliding_core(d: ExperimentData, i: int, j: int) -> tuple[int, int]:
    """
    Return the part of the run [i, j) between its first and last sample at ``INERTIA_CORE``.

    That share of its median speed or more: the ramps' slow ends are left out. There friction is
    no constant (with them the mass of a 2.4 kg carriage on a 108 kN/m belt came out -14 %,
    without them +-1 %).
    """
    speed = np.abs(d.drive_velocity[i:j])
    fast = np.flatnonzero(speed >= INERTIA_CORE * np.median(speed))
    return i + int(fast[0]), i + int(fast[-1]) + 1


def _relative_stderr(pull: np.ndarray, d: ExperimentData, i: int, j: int) -> float:
    """Relative standard error of the mass fitted to samples [i, j) (inf when none fits)."""
    if not np.all(np.isfinite(d.acceleration[i:j])):
        return math.inf
    fit = estimate_mass(pull[i:j], d.acceleration[i:j], d.velocity[i:j])
    return fit.stderr / fit.mass if fit.mass > 0 else math.inf


def ramp_slips(d: ExperimentData, du: np.ndarray, kn: Knowns, dt: float,
               rest: np.ndarray | None = None) -> list[tuple[float, int, int, int]]:
    """
    Return the slow force ramps that broke the carriage away: (sign, start, stop, slip) each.

    ``start``..``stop``: the ramp's samples, with any hold of its force after the slip;
    ``slip``: the sample at which the slip showed. ``rest``: where a ramp may lie (default: the
    drive, a speed source, at rest; through the motor the drive moves as the belt stretches,
    and the caller says).

    A ramp ends with a slip of ``kn.breakaway_distance`` its way within
    ``kn.breakaway_window``, or of ``FAR`` times that from its start (a stiff
    belt takes up the slip): creep and a flickering count are no slip. Late
    commands in real time hold the force for some samples and then catch up
    in one step, or catch up a lag built long before: a ramp rises by at most
    ``RAMP_MAX_STEP`` per sample on average up to its slip, and by at most
    ``RAMP_CATCH_UP`` of those in one step.
    """
    out = []
    rest = np.abs(d.drive_velocity) <= AT_REST if rest is None else rest
    ramping = (rest & (d.effort != 0) & ((np.sign(du) == np.sign(d.effort)) | (du == 0))
               & (np.abs(du) < RAMP_MAX_STEP * RAMP_CATCH_UP))
    # the suite compares each reading with the oldest of the window's: window - 1 periods back
    lag = max(1, int(round(kn.breakaway_window / dt)) - 1)
    reach = kn.breakaway_distance * (1 - 1e-6)
    for i, j in _runs(ramping):
        sign = float(np.sign(d.effort[i]))
        x = d.position[i:min(len(d), j + RAMP_TAIL)]
        fast = np.flatnonzero(sign * (x[lag:] - x[:-lag]) >= reach) + lag
        # a stiff belt's slow slip, from where the suite started the ramp: the sample before it
        far = np.flatnonzero(sign * (x - d.position[max(i - 1, 0)]) >= FAR * reach)
        ends = [int(m[0]) for m in (fast, far) if m.size]
        if not ends:
            continue
        slip = i + min(ends)
        n = min(slip, j) - i   # the ramp up to its slip: the force held after it is no ramp
        rise = sign * du[i + 1:i + n]
        if (
            n < MIN_RAMP_SAMPLES
            or np.mean(rise > 0) < MIN_RAMP_RISING
            or np.sum(rise) < MIN_RAMP_RISE
            or np.sum(rise) > RAMP_MAX_STEP * n
        ):
            continue
        out.append((sign, i, j, slip))
    return out


def breakaway(
    d: ExperimentData, pull: np.ndarray, du: np.ndarray, kn: Knowns, dt: float,
    rest: np.ndarray | None = None, peak=None,
) -> tuple[float, float, float]:
    """
    Fs in + and - direction (N): the largest pull of each slow force ramp with the drive at rest.

    The ramps are :func:`ramp_slips`'s (``rest`` as there). ``peak(i, k, sign, lag)``: the
    break-away force of the ramp over samples i..k (default :func:`ramp_peak`).

    The third value is the force the ramps rose over the break-away window, N (how well the
    moment of break-away is known: the slip shows within the window).
    """
    found = {1.0: [], -1.0: []}
    rises = []   # N the ramp rose over the break-away window
    lag = max(1, int(round(kn.breakaway_window / dt)) - 1)
    for sign, i, _, slip in ramp_slips(d, du, kn, dt, rest):
        found[sign].append(ramp_peak(d, pull, i, slip, sign, kn, lag)
                           if peak is None else peak(i, slip, sign, lag))
        rises.append(sign * np.sum(du[i + 1:slip]) / max(1, slip - i) * lag)
    if not found[1.0] or not found[-1.0]:
        missing = ' and '.join(n for s, n in ((1.0, '+'), (-1.0, '-')) if not found[s])
        raise TooLittleExcitation(
            'break-away',
            f'no slow force ramp that broke the carriage away in the '
            f'{missing} direction (experiment "breakaway")',
        )
    return float(np.mean(found[1.0])), float(np.mean(found[-1.0])), float(np.mean(rises))


def ramp_peak(d: ExperimentData, pull: np.ndarray, i: int, k: int, sign: float,
              kn: Knowns, lag: int) -> float:
    """
    Return the break-away force (N, magnitude) of a ramp over its samples i..k.

    A slip: the largest pull, the belt's share averaged over the window (``lag`` samples): on a
    stiff belt one count of position is k * count of force (0.83 N at 166 kN/m), and the largest
    of the raw pull was the largest of that noise (Fs +43 % there). A creep (the last
    ``MIN_CREEP_TURNS`` counts the carriage reached for the first time came
    ``MIN_CREEP_INTERVAL`` samples or more apart on average, the belt taking up the ramp): the
    median pull at its one-count steps since it left the start count, with the carriage on the
    boundary between the two counts. Between two steps the force rises while the reading stands
    still, and the largest pull was the top of that sawtooth (Fs +4 % at 13.5 kN/m and 22 N s/m,
    now within 2.2 %).
    """
    x0 = d.position[max(i - 1, 0)]
    x = d.position[i:k + 1]
    # the samples at which the carriage reached a count further its way than ever before: a creep
    # reaches its last ones slowly, a slip fast, and a flickering count none
    ahead = np.maximum.accumulate(np.round(sign * (x - x0) / kn.resolution))
    new = np.flatnonzero(np.diff(ahead) > 0) + 1
    last = new[-MIN_CREEP_TURNS:]
    if last.size == MIN_CREEP_TURNS and x.size - last[0] >= MIN_CREEP_INTERVAL * last.size:
        still = np.flatnonzero(sign * (x - x0) <= 0.5 * kn.resolution)
        first = int(still[-1]) + 1 if still.size else 1   # the first sample off the start count
        step = np.abs(np.diff(x[first - 1:]))
        turns = np.flatnonzero(np.abs(step - kn.resolution) < 0.5 * kn.resolution) + first
        boundary = x[turns] - 0.5 * np.sign(x[turns] - x[turns - 1]) * kn.resolution
        on_boundary = pull[i + turns] + kn.belt_stiffness * (x[turns] - boundary)
        return float(np.median(sign * on_boundary))
    belt = pull[i:k + 1] - d.effort[i:k + 1]
    csum = np.concatenate([[0.0], np.cumsum(belt)])
    w = np.minimum(np.arange(1, belt.size + 1), lag)
    smooth = (csum[1:] - csum[np.arange(1, belt.size + 1) - w]) / w
    return float(np.max(sign * (d.effort[i:k + 1] + smooth)))


def mean_friction(t: np.ndarray, x: np.ndarray, pull: np.ndarray, mass: float,
                  dt: float) -> float:
    """
    Return the mean friction (N) over a step of steady sliding, from the motion the pull explains.

    ``t`` (s), ``x`` (m) and ``pull`` (N, every force on the carriage but friction) over the
    step; ``mass`` (kg); ``dt`` (s) the sample period. With the friction F constant, the carriage
    moves as x = x0 + v0 t + (the pull integrated twice) / m - F t^2 / (2 m): a quadratic fit of
    what the pull leaves of the positions gives F. The mean of pull - m a from the accelerometer
    is the same force with the accelerometer's noise in it, m 0.01 m/s^2 / sqrt(n): 3-10 mN on a
    short fast step, the error of sigma2 on rigs with little of it (0.5 N s/m: 20 % as stated).
    """
    moved = np.cumsum(np.cumsum(pull)) * dt ** 2 / mass
    return float(-2.0 * mass * np.polyfit(t, x - moved, 2)[0])


def friction_points(
    d: ExperimentData, pull: np.ndarray, steady: list[tuple[int, int]], mass: float, kn: Knowns,
    dt: float,
):
    """
    Mean friction at each steady speed where the carriage slid steadily along.

    Returns (speeds m/s, mean forces N, their weights, rejected speeds m/s, positions and
    forces of each accepted step for the ripple, and the accepted steps' [i, j)). A weight is
    the square root of the step's samples, as a mean's error went with one over it: 1.1-1.8 mN
    over a 2 s step and 2.9-4.0 mN over 0.45 s on the default rig (40 noise seeds). An
    equal-weight fit had stated sigma2's error 20 % low, since the short fast steps are the
    ones that set sigma2.
    """
    speeds, forces, weights, rejected, xs, fs, accepted = [], [], [], [], [], [], []
    for i, j in steady:
        vd = float(np.median(d.drive_velocity[i:j]))
        tt = d.t[i:j] - d.t[i]
        slope, icpt = np.polyfit(tt, d.position[i:j], 1)
        wobble = np.std(d.position[i:j] - (slope * tt + icpt))
        jitter = np.std(d.velocity[i:j]) / abs(vd)
        if (
            abs(slope / vd - 1.0) > MAX_SPEED_MISMATCH
            or wobble > MAX_WOBBLE_COUNTS * kn.resolution
            or jitter > kn.max_jitter
        ):
            rejected.append(vd)
            continue
        friction = pull[i:j] - mass * d.acceleration[i:j]
        speeds.append(vd)
        forces.append(mean_friction(tt, d.position[i:j], pull[i:j], mass, dt))
        weights.append(math.sqrt(j - i))
        xs.append(d.position[i:j])
        fs.append(friction)
        accepted.append((i, j))
    return np.array(speeds), np.array(forces), np.array(weights), rejected, xs, fs, accepted


def friction_map(
    speeds, forces, weights, static: float, rejected: list, kn: Knowns, static_stderr: float = 0.0
) -> tuple[FrictionFit, bool]:
    """
    Return the symmetric map with Fs fixed at ``static`` (N), the points weighted by ``weights``.

    True with it when vs is only an upper bound.

    vs's standard error carries Fs's (``static_stderr``, N) as well: the map's fits with Fs one
    standard error either way. With the Stribeck drop Fs - Fc only 0.13 N (2.43 over 2.30 N) and
    Fs 0.07 N high, vs had come out 16-24 % low, 6-8 times the error the fit alone gave.

    Where the fitted Stribeck rise is under the noise at every measured speed, or
    under ``STRIBECK_MIN_SHARE`` of Fs - Fc at the slowest (the data do not reach
    the falling part of the curve), or the carriage slid steadily at too few speeds for the
    curve (fewer than 4; a large Stribeck drop on a soft belt stick-slips up to 6 vs and more),
    there is no vs in the data: Fc and sigma2 then come from the straight line, and vs is the
    largest value the slowest steady speed allows, or the fitted curve's own plus two of its
    standard errors where that is larger and the curve's error is under
    ``STRIBECK_MAX_REL_ERROR`` of it.
    """
    delta = kn.stribeck_exponent or None
    both = bool(np.any(speeds > 0) and np.any(speeds < 0))
    try:
        fit = fit_friction_map(speeds, forces, delta, static=static, offset=both, weights=weights)
    except ValueError:   # too few speeds for the curve: the straight line beyond it at most
        fit = None
    if fit is not None and static_stderr > 0:
        spread = [fit_friction_map(speeds, forces, delta, static=static + d * static_stderr,
                                   offset=both, weights=weights).stribeck_velocity
                  for d in (-1.0, 1.0)]
        fit = dataclasses.replace(fit, stderr={**fit.stderr, 'stribeck_velocity': math.hypot(
            fit.stderr['stribeck_velocity'], 0.5 * (spread[1] - spread[0]))})
    slowest = float(np.min(np.abs(speeds))) if speeds.size else math.inf
    bounded = fit is None
    if fit is not None:
        rise = (static - fit.coulomb) * math.exp(
            -((slowest / fit.stribeck_velocity) ** fit.stribeck_exponent)
        )
        bounded = not (
            rise > STRIBECK_SIGNIFICANCE * fit.rms
            and rise > STRIBECK_MIN_SHARE * (static - fit.coulomb)
            and fit.stderr['stribeck_velocity'] < STRIBECK_MAX_REL_ERROR * fit.stribeck_velocity
        )
    if bounded:
        try:
            line = fit_friction_map(
                speeds, forces, delta, static=static, offset=both, stribeck_velocity=1e-9,
                weights=weights,
            )
        except ValueError as e:
            raise TooLittleExcitation(
                'the friction-velocity map',
                f'{e} with steady sliding (experiment '
                f'"staircase"; no steady sliding at {len(rejected)} speeds)',
            ) from None
        excess = STRIBECK_SIGNIFICANCE * max(line.rms, MIN_RESIDUAL)
        vs = slowest / (math.log(max(static - line.coulomb, 2 * excess) / excess)) ** (
            1.0 / line.stribeck_exponent
        )
        if fit is not None and (fit.stderr['stribeck_velocity']
                                < STRIBECK_MAX_REL_ERROR * fit.stribeck_velocity):
            # a curve fitted well but seen in its tail alone (a rise under STRIBECK_MIN_SHARE of
            # the drop) is no vs, but its own lies within the bound: the line's bound had stood
            # 0.1-0.5 % below the truth (draw 8 rig 10 of the belt population: the curve's
            # 0.49 mm/s for 0.48, the line's 0.47)
            vs = max(vs, fit.stribeck_velocity + 2.0 * fit.stderr['stribeck_velocity'])
        fit = dataclasses.replace(
            line, stribeck_velocity=vs, stderr={**line.stderr, 'stribeck_velocity': math.nan}
        )
    return fit, bounded


def one_way_maps(
    speeds, forces, weights, fit: FrictionFit, static: float, kn: Knowns
) -> list[FrictionFit | None]:
    """Return the map of each direction (+, -) on its own; None where it has too few speeds."""
    sides = []
    for sign in (1.0, -1.0):
        sel = np.sign(speeds) == sign
        try:
            sides.append(fit_friction_map(sign * speeds[sel], sign * (forces[sel] - fit.offset),
                                          kn.stribeck_exponent or None, static=static,
                                          weights=weights[sel]))
        except ValueError:
            sides.append(None)
    return sides


def presliding(d: ExperimentData, du: np.ndarray, mass: float, viscous: float, kn: Knowns,
               dt: float) -> tuple[PreslidingFit, slice]:
    """
    Identify sigma0, sigma1 from the longest force square wave that never moved the carriage.

    The drive is at rest. Returns the fit and the wave's samples.

    Alternating steps of one size at a steady rate: not a controller's force. The first and the
    last step, from rest on to the wave about the force that unloads the belt and back, may be of
    any size; where the carriage moved after the last, the wave ends before it.
    """
    rest = np.abs(d.drive_velocity) <= AT_REST
    jumps = np.flatnonzero(rest & (np.abs(du) >= SQUARE_MIN_STEP))
    groups = (np.split(jumps, np.flatnonzero(np.diff(jumps) > int(round(SQUARE_MAX_GAP / dt))) + 1)
              if jumps.size else [])
    wave = None
    for g in groups:
        steps, gaps = du[g[1:-1]], np.diff(g)
        square = (steps.size >= SQUARE_MIN_STEPS
                  and np.mean(np.sign(steps[1:]) != np.sign(steps[:-1])) > SQUARE_ALTERNATING
                  and np.std(np.abs(steps)) < SQUARE_REGULARITY * np.mean(np.abs(steps))
                  and np.std(gaps) < SQUARE_REGULARITY * np.mean(gaps))
        if not square:
            continue
        i = max(0, g[0] - 1)
        # with its return to rest, else without: the return leaves the belt's pull alone on the
        # contact, and a stiff belt the break-away ramps left stretched to near Fs crept the
        # carriage 3 counts there (2.1 kg, 156 kN/m, Fs 3.9 N against a pull of 3.7 N)
        for j in (min(len(d), g[-1] + int(np.median(gaps))), g[-1]):
            still = np.ptp(d.position[i:j]) <= PRESLIDING_MAX_COUNTS * kn.resolution * (1 + 1e-6)
            if still and (wave is None or j - i > wave[1] - wave[0]):
                wave = (i, j)
            if still:
                break
    if wave is None:
        raise TooLittleExcitation(
            'pre-sliding',
            'no force square wave below break-away with the drive at rest '
            '(experiment "presliding")',
        )
    i, j = wave
    return fit_presliding(
        d.effort[i:j], d.acceleration[i:j], mass, dt, kn.belt_stiffness, kn.belt_damping, viscous
    ), slice(i, j)


def fit_presliding_on_plant(pre: PreslidingFit, effort: np.ndarray, acceleration: np.ndarray,
                            mass: MassFit, fit: FrictionFit, kn: Knowns,
                            dt: float) -> tuple[PreslidingFit, bool]:
    """
    Return sigma0, sigma1 fitted on the package's plant to the pre-sliding wave, and if a bound.

    True with them where sigma0 is only a lower bound. The wave's force samples ``effort`` (N)
    drive the plant with the identified mass ``mass`` (kg, with its standard error) and friction
    map ``fit``, the belt of ``kn`` and the drive at rest, and scipy least squares matches its
    accelerations to the recorded ``acceleration`` (m/s^2, offsets removed) in sigma0 and
    sigma1. Their standard errors come from the Jacobian and from the mass's (the ring's
    frequency and decay fix the stiffness and damping in proportion to the mass). The linear ring
    fit ``pre`` gives the start; the LuGre contact is not the linear spring it takes (it read
    sigma0 3-7 % low, sigma1 20-25 % high).

    A ring between the Nyquist frequency and the sample rate samples as its alias below the
    Nyquist frequency, and differs from it only in the sign of its damped sine term; so the fit
    starts from the ring and from its mirror about the Nyquist frequency, and keeps the closer.
    Where they fit alike (their sums of squares within ``ALIAS_SEPARATION`` residual variances,
    near the Nyquist frequency), sigma0 is the lower of the two less ``BOUND_SIGMAS`` of its
    standard errors, a lower bound; unless both starts ended on one ring (their sigma0 within
    one standard error of each other), which is then identified.

    Raises ValueError where the estimates make no plant (RigConfig refuses them) or the plant's
    accelerations are not finite.
    """
    m, viscous = mass.mass, max(fit.viscous, 0.0)   # a negative sigma2 is noise
    base = carriage_plant(m, fit, kn.belt_stiffness, kn.belt_damping)
    u = np.asarray(effort, float)
    measured = np.asarray(acceleration, float) - np.mean(acceleration)

    def residual(q: np.ndarray) -> np.ndarray:   # q: log sigma0, log sigma1
        q = np.clip(q, *ranges)
        cfg = base.with_changes({'friction.sigma0': math.exp(q[0]),
                                 'friction.sigma1': math.exp(q[1])})
        plant = Plant(cfg.mechanics(), dt, cfg.sim.max_substep)
        plant.run(np.full(PLANT_SETTLE, u[0]))   # at rest under the wave's first force
        accel = plant.run(u)[:, STATE_COLUMNS.index('accel')]
        return accel - np.mean(accel) - measured
    mirror = m * (2.0 * math.pi * (1.0 / dt - pre.frequency)) ** 2 - kn.belt_stiffness
    damping = math.log(max(pre.sigma1, SIGMA1_FLOOR))
    # a trial step outside the ranges a rig takes had made no plant, and the whole fit fell back
    # to the linear one (draw 44: sigma0 0.01 N/m tried, sigma1 then 31-42 % off): outside them
    # the misfit is the edge's
    ranges = np.log(PLANT_FIT_RANGE)
    fits = [least_squares(residual, [math.log(s0), damping], diff_step=PLANT_FIT_STEP,
                          max_nfev=PLANT_FIT_EVALUATIONS)
            for s0 in (pre.sigma0, mirror) if s0 > 0]
    if not fits:
        raise ValueError('no positive bristle stiffness to start the fit from')
    for f in fits:
        f.x = np.clip(f.x, *ranges)
    fits.sort(key=lambda f: f.cost)
    best = fits[0]
    share = mass.stderr / m

    def stderrs(f) -> dict:   # of sigma0 and sigma1 (N/m, N s/m): the fit's and the mass's
        cov = covariance(f.jac, f.fun)
        q0, q1 = np.exp(f.x)
        return {'sigma0': math.hypot(q0 * math.sqrt(abs(cov[0, 0])),
                                     (q0 + kn.belt_stiffness) * share),
                'sigma1': math.hypot(q1 * math.sqrt(abs(cov[1, 1])),
                                     (q1 + kn.belt_damping + viscous) * share)}
    s0, s1 = np.exp(best.x)
    stderr = stderrs(best)
    variance = 2.0 * best.cost / max(1, best.fun.size - 2)
    alike = len(fits) > 1 and 2.0 * (fits[1].cost - best.cost) < ALIAS_SEPARATION * variance
    # both starts may end on one ring: a 485 Hz ring at 1 kHz, the ring and its mirror 13 % apart
    # in stiffness, came out at 0.9966 and 0.9967 of the truth from the two (errors of 1.3 %)
    alike = alike and abs(np.exp(fits[1].x[0]) - s0) > stderr['sigma0']
    aliases = ()
    if alike:   # the lower of the two, less BOUND_SIGMAS of its own error: a bound that holds
        aliases = tuple((*(float(v) for v in np.exp(f.x)), stderrs(f)) for f in fits)
        s0 = max(min(a[0] - BOUND_SIGMAS * a[2]['sigma0'] for a in aliases), 0.0)
        stderr['sigma0'] = math.nan
    frequency = math.sqrt((s0 + kn.belt_stiffness) / m) / (2.0 * math.pi)
    return dataclasses.replace(pre, sigma0=float(s0), sigma1=float(s1), stderr=stderr,
                               frequency=frequency, rms=float(math.sqrt(np.mean(best.fun ** 2))),
                               aliases=aliases), alike


def ring_bound(pre: PreslidingFit, mass: float, viscous: float, kn: Knowns,
               dt: float) -> tuple[PreslidingFit, bool]:
    """
    Return the linear ring fit, and whether its sigma0 is only a lower bound.

    For estimates that make no plant to fit on. A bound where the ring is not resolved at the
    sample rate (:data:`RING_MAX_SHARE`, :data:`RING_MAX_DAMPING`): sigma0 (N/m) is then at least
    the stiffness that, with the belt's, rings at ``RING_MAX_SHARE`` of the Nyquist frequency
    1 / (2 dt).
    """
    stiffness = pre.sigma0 + kn.belt_stiffness
    damping = pre.sigma1 + kn.belt_damping + viscous
    ratio = damping / (2.0 * math.sqrt(max(stiffness, 1e-12) * mass))
    edge = RING_MAX_SHARE * 0.5 / dt   # Hz
    if pre.frequency <= edge and ratio <= RING_MAX_DAMPING:
        return pre, False
    least = mass * (2.0 * math.pi * edge) ** 2 - kn.belt_stiffness
    return dataclasses.replace(
        pre, sigma0=max(pre.sigma0, least), stderr={**pre.stderr, 'sigma0': math.nan}
    ), True


def identify(data: ExperimentData, knowns: Knowns = Knowns()) -> Identification:
    """
    Find the experiments of :class:`~.experiments.ExperimentSuite` in ``data`` and fit each.

    Raises :class:`TooLittleExcitation` naming the experiment that is missing.
    """
    if len(data) < MIN_SAMPLES:
        raise TooLittleExcitation('any experiment', f'only {len(data)} samples')
    d, kn = data, knowns
    dt = float(np.median(np.diff(d.t)))
    belt = kn.belt_force(d.position, d.velocity, d.drive_position, d.drive_velocity)
    pull = d.effort + belt  # every force on the carriage but friction and inertia, N
    du = np.diff(d.effort, prepend=d.effort[0])  # force step of each sample, N
    steady = steady_steps(d, kn, dt)
    masses = inertia(d, pull, steady)
    mass = masses['measured'].mass
    fs_plus, fs_minus, window_rise = breakaway(d, pull, du, kn, dt)
    static = 0.5 * (fs_plus + fs_minus)
    # how well Fs is known: the halves' difference, the belt force of one count spread uniformly
    # over the count, or the ramp's rise over the window in which the slip shows (Fs 0.07 N, 0.8 %,
    # low on soft belts, 7 times the count's share: 0.01 N on 8.7 kN/m)
    static_stderr = max(abs(fs_plus - fs_minus) / 2.0,
                        kn.belt_stiffness * kn.resolution / np.sqrt(12.0), window_rise)
    speeds, forces, weights, rejected, xs, fs, _ = friction_points(d, pull, steady, mass, kn,
                                                                   dt)
    fit, bounded = friction_map(speeds, forces, weights, static, rejected, kn,
                                float(static_stderr))
    plus, minus = one_way_maps(speeds, forces, weights, fit, static, kn)
    pre, wave = presliding(d, du, mass, fit.viscous, kn, dt)
    try:
        pre, sigma0_bound = fit_presliding_on_plant(pre, d.effort[wave], d.acceleration[wave],
                                                    masses['measured'], fit, kn, dt)
        on_plant = True
    except ValueError:   # the estimates make no plant: the linear ring fit as it read
        pre, sigma0_bound = ring_bound(pre, mass, fit.viscous, kn, dt)
        on_plant = False
    # position dependence: what the map leaves over, along the travel (a speed misfit is not)
    rel = [f_ / fit.force(v) - 1.0 for f_, v in zip(fs, speeds)]
    ripple = position_dependence(np.concatenate(xs), np.concatenate([r - np.mean(r) for r in rel]))
    # vs from the held break-aways, fitted on the plant (the staircase's value or bound starts
    # the search, and stands where the transients do not pin vs down)
    stribeck = 'the estimates make no plant to fit the transients on'
    if not kn.fit_transients:
        stribeck = 'not fitted (fit_transients false)'
    elif on_plant:
        try:
            s = fit_stribeck(d, ramp_slips(d, du, kn, dt), masses['measured'], fit, pre,
                             sigma0_bound, kn, dt)
            fit = dataclasses.replace(fit, stribeck_velocity=s.stribeck_velocity,
                                      stderr={**fit.stderr, 'stribeck_velocity': s.stderr})
            bounded, stribeck = False, s
            if s.ring is not None:   # the transients ruled the other ring out: sigma0 is known
                s0, s1, stderr = s.ring
                pre = dataclasses.replace(
                    pre, sigma0=s0, sigma1=s1, stderr=stderr, aliases=(),
                    frequency=math.sqrt((s0 + kn.belt_stiffness) / mass) / (2.0 * math.pi))
                sigma0_bound = False
        except NotResolved as e:
            stribeck = str(e)
    return Identification(
        masses['measured'],
        masses.get('desired'),
        fit,
        plus,
        minus,
        (fs_plus, fs_minus),
        float(static_stderr),
        pre,
        ripple,
        speeds,
        forces,
        rejected,
        bounded,
        sigma0_bound,
        on_plant,
        stribeck,
    )
