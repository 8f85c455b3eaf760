"""
The Stribeck velocity fitted on the plant to the break-away transients: :func:`fit_stribeck`.

The speed staircase cannot hold the carriage where the Stribeck curve falls (a negative damping
that a 1 kHz loop on a 5 um transducer does not hold in steady sliding), so it gives vs only as
an upper bound. But every break-away passes through that curve: the suite holds the break-away
force while the carriage slips on the belt and sticks again (``experiment.breakaway_hold``).
Friction falls from Fs towards Fc as the slip speed passes vs and rises again as the carriage
stops, and that shapes the take-off and the stop that the accelerometer and the transducer
record at full rate. The package's own plant, given the identified mass, belt, Fc, sigma2,
sigma0 and sigma1 and the recorded force, reproduces the transient; vs is the value whose
transient matches the recorded one best.

Each ramp has parameters of its own besides vs: the belt's stretch where it starts, which the
quantised readings leave unknown by up to a count of each encoder, its Fs, which takes up any
friction ripple at its place, and the position's offset (the count the carriage stood in;
fitted in closed form). The moment of slip makes the misfit a narrow valley in Fs (at 4 N/s
narrower than a sample's rise, 4 mN), so for each vs tried a batch of plants first finds by
bisection the Fs at which the simulated slip shows at the recorded sample, for a few starting
stretches, then the best Fs on a fine grid about it; scipy's least squares fits from there, and
again from a scan of each ramp's Fs about its optimum where that finds a better point (the
valley's floor is rippled, and the least squares stops in a ripple). The
mass is fitted with them, from the inertia run's value and error: held at it, a mass error of
its standard error moved vs by 3-9 % on the identification study's sets. vs is the minimum of
that profile of the misfit (a profile likelihood) over a log grid, found between the least grid
point's neighbours by scipy's bounded Brent search; the fit's own standard error is the wider
side of the interval over which the misfit stays within its noise of the minimum (``brentq``
each side). The profile is no parabola: it can have a flat floor and a wall, and a parabola
through the grid's least points had put vs 5-30 % low. Where the simulated ramp creeps instead
of slipping, or slips before the recorded sample at any Fs, the misfit jumps, and what lies
beyond such a jump does not fit; but where it jumps moves with the other estimates, so a jump
within a grid step of the minimum gives no value. What the standard errors of
sigma0 and sigma1 move the minimum by is added to the error (those of Fc and sigma2 moved it by
under 0.1 %), and so is a systematic share, ``SYSTEMATIC``.

The samples are weighed by their noise: the transducer's count and noise, the accelerometer's
noise read from the rest before each ramp, and a timing error of ``JITTER`` times each signal's
slope (the moment of the stop, and the bristles' ring near the Nyquist frequency on a stiff
contact, move the samples about them by far more than the noise for a shift of a fraction of a
sample).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np
from scipy.optimize import brentq, least_squares, minimize_scalar

from ..model.plant import STATE_COLUMNS, Plant
from ..rig.config import RigConfig
from .data import ExperimentData, Knowns
from .estimators import FrictionFit, MassFit, PreslidingFit, carriage_plant

# the plant's states the rig records: the carriage's position and acceleration
RECORDED = [STATE_COLUMNS.index('x'), STATE_COLUMNS.index('accel')]
SETTLE = 200          # samples over which the plant is loaded with the window's first force
BEFORE = 150          # samples of the ramp before its slip in the window
AFTER = 240           # samples from the slip on (the slip on the belt, the stop, where it rests)
MIN_AFTER = 50        # a ramp whose force was held fewer samples after its slip is left out
MOVED = 3             # counts from the window's start that make the slip's sample
ALIGN_PASSES = 4      # passes of the bisection of each ramp's Fs on its slip sample
ALIGN_POINTS = 9      # plants per vs and pass
GRID = 7              # vs on the profile's log grid ...
SEARCH = (1 / 30, 2.0)   # ... over these shares of the start (the staircase's vs or its bound)
LOG_TOLERANCE = 0.01  # of log vs: the minimum and the interval's edges are found to this
INNER_EVALUATIONS = 40   # least-squares evaluations per vs, per ramp fitted
RESCANS = 3           # at most this many restarts of the least squares from a scan (_rescanned)
RESCAN_RISES = 3.0    # the scan of each ramp's margin spans this many samples' rise either way,
RESCAN_POINTS = 24    # on this many points (besides the optimum's own)
RESCAN_GAIN = 1e-3    # relative: a scanned point this much better than the optimum restarts it
STRETCH_SPAN = 20e-6  # m: the belt's stretch is free within this of the readings' value
STRETCH_START = 8.0   # um: the starts of the ramp's fit span this either way (a count of each
STRETCHES = 5         # encoder and their noise), on this many points ...
FINE_POINTS = 21      # ... and Fs on this many about the one aligned on the slip
JITTER = 1e-4         # s: timing error of a sample (see the module)
ACCEL_FLOOR = 1e-4    # m/s^2: the accelerometer's noise is at least this
GAP = 0.1             # relative: a sample period this far off the median is a gap
# misfit per sample over its noise above which the plant does not fit: the 15 fits population
# draw 0 gives reach 0.81-1.28 (every one within 15 %), and one at 1.57 had claimed -70 % +- 1.5 %
# (rig 3, seed 1: a drop of 0.3 N whose slip reaches 1.4 vs, the other parameters' small errors
# taken up by vs)
MAX_CHI2 = 1.3
MAX_REL_ERROR = 0.5   # a vs with a larger relative standard error is not resolved
# a fit whose slips reach less than this many times its vs is not resolved: friction hardly
# falls in them, and a profile without information had shown a minimum there (population draw
# 0, rig 15: a slip of 0.3 vs, vs claimed -58 % +- 8 %)
SLIP_OVER_VS = 3.0
# misfit per sample above the least beyond which a point of the profile is past a jump, not on the
# valley's wall (a vs known to 0.5 % rises 1.4 per sample a third of a grid step off, 12 a step;
# the jumps seen were 30 to 24000)
JUMP = 10.0
NUISANCE_STEP = 1 / 3  # grid steps either side of the minimum at which a moved parameter is tried
# relative: what the fit leaves out, added to its error. The three sets' means over 10 seeds
# are -2.2, +1.1 and -2.4 % (with a parabola through the grid in place of the profile's own
# minimum they had been -7.0, -6.8 and -0.1 %)
SYSTEMATIC = 0.05


@dataclass(frozen=True)
class StribeckFit:
    """vs from the break-away transients, its standard error, and how the fit went."""

    stribeck_velocity: float   # m/s
    stderr: float              # m/s: the fit's and the other parameters' errors together
    fit_stderr: float          # m/s: the fit's own (the profile's curvature; a jump's distance)
    ramps: int                 # break-away transients fitted
    chi2: float                # misfit per sample over its noise (about 1 for a good fit)
    left_out: tuple[str, ...]  # why ramps were left out, one line each
    # where sigma0 was only a bound: the ring (sigma0 N/m, sigma1 N s/m, their standard errors)
    # the transients kept, the other of those that fit the pre-sliding wave alike ruled out
    ring: tuple | None = None


class NotResolved(ValueError):
    """The transients do not pin vs down; the message says why."""


class DoesNotFit(NotResolved):
    """The plant, at its best vs, does not reproduce the transients."""


class _Ramp:
    """One held break-away: its samples, their noise, and the plant's misfit to them."""

    def __init__(self, d: ExperimentData, w: slice, sign: float, kn: Knowns, dt: float,
                 accel_noise: float, static: float):
        self.d, self.w, self.sign, self.dt = d, w, sign, dt
        self.static = static
        self.measured = np.stack([d.position[w], d.acceleration[w]], axis=1)
        self.reach = MOVED * kn.resolution * (1 - 1e-6)
        self.slip = int(self._slip(self.measured[:, :1])[0])
        # N: the ramp's rise per sample up to its slip
        self.rise = max(abs(float(np.mean(np.diff(d.effort[w][:max(2, self.slip)])))), 1e-6)
        slope = np.gradient(self.measured, dt, axis=0)
        noise = np.array([math.hypot(kn.resolution / math.sqrt(12.0), kn.position_noise),
                          accel_noise])
        self.scale = np.hypot(noise, JITTER * slope)[:, :, None]

    def _slip(self, x: np.ndarray) -> np.ndarray:
        """Return the first sample at which ``x`` (samples, machines) moved ``MOVED`` counts."""
        moved = self.sign * (x - x[:1]) >= self.reach
        return np.where(moved.any(axis=0), np.argmax(moved, axis=0), x.shape[0])

    def simulate(self, base: RigConfig, vs, fs, stretch, mass=None,
                 samples: int | None = None) -> np.ndarray:
        """
        Return the plant's position (m) and acceleration (m/s^2): (samples, 2, machines).

        One machine per element of ``vs`` (m/s), ``fs`` (N), ``stretch`` (m: the belt's
        stretch off the readings' at the window's start, the ramp's way) and ``mass`` (kg;
        None: the base's), over the window's first ``samples`` (None: all). The plant starts at
        rest where the carriage stood before the window, its load brought from none to the one
        before the window over ``SETTLE`` samples (a load above Fc put on at once slips a LuGre
        contact); then each recorded force acts over the period that ends at its sample.
        """
        d, i = self.d, self.w.start
        changes = {
            'friction.stribeck_velocity': np.array(vs, float),
            'friction.static': np.maximum(np.array(fs, float), base.friction.coulomb * (1 + 1e-6))}
        if mass is not None:
            changes['carriage.mass'] = np.array(mass, float)
        cfg = base.with_changes(changes)
        plant = Plant(cfg.mechanics(), self.dt, cfg.sim.max_substep)
        s = d.drive_position[i - 1] - d.position[i - 1] + self.sign * np.asarray(stretch, float)
        plant.reset(d.position[i - 1], stretch=s)
        belt = np.broadcast_to(cfg.belt.stiffness * s, plant.shape)   # N: its pull, cancelled
        share = 0.5 * (1.0 - np.cos(np.pi * np.arange(1, SETTLE + 1) / SETTLE))
        load = -belt + (d.effort[i - 1] + belt) * share.reshape((-1,) + (1,) * belt.ndim)
        plant.run(load)
        return plant.run(d.effort[self.w][:samples])[:, RECORDED]

    def peak_speed(self, base: RigConfig, vs: float) -> float:
        """Return the fastest the plant slips at ``vs`` (m/s) from its start there, m/s."""
        fs, um = self.aligned(base, np.array([vs]))[0]
        x = self.simulate(base, [vs], [fs], [um * 1e-6])[:, 0, 0]
        return float(np.max(self.sign * np.gradient(x, self.dt)))

    def residual(self, base: RigConfig, vs: float, q: np.ndarray, mass: np.ndarray) -> np.ndarray:
        """
        Misfits over their noise, (points, machines).

        ``q`` rows: (margin: Fs less the stretch's pull, N; stretch, um); ``mass`` (kg) per row.
        """
        q = np.atleast_2d(q)
        stretch = q[:, 1] * 1e-6
        fs = q[:, 0] + base.belt.stiffness * stretch
        y = self.simulate(base, np.full(len(q), vs), fs, stretch, mass)
        r = (y - self.measured[:, :, None]) / self.scale
        # where the carriage stood is known to a count: the position's offset is fitted too (a
        # weighted mean; its quantisation error is one and the same while the carriage is stuck)
        w = self.scale[:, 0] ** -1.0
        r[:, 0] -= w * (np.sum(w * r[:, 0], axis=0) / np.sum(w * w, axis=0))
        return r.reshape(-1, len(q))

    def aligned(self, base: RigConfig, vs: np.ndarray) -> list[tuple[float, float]]:
        """
        Per vs (m/s), the start of the ramp's own fit: (Fs N, stretch um).

        On a grid of stretches (``STRETCHES``), the Fs at which the simulated slip shows at the
        recorded sample (a bisection), and of those the one whose transient fits best: the
        misfit is a narrow valley in both, and a gradient step from far off is lost in it.
        """
        stretch = np.linspace(-STRETCH_START, STRETCH_START, STRETCHES) * 1e-6
        n = vs.size * stretch.size
        vv, ss = (a.ravel() for a in np.meshgrid(vs, stretch, indexing='ij'))
        lo = np.full(n, base.friction.coulomb * (1 + 1e-6))
        hi = np.full(n, 1.5 * self.static)
        rows = np.arange(n)
        for _ in range(ALIGN_PASSES):
            fs = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, ALIGN_POINTS)
            # up to the recorded slip's sample: whether each plant slipped by then is all a pass
            # asks (the samples after it were 40 % of the passes' plant time)
            y = self.simulate(base, np.repeat(vv, ALIGN_POINTS), fs.ravel(),
                              np.repeat(ss, ALIGN_POINTS), samples=self.slip + 1)
            t = self._slip(y[:, 0])
            # an Fs so low that the plant slipped while it was loaded slipped before the window
            t[self.sign * (y[0, 0] - self.d.position[self.w.start - 1]) >= self.reach] = 0
            t = t.reshape(n, ALIGN_POINTS)
            k = np.clip(np.sum(t <= self.slip, axis=1) - 1, 0, ALIGN_POINTS - 2)
            lo, hi = fs[rows, k], fs[rows, k + 1]
        # the slip's sample leaves Fs open by a sample's rise of the ramp, and the valley is
        # narrower: the best of a fine grid over two samples' rise either way
        fs = 0.5 * (lo + hi)[:, None] + self.rise * np.linspace(-2.0, 2.0, FINE_POINTS)
        y = self.simulate(base, np.repeat(vv, FINE_POINTS), fs.ravel(),
                          np.repeat(ss, FINE_POINTS))
        r = (y - self.measured[:, :, None]) / self.scale
        cost = np.sum(r ** 2, axis=(0, 1)).reshape(vs.size, stretch.size * FINE_POINTS)
        best = np.argmin(cost, axis=1)
        fs = fs.reshape(vs.size, stretch.size * FINE_POINTS)
        return [(float(fs[i, b]), float(stretch[b // FINE_POINTS] * 1e6))
                for i, b in enumerate(best)]


def _joint(ramps: list[_Ramp], base: RigConfig, vs: float, starts: list[tuple[float, float]],
           mass: MassFit) -> float:
    """
    Return the least misfit at ``vs`` (m/s), each ramp's margin and stretch and the mass fitted.

    The mass (from the inertia run, with its standard error as a prior) scales every
    acceleration of the transients, and vs shapes them: held at its estimate, a mass error of
    its standard error moved vs by 3-9 % on the identification study's sets, so the transients
    refine it with vs. ``starts``: each ramp's (Fs N, stretch um) to start from. The parameters:
    the log of the mass over its estimate, then a margin (N) and a stretch (um) per ramp. Where a
    scan of the margins about the optimum finds a better point (:func:`_rescanned`), the least
    squares starts again from it, up to ``RESCANS`` times.
    """
    share = max(mass.stderr / mass.mass, 1e-6)
    n = len(ramps)
    steps = [1e-4 * share]
    for r in ramps:
        steps += [1e-5 * r.static, 1e-3]
    steps = np.array(steps)

    def rows(p: np.ndarray, r: int, moved: bool) -> tuple[np.ndarray, np.ndarray]:
        q = p[1 + 2 * r:3 + 2 * r]
        if not moved:
            return q[None], np.array([mass.mass * math.exp(p[0])])
        qs = np.array([q, q + [steps[1 + 2 * r], 0.0], q + [0.0, steps[2 + 2 * r]], q])
        ms = mass.mass * np.exp(p[0] + np.array([0.0, 0.0, 0.0, steps[0]]))
        return qs, ms

    def f(p):
        parts = [ramp.residual(base, vs, *rows(p, r, False))[:, 0]
                 for r, ramp in enumerate(ramps)]
        return np.concatenate(parts + [[p[0] / share]])

    def jac(p):
        blocks = []
        for r, ramp in enumerate(ramps):
            res = ramp.residual(base, vs, *rows(p, r, True))
            block = np.zeros((res.shape[0], p.size))
            block[:, 0] = (res[:, 3] - res[:, 0]) / steps[0]
            block[:, 1 + 2 * r] = (res[:, 1] - res[:, 0]) / steps[1 + 2 * r]
            block[:, 2 + 2 * r] = (res[:, 2] - res[:, 0]) / steps[2 + 2 * r]
            blocks.append(block)
        prior = np.zeros((1, p.size))
        prior[0, 0] = 1.0 / share
        return np.vstack(blocks + [prior])
    span = STRETCH_SPAN * 1e6   # um
    lo = np.array([-5 * share] + [v for _ in ramps for v in (0.5 * base.friction.coulomb, -span)])
    hi = np.array([5 * share] + [v for r in ramps for v in (1.5 * r.static, span)])
    k = base.belt.stiffness * 1e-6   # N per um of stretch
    p0 = np.clip(np.concatenate([[0.0], np.ravel([[fs - k * um, um] for fs, um in starts])]),
                 lo + 1e-12, hi - 1e-12)
    scale = np.concatenate([[share]] + [[1e-3 * r.static, 1.0] for r in ramps])
    best = None
    for _ in range(1 + RESCANS):
        out = least_squares(f, p0, jac=jac, bounds=(lo, hi), x_scale=scale,
                            max_nfev=INNER_EVALUATIONS * n)
        if best is not None and not out.cost < best.cost:
            break
        best = out
        p0 = _rescanned(ramps, base, vs, out.x, mass.mass * math.exp(out.x[0]), lo, hi)
        if p0 is None:
            break
    return 2.0 * best.cost


def _rescanned(ramps: list[_Ramp], base: RigConfig, vs: float, p: np.ndarray, mass: float,
               lo: np.ndarray, hi: np.ndarray) -> np.ndarray | None:
    """
    Return ``p`` with each ramp's margin moved to the best of a scan about it; None if none is.

    ``p``: :func:`_joint`'s parameters at its least-squares optimum, ``mass`` (kg) the one
    fitted. The misfit's valley in each ramp's margin is narrower than a sample's rise of the
    ramp and rippled along its floor, and the least squares stops in a ripple: on draw 37's rig
    8 the misfit per sample over vs jumped between 0.8 and 1.6 from one point to the next, a
    better point lying 9 mN off in margin (a 91 kN/m belt's pull of 0.1 um). The scan spans
    ``RESCAN_RISES`` samples' rise either way on ``RESCAN_POINTS``, each ramp's in one batch.
    """
    grid = np.linspace(-RESCAN_RISES, RESCAN_RISES, RESCAN_POINTS)
    moved, q = False, p.copy()
    for r, ramp in enumerate(ramps):
        margin, um = p[1 + 2 * r], p[2 + 2 * r]
        margins = np.clip(margin + ramp.rise * np.concatenate([[0.0], grid]),
                          lo[1 + 2 * r], hi[1 + 2 * r])
        rows = np.stack([margins, np.full(margins.size, um)], axis=1)
        cost = np.sum(ramp.residual(base, vs, rows, np.full(margins.size, mass)) ** 2, axis=0)
        k = int(np.argmin(cost))
        if cost[k] < (1.0 - RESCAN_GAIN) * cost[0]:
            q[1 + 2 * r], moved = margins[k], True
    return q if moved else None


def _profile(ramps: list[_Ramp], base: RigConfig, q: np.ndarray, mass: MassFit) -> np.ndarray:
    """Return the least misfit per log vs in ``q``, from each ramp's aligned start."""
    starts = [ramp.aligned(base, np.exp(q)) for ramp in ramps]
    return np.array([_joint(ramps, base, math.exp(x), [s[i] for s in starts], mass)
                     for i, x in enumerate(q)])


def _valley(profile: Callable[[float], float], q: np.ndarray, cost: np.ndarray,
            points: int) -> tuple[float, float, float, float]:
    """
    Return the profile's minimum (log vs), its misfit, and how far the misfit's noise reaches.

    ``profile(x)``: the least misfit at log vs ``x``; ``q``, ``cost``: the grid and its misfits
    (a least point at its edge gives no value); ``points``: the samples fitted. The minimum is
    scipy's bounded Brent search between the least point's neighbours, to ``LOG_TOLERANCE``.
    The reach (below, above; of log vs) is where the misfit has risen by its noise, the
    residuals' variance per sample (at least 1): a profile likelihood's interval, found by
    ``brentq`` on each side. The profile need not be a parabola: with a force added after the
    slip it had a floor and a wall, flat from 0.8 to 1.25 times the truth and past a jump at
    1.5, and a parabola through the grid's least points put vs 29 % below the truth (draw 0, rig
    6, every other parameter true); Brent's minimum is the profile's own.

    A jump (the simulated ramp creeps instead of slipping, or slips before the recorded sample
    at any Fs) makes the misfit rise by orders of magnitude, and where it lies moves with the
    other estimates: the truth can lie beyond it. So a point more than ``JUMP`` per sample above
    the least within a grid step of the minimum gives no value, and so does a valley with no
    point on one side of its minimum. Taking the interval up to such a jump had given +108 %
    +- 18 % (population draw 0, rig 14, seed 2: a jump between the truth and the minimum), and
    a least point beside a jump +48 % +- 10 % (draw 21, rig 17).
    """
    k = int(np.argmin(cost))
    if k in (0, q.size - 1):
        edge = 'below' if k == 0 else 'above'
        raise NotResolved(f'the best fit lies at the search\'s edge ({edge} '
                          f'{math.exp(q[k]):.3g} m/s)')
    seen = dict(zip(q.tolist(), cost.tolist()))

    def at(x: float) -> float:
        if x not in seen:
            seen[x] = float(profile(x))
        return seen[x]

    def evaluated() -> tuple[np.ndarray, np.ndarray]:
        xs = np.array(sorted(seen))
        return xs, np.array([seen[x] for x in xs])
    minimize_scalar(at, bounds=(q[k - 1], q[k + 1]), method='bounded',
                    options={'xatol': LOG_TOLERANCE})
    xs, cs = evaluated()
    best = float(xs[np.argmin(cs)])
    least = float(cs.min())
    jumped = least + JUMP * points   # a point above this lies past a jump
    smooth = cs <= jumped
    for side, where in (('below', xs < best), ('above', xs > best)):
        if not np.any(where & smooth):
            raise NotResolved(f'the misfit jumps {side} its least point ({math.exp(best):.3g} '
                              'm/s) at once: no valley to take vs and its error from')
    level = least + max(1.0, least / points)
    reach = []
    for where in (xs < best, xs > best):
        beyond = xs[where & (cs > level)]
        if not beyond.size:
            raise NotResolved('the misfit does not rise by its noise on one side of its least '
                              f'point ({math.exp(best):.3g} m/s) within the search: the '
                              'transients do not pin vs down')
        edge = beyond.max() if where[0] else beyond.min()
        x = brentq(lambda x: at(x) - level, edge, best, xtol=LOG_TOLERANCE)
        reach.append(abs(x - best))
    # after the interval's searches, which converge on a jump that lies before the noise's level
    xs, cs = evaluated()
    near = xs[(cs > jumped) & (np.abs(xs - best) <= q[k + 1] - q[k])]
    if near.size:
        raise NotResolved(f'the misfit jumps within a grid step of its least point '
                          f'({math.exp(best):.3g} m/s, the jump at {math.exp(near[0]):.3g} m/s): '
                          'where it jumps moves with the other estimates')
    return best, least, reach[0], reach[1]


def held_ramps(d: ExperimentData, ramps: list[tuple[float, int, int, int]], kn: Knowns,
               dt: float, static: float) -> tuple[list[_Ramp], list[str]]:
    """
    Return the held break-aways of ``ramps`` in ``d`` to fit, and why the others are left out.

    ``ramps``: :func:`~.detection.ramp_slips`'s (sign, start, stop, slip); ``static``: Fs (N),
    whose 1.5 times bounds each ramp's. A ramp held too briefly after its slip, or with a gap or
    a non-finite sample in its window, is left out and named. Raises :class:`NotResolved` where
    none is left.
    """
    kept, left_out = [], []
    for sign, i, j, slip in ramps:
        end = min(j, slip + AFTER, len(d))   # j: the first sample past the ramp and its hold
        w = slice(max(i, slip - BEFORE), end)
        where = f'the {"+" if sign > 0 else "-"} ramp at {d.t[i]:.2f} s'
        t = d.t[w.start - 1:w.stop]
        if w.start < 1 or w.stop - slip < MIN_AFTER:
            left_out.append(f'{where} was not held after its slip')
        elif np.any(np.abs(np.diff(t) - dt) > GAP * dt):
            left_out.append(f'{where} has a gap in its samples')
        elif not all(np.all(np.isfinite(a[w.start - 1:w.stop]))
                     for a in (d.position, d.drive_position, d.acceleration, d.effort)):
            left_out.append(f'{where} has a non-finite sample')
        else:
            kept.append((sign, w))
    if not kept:
        raise NotResolved('no break-away held after its slip to fit'
                          + (f' ({"; ".join(left_out)})' if left_out else ''))
    # the accelerometer's noise, from the rest before each window (the carriage stuck)
    accel = max(ACCEL_FLOOR, float(np.median(
        [np.std(d.acceleration[max(0, w.start - BEFORE):w.start]) for _, w in kept])))
    rs = [_Ramp(d, w, sign, kn, dt, accel, static) for sign, w in kept]
    return rs, left_out


def fit_stribeck(d: ExperimentData, ramps: list[tuple[float, int, int, int]], mass: MassFit,
                 fit: FrictionFit, pre: PreslidingFit, pre_bound: bool, kn: Knowns,
                 dt: float) -> StribeckFit:
    """
    Fit vs (m/s) on the plant to the held break-aways ``ramps`` in ``d``; see the module.

    ``ramps``: :func:`~.detection.ramp_slips`'s (sign, start, stop, slip). ``mass``, ``fit``
    (the staircase's map, whose vs or bound starts the search), ``pre`` (sigma0, sigma1;
    ``pre_bound``: sigma0 only a lower bound) and ``kn`` (belt, counts) make the plant. A ramp
    held too briefly after its slip, or with a gap or a non-finite sample in its window, is left
    out and named.

    Where sigma0 is only a bound, the rings that fit the pre-sliding wave alike (``pre.aliases``)
    are each fitted. A ring on which the plant does not reproduce the transients is ruled out
    (the ring 3.7 times too stiff misfit them 2.1 and 2.6 times the noise per sample on draw 0's
    rig 2); vs is that of the one left, which the fit names (``ring``: sigma0 is then
    identified), or the mean of the logarithms of both, its error widened by half their spread
    (:func:`_either`).

    Raises :class:`NotResolved` with the reason where no ramp is left, sigma0 is only a bound
    without its rings, the fit on a ring the transients do not rule out is not resolved, the
    plant does not reproduce the transients, the best fit lies at the search's edge, the misfit
    jumps within a grid step of its least point or has no minimum, the slips reach less than
    ``SLIP_OVER_VS`` times the vs fitted, or vs's standard error exceeds ``MAX_REL_ERROR``.
    """
    rs, left_out = held_ramps(d, ramps, kn, dt, fit.static)
    if not pre_bound:
        return _fit(rs, mass, fit, pre, kn, tuple(left_out))
    if not pre.aliases:
        raise NotResolved('sigma0 is only a lower bound, and the transients move vs with it')
    fits, kept_rings, misfits = [], [], []
    for ring in pre.aliases:
        sigma0, sigma1, stderr = ring
        which = (f'with sigma0 at {sigma0:.3g} N/m, one of the rings that fit the pre-sliding '
                 'wave alike')
        try:
            fits.append(_fit(rs, mass, fit, replace(pre, sigma0=sigma0, sigma1=sigma1,
                                                    stderr=stderr), kn, tuple(left_out)))
            kept_rings.append(ring)
        except DoesNotFit as e:   # the transients rule this ring out
            misfits.append(f'{which}: {e}')
        except NotResolved as e:
            raise NotResolved(f'{which}: {e}') from None
    if not fits:
        raise DoesNotFit('; '.join(misfits))
    if len(fits) > 1:
        return _either(fits)
    return replace(fits[0], ring=kept_rings[0])   # the other ring ruled out


def transient_plant(mass: MassFit, fit: FrictionFit, pre: PreslidingFit,
                    kn: Knowns) -> RigConfig:
    """Return the identified rig the transients are fitted on: the carriage set, its bristles."""
    return carriage_plant(mass.mass, fit, kn.belt_stiffness, kn.belt_damping).with_changes(
        {'friction.sigma0': pre.sigma0, 'friction.sigma1': max(pre.sigma1, 0.0)})


def _fit(rs: list[_Ramp], mass: MassFit, fit: FrictionFit, pre: PreslidingFit, kn: Knowns,
         left_out: tuple[str, ...]) -> StribeckFit:
    """Return vs fitted to the ramps ``rs`` on the plant of ``mass``, ``fit``, ``pre``, ``kn``."""
    base = transient_plant(mass, fit, pre, kn)
    start = math.log(fit.stribeck_velocity)
    q = np.linspace(start + math.log(SEARCH[0]), start + math.log(SEARCH[1]), GRID)
    cost = _profile(rs, base, q, mass)
    points = sum(r.measured.size for r in rs)
    best, least, below, above = _valley(
        lambda x: float(_profile(rs, base, np.array([x]), mass)[0]), q, cost, points)
    chi2 = least / points
    if not chi2 <= MAX_CHI2:
        raise DoesNotFit(f'the plant does not reproduce the transients (misfit {chi2:.3g} '
                         'times the noise per sample)')
    scale = max(1.0, chi2)   # the noise as the residuals say, never less
    fit_err = max(below, above)   # of log vs: the wider side of the interval
    # what the other experiments' errors move the minimum by: each parameter moved by its error,
    # the profile's slope it adds over its curvature (the misfit's noise over fit_err squared)
    h = NUISANCE_STEP * (q[1] - q[0])
    around = best + np.array([-h, h])
    here = _profile(rs, base, around, mass)
    shifts = []
    for name, value, err in (('friction.sigma0', pre.sigma0, pre.stderr.get('sigma0')),
                             ('friction.sigma1', pre.sigma1, pre.stderr.get('sigma1'))):
        if err is None or not math.isfinite(err) or err <= 0.0:
            continue
        moved = base.with_changes({name: value + err})
        c = _profile(rs, moved, around, mass) - here
        shifts.append(-(c[1] - c[0]) / (2.0 * h) * fit_err ** 2 / (2.0 * scale))
    err = math.sqrt(fit_err ** 2 + sum(s * s for s in shifts) + SYSTEMATIC ** 2)
    vs = math.exp(best)
    peak = max(ramp.peak_speed(base, vs) for ramp in rs)
    if not peak >= SLIP_OVER_VS * vs:
        raise NotResolved(f'the slips reach {peak:.3g} m/s, under {SLIP_OVER_VS:g} times the '
                          f'vs fitted ({vs:.3g} m/s): friction hardly falls in them')
    if not err <= MAX_REL_ERROR:
        raise NotResolved(f'vs {vs:.3g} m/s with a standard error of {err:.0%}: the transients '
                          'do not pin it down')
    return StribeckFit(vs, vs * err, vs * fit_err, len(rs), chi2, left_out)


def _either(fits: list[StribeckFit]) -> StribeckFit:
    """
    Return vs where the truth's sigma0 is one of the rings that fit the pre-sliding wave alike.

    ``fits``: vs fitted on each ring. The transients need not tell the rings apart, so vs is the
    mean of their logarithms, and half their spread is added to the larger relative error (the
    truth lies near one of them). Raises :class:`NotResolved` where that error exceeds
    ``MAX_REL_ERROR``.
    """
    q = np.log([f.stribeck_velocity for f in fits])
    spread = 0.5 * float(np.ptp(q))
    err = math.hypot(max(f.stderr / f.stribeck_velocity for f in fits), spread)
    vs = math.exp(float(np.mean(q)))
    if not err <= MAX_REL_ERROR:
        raise NotResolved(f'vs {vs:.3g} m/s with a standard error of {err:.0%}: the rings that '
                          'fit the pre-sliding wave alike give '
                          + ' and '.join(f'{f.stribeck_velocity:.3g}' for f in fits) + ' m/s')
    fit_err = math.hypot(max(f.fit_stderr / f.stribeck_velocity for f in fits), spread)
    return StribeckFit(vs, vs * err, vs * fit_err, fits[0].ramps, max(f.chi2 for f in fits),
                       fits[0].left_out)
