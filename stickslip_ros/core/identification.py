"""Friction and inertia estimators from sampled experiments (numpy, scipy; no ROS).

- :func:`steady_segments`: the stretches of a constant-velocity run where the
  speed has settled;
- :func:`fit_friction_map`: Coulomb + Stribeck + viscous fitted to (speed,
  friction force) points by scipy least squares, both directions at once or
  each on its own, with standard errors from the Jacobian;
- :func:`estimate_mass`: the mass from force and acceleration, with the
  desired acceleration standing in for an unmeasured one (the paper's way);
- :func:`breakaway_force`: the force at which a slowly ramped carriage starts
  to move.

Forces in N, speeds in m/s, accelerations in m/s^2, positions in m.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm
from scipy.optimize import least_squares
from scipy.signal import lfilter, lombscargle, ss2tf

from .param_file import to_yaml


def steady_segments(t, v, min_duration: float = 0.2, tolerance: float = 0.05, floor: float = 1e-4,
                    persist: int = 20) -> list[tuple[int, int]]:
    """Index ranges [i, j) where the speed stays near its median for at least ``min_duration`` s.

    Near: within ``tolerance`` times |median|, or ``floor`` m/s (the noise of a
    speed estimate from a 5 um transducer). A segment ends when ``persist``
    samples in a row leave the band (single noisy samples do not end it), so
    a staircase of commanded speeds gives one segment per step.
    """
    t, v = np.asarray(t, float), np.asarray(v, float)
    out = []
    i, n = 0, len(v)
    while i < n:
        j, ref, outside = i + 1, v[i], 0
        while j < n:
            band = max(tolerance * abs(ref), floor)
            outside = outside + 1 if abs(v[j] - ref) > band else 0
            if outside >= persist:
                break
            if outside == 0 and (j - i) % 50 == 0:
                ref = np.median(v[i:j + 1])     # follow the level as the segment grows
            j += 1
        end = j - outside + 1 if outside >= persist else j
        if t[end - 1] - t[i] >= min_duration:
            out.append((i, end))
        i = end
    return out


@dataclass(frozen=True)
class FrictionFit:
    """A fitted friction-velocity map: the parameters, their standard errors, the residual RMS."""

    coulomb: float               # Fc, N
    static: float                # Fs, N
    stribeck_velocity: float     # vs, m/s
    viscous: float               # sigma2, N s/m
    stribeck_exponent: float     # delta (fixed or fitted)
    stderr: dict                 # name -> standard error, same units
    rms: float                   # residual RMS, N
    points: int
    offset: float = 0.0          # constant force fitted with the map, N

    def force(self, v):
        """The fitted map at speeds v (m/s), N (offset included)."""
        return _model((self.coulomb, self.static, self.stribeck_velocity, self.viscous), np.asarray(v, float),
                      self.stribeck_exponent) + self.offset

    def as_params(self) -> dict:
        """The ``friction.*`` parameter values (ROS names)."""
        return {'friction.coulomb': self.coulomb, 'friction.static': self.static,
                'friction.stribeck_velocity': self.stribeck_velocity, 'friction.viscous': self.viscous,
                'friction.stribeck_exponent': self.stribeck_exponent}


def _model(p, v, delta):
    fc, fs, vs, s2 = p
    return np.sign(v) * (fc + (fs - fc) * np.exp(-np.abs(v / vs) ** delta)) + s2 * v


def fit_friction_map(v, f, stribeck_exponent: float | None = 2.0, static: float | None = None,
                     offset: bool = False, stribeck_velocity: float | None = None) -> FrictionFit:
    """Fit F(v) = sign(v) (Fc + (Fs - Fc) exp(-|v/vs|^delta)) + sigma2 v (+ c0) to speeds v and forces f.

    Use the points of one direction for an asymmetric map, or both for a
    symmetric one. ``stribeck_exponent`` None fits delta as well; ``static``
    fixes Fs (N) at a value measured apart (the break-away force), since steady
    sliding below a few vs is not stable and the curve's top is not seen in
    a speed sweep; ``stribeck_velocity`` fixes vs (m/s); ``offset`` fits a
    constant force c0 (N) as well, a belt preload or a force-sensor offset,
    seen in both directions alike. The standard errors come from the residual
    variance and (J^T J)^-1.
    """
    v, f = np.asarray(v, float), np.asarray(f, float)
    distinct = np.unique(np.round(np.abs(v), 12)).size
    if v.size < 5 or distinct < 4:
        raise ValueError(f'too little excitation: {v.size} points at {distinct} distinct speeds (need 4 or more)')
    slow = np.abs(v) <= np.percentile(np.abs(v), 25)
    fast = np.abs(v) >= np.percentile(np.abs(v), 75)
    s2 = max(0.0, np.polyfit(np.abs(v[fast]), np.abs(f[fast]), 1)[0]) if np.ptp(np.abs(v[fast])) > 0 else 0.0
    fc0 = max(1e-3, np.median(np.abs(f[fast]) - s2 * np.abs(v[fast])))
    # name, start, lower, upper bound, fixed value (None: fitted)
    table = [('coulomb', fc0, 0.0, np.inf, None),
             ('static', max(fc0 * 1.05, np.max(np.abs(f[slow]))), 0.0, np.inf, static),
             ('stribeck_velocity', np.min(np.abs(v)), 1e-9, np.inf, stribeck_velocity),
             ('viscous', s2, 0.0, np.inf, None),
             ('stribeck_exponent', 2.0, 0.2, 10.0, stribeck_exponent),
             ('offset', 0.0, -np.inf, np.inf, None if offset else 0.0)]
    free = [row for row in table if row[4] is None]
    names = [row[0] for row in free]

    def unpack(p):
        values = {name: fixed for name, _, _, _, fixed in table}
        values.update(zip(names, p))
        return values

    def residual(p):
        q = unpack(p)
        return _model((q['coulomb'], q['static'], q['stribeck_velocity'], q['viscous']), v,
                      q['stribeck_exponent']) + q['offset'] - f
    lo, hi = np.array([r[2] for r in free]), np.array([r[3] for r in free])
    x0 = np.clip([r[1] for r in free], lo + 1e-12, hi)
    sol = least_squares(residual, x0, bounds=(lo, hi), x_scale='jac')
    s2res = float(np.sum(sol.fun ** 2) / max(1, v.size - len(x0)))
    try:
        err = np.sqrt(np.abs(np.diag(np.linalg.inv(sol.jac.T @ sol.jac) * s2res)))
    except np.linalg.LinAlgError:
        err = np.full(len(x0), np.inf)
    q = unpack(sol.x)
    return FrictionFit(float(q['coulomb']), float(q['static']), float(q['stribeck_velocity']), float(q['viscous']),
                       float(q['stribeck_exponent']), dict(zip(names, map(float, err))),
                       float(np.sqrt(np.mean(sol.fun ** 2))), int(v.size), float(q['offset']))


@dataclass(frozen=True)
class MassFit:
    mass: float          # kg
    stderr: float        # kg
    offset: float        # N, the constant force fitted with it (friction over the window)


def estimate_mass(force, acceleration, velocity=None) -> MassFit:
    """Least-squares m and the friction in force = m a + c (+ sigma2 v) (N, m/s^2, m/s).

    Pass the desired acceleration when the accelerometer is missing, the
    measured one when it is there. The window must slide one way, so the
    friction is a constant c plus, with ``velocity`` given, a viscous part.
    """
    a, u = np.asarray(acceleration, float), np.asarray(force, float)
    if a.size < 3 or np.ptp(a) <= 0:
        raise ValueError('too little excitation: the acceleration does not vary')
    cols = [a, np.ones_like(a)] + ([np.asarray(velocity, float)] if velocity is not None else [])
    A = np.column_stack(cols)
    coef, res, *_ = np.linalg.lstsq(A, u, rcond=None)
    dof = max(1, a.size - A.shape[1])
    s2 = float(np.sum((A @ coef - u) ** 2) / dof)
    cov = np.linalg.inv(A.T @ A) * s2
    return MassFit(float(coef[0]), float(np.sqrt(cov[0, 0])), float(coef[1]))


def breakaway_force(force, position, counts: int = 2, resolution: float = 5e-6) -> float:
    """Force (N) at the first sample where the position has moved ``counts`` transducer counts from its start.

    For a slowly ramped force (slow against the mechanics, so inertia does not
    count): the static friction Fs, less what the break-away detection lags.
    """
    x, u = np.asarray(position, float), np.asarray(force, float)
    moved = np.flatnonzero(np.abs(x - x[0]) >= counts * resolution * (1 - 1e-6))
    if not moved.size:
        raise ValueError('the carriage never broke away: ramp the force higher')
    return float(u[moved[0]])


@dataclass(frozen=True)
class PreslidingFit:
    """Contact stiffness and damping from the accelerometer's ring below break-away."""

    sigma0: float        # bristle stiffness, N/m (the fitted stiffness less the belt's)
    sigma1: float        # bristle damping, N s/m (the fitted damping less belt and viscous)
    stderr: dict         # name -> standard error
    frequency: float     # undamped ring frequency sqrt(K/m) / 2 pi, Hz
    rms: float           # residual RMS, m/s^2


def _ring_filter(stiffness: float, damping: float, mass: float, dt: float):
    """(b, a) of the sampled force-to-acceleration response of a mass on a spring and damper.

    m x'' + c x' + K x = u with u held over each period (ZOH); the force
    sample k acts over the period ending at sample k, as ``joint_states``
    reports it, and the acceleration is read at the period's end.
    """
    A = np.array([[0.0, 1.0], [-stiffness / mass, -damping / mass]])
    B = np.array([[0.0], [1.0 / mass]])
    M = expm(np.block([[A, B], [np.zeros((1, 3))]]) * dt)
    Ad, Bd = M[:2, :2], M[:2, 2:]
    C, D = A[1:2, :], B[1:2, :]
    # x_k = Ad x_{k-1} + Bd u_k, a_k = C x_k + D u_k; in the state s_k = x_k - Bd u_k this is the
    # standard s_{k+1} = Ad s_k + Ad Bd u_k, a_k = C s_k + (C Bd + D) u_k
    b, a = ss2tf(Ad, Ad @ Bd, C, C @ Bd + D)
    return b[0], a


def fit_presliding(force, acceleration, mass: float, dt: float, belt_stiffness: float = 0.0,
                   belt_damping: float = 0.0, viscous: float = 0.0) -> PreslidingFit:
    """sigma0, sigma1 of the LuGre bristles from a force square wave that never breaks the contact.

    The stuck carriage is a mass ``mass`` (kg) on the bristle spring and the
    belt in parallel: the sampled response from the force steps (N) to the
    accelerometer (m/s^2) is fitted for the total stiffness K and damping c by
    scipy least squares, started from the best of a grid (at 1 kHz the ring of
    a few hundred Hz is only a few samples a cycle; the ring is taken to lie
    below the Nyquist frequency, as its aliases fit about as well). sigma0 = K - k,
    sigma1 = c - c1 - sigma2. Offsets in force and acceleration drop out.
    """
    u = np.asarray(force, float) - force[0]
    acc = np.asarray(acceleration, float) - acceleration[0]

    def predict(p):
        b, a = _ring_filter(np.exp(p[0]), np.exp(p[1]), mass, dt)
        return lfilter(b, a, u)

    def residual(p):
        return predict(p) - acc
    nyquist_k = mass * (np.pi / dt) ** 2
    grid = [(np.log(k), np.log(2 * z * np.sqrt(k * mass))) for k in np.geomspace(nyquist_k / 1e3, nyquist_k, 40)
            for z in (0.02, 0.05, 0.1, 0.2, 0.4)]
    start = min(grid, key=lambda p: float(np.sum(residual(p) ** 2)))
    sol = least_squares(residual, start, x_scale=1.0)
    dof = max(1, u.size - 2)
    s2 = float(np.sum(sol.fun ** 2) / dof)
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * s2
    except np.linalg.LinAlgError:
        cov = np.full((2, 2), np.inf)
    K, c = np.exp(sol.x)
    return PreslidingFit(float(K - belt_stiffness), float(c - belt_damping - viscous),
                         {'sigma0': float(K * np.sqrt(abs(cov[0, 0]))), 'sigma1': float(c * np.sqrt(abs(cov[1, 1])))},
                         float(np.sqrt(K / mass) / (2 * np.pi)), float(np.sqrt(np.mean(sol.fun ** 2))))


def position_dependence(x, relative, min_period: float = 5e-4, max_period: float = 0.05):
    """Friction ripple along the travel: (amplitude, period m, amplitude stderr) of the strongest sine.

    ``relative`` is the measured friction over the fitted map, less one, at
    carriage positions ``x`` (m), from steady sliding. A Lomb-Scargle
    periodogram of the residual averaged over short position bins finds the
    period; a linear fit of sine and cosine at that period gives the
    amplitude and its standard error.
    """
    x, r = np.asarray(x, float), np.asarray(relative, float) - np.mean(relative)
    span = np.ptp(x) if x.size else 0.0
    if x.size < 20 or span < 2 * min_period:
        return 0.0, math.nan, math.inf
    # mean over position bins a tenth of the shortest period wide: the periodogram costs bins x
    # periods, not samples x periods, and neighbouring samples' correlated noise is averaged first
    width = min_period / 10.0
    index = np.floor((x - x.min()) / width).astype(np.int64)
    counts = np.bincount(index)
    full = counts > 0
    x = (np.flatnonzero(full) + 0.5) * width + x.min()
    r = np.bincount(index, r)[full] / counts[full]
    periods = np.geomspace(min_period, min(max_period, span / 2), 400)
    power = lombscargle(x, r - r.mean(), 2 * np.pi / periods)
    period = float(periods[np.argmax(power)])
    w = 2 * np.pi / period
    A = np.column_stack([np.sin(w * x), np.cos(w * x), np.ones_like(x)])
    coef, *_ = np.linalg.lstsq(A, r, rcond=None)
    s2 = float(np.sum((A @ coef - r) ** 2) / max(1, x.size - 3))
    cov = np.linalg.inv(A.T @ A) * s2
    amplitude = float(np.hypot(coef[0], coef[1]))
    return amplitude, period, float(np.sqrt((cov[0, 0] + cov[1, 1]) / 2))


@dataclass
class ExperimentData:
    """Samples of an experiment run as the topics carry them (SI), one row per ``joint_states``.

    ``desired_acceleration`` is NaN where no trajectory was published.
    """

    t: np.ndarray                  # s
    position: np.ndarray           # carriage, m
    velocity: np.ndarray           # carriage, m/s
    drive_position: np.ndarray     # m
    drive_velocity: np.ndarray     # m/s
    effort: np.ndarray             # actuator force at the carriage, N
    acceleration: np.ndarray       # accelerometer, m/s^2
    desired_acceleration: np.ndarray

    def __post_init__(self):
        for name in ('t', 'position', 'velocity', 'drive_position', 'drive_velocity', 'effort', 'acceleration',
                     'desired_acceleration'):
            setattr(self, name, np.asarray(getattr(self, name), float))

    def __len__(self) -> int:
        return self.t.size


@dataclass(frozen=True)
class Knowns:
    """What identification takes as given: the belt (from its data sheet) and the transducer."""

    belt_stiffness: float = 2.0e4          # k, N/m
    belt_damping: float = 60.0             # c1, N s/m
    resolution: float = 5e-6               # transducer count, m
    stribeck_exponent: float = 2.0         # delta, fixed; 0 fits it
    settle: float = 0.25                   # s dropped at the start of each steady speed
    max_jitter: float = 0.25               # speed std over mean above which a speed step is not steady sliding


class TooLittleExcitation(ValueError):
    """The data lack an experiment; ``experiment`` names it."""

    def __init__(self, experiment: str, detail: str):
        super().__init__(f'too little excitation for {experiment}: {detail}')
        self.experiment, self.detail = experiment, detail

    def __reduce__(self):
        return type(self), (self.experiment, self.detail)


BREAKAWAY_COUNTS = 3       # a slip of this many counts ...
BREAKAWAY_WINDOW = 0.02    # ... within this time (s) ends a break-away ramp
RIPPLE_FLOOR = 0.01   # relative friction ripple below this is not reported (map misfit reaches it)


@dataclass
class Identification:
    """Everything identified from one experiment run, with standard errors."""

    mass: MassFit                          # from the accelerometer
    mass_desired: MassFit | None           # from the desired acceleration (None without a trajectory)
    friction: FrictionFit                  # symmetric map, Fs from break-away
    plus: FrictionFit | None               # the map of each direction on its own (None: too few speeds)
    minus: FrictionFit | None
    breakaway: tuple[float, float]         # Fs measured in + and - direction, N (magnitudes)
    static_stderr: float                   # half their spread, at least the belt force of a count, N
    presliding: PreslidingFit
    ripple: tuple[float, float, float]     # amplitude, period m, amplitude stderr
    speeds: np.ndarray                     # steady speeds of the map points, m/s
    forces: np.ndarray                     # their mean friction, N
    rejected: list[float]                  # speed steps left out (no steady sliding there), m/s
    stribeck_bound: bool = False           # vs is only an upper bound: no steady sliding where the curve falls

    def parameters(self) -> dict:
        """The controller's parameters (ROS names): ``mass`` and ``friction.*``."""
        amp, period, err = self.ripple
        significant = amp > max(4 * err, RIPPLE_FLOOR)
        return {'mass': self.mass.mass, 'friction.model': 'lugre', **self.friction.as_params(),
                'friction.sigma0': self.presliding.sigma0, 'friction.sigma1': max(0.0, self.presliding.sigma1),
                'friction.ripple_amplitude': amp if significant else 0.0,
                'friction.ripple_period': period if significant else 0.01}

    def uncertainties(self) -> dict:
        """Standard errors of :meth:`parameters`, same names (a fixed or given value has none)."""
        f = self.friction.stderr
        out = {'mass': self.mass.stderr, 'friction.sigma0': self.presliding.stderr['sigma0'],
               'friction.sigma1': self.presliding.stderr['sigma1'],
               'friction.static': self.static_stderr}
        out.update({'friction.' + k: v for k, v in f.items() if k != 'offset'})
        if self.parameters()['friction.ripple_amplitude']:
            out['friction.ripple_amplitude'] = self.ripple[2]
        return out


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[i, j) index ranges where ``mask`` is True."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return list(zip(edges[::2], edges[1::2]))


def identify(data: ExperimentData, knowns: Knowns = Knowns()) -> Identification:
    """Find the experiments of :class:`~stickslip_ros.core.experiments.ExperimentSuite` in ``data`` and fit.

    No labels are needed: break-away ramps, the pre-sliding square wave,
    steady speeds and the inertia run are recognised from the drive speed,
    the force and the carriage motion, so a bag of a run gives the result
    the run gave online. Raises :class:`TooLittleExcitation` naming the
    experiment that is missing.
    """
    if len(data) < 10:
        raise TooLittleExcitation('any experiment', f'only {len(data)} samples')
    d, kn = data, knowns
    dt = float(np.median(np.diff(d.t)))
    count = kn.resolution
    belt = kn.belt_stiffness * (d.drive_position - d.position) + kn.belt_damping * (d.drive_velocity - d.velocity)
    pull = d.effort + belt                       # every force on the carriage but friction and inertia, N
    rest = np.abs(d.drive_velocity) <= 1e-9
    moving = ~rest

    # steady speeds: the friction map
    steady = []
    for i, j in steady_segments(d.t, d.drive_velocity, min_duration=kn.settle + 0.2, tolerance=1e-3,
                                floor=1e-9, persist=3):
        i = i + int(round(kn.settle / dt))
        if abs(np.median(d.drive_velocity[i:j])) > 1e-9 and j - i > 20:
            steady.append((i, j))

    # inertia: the longest stretch of one-way sliding with a varying speed outside the steady speeds
    in_steady = np.zeros(len(d), bool)
    for i, j in steady:
        in_steady[i:j] = True
    runs = [(i, j) for i, j in _runs(moving & ~in_steady) if j - i >= 100
            and np.all(np.sign(d.drive_velocity[i:j]) == np.sign(d.drive_velocity[i]))
            and np.std(d.acceleration[i:j]) >= 0.02]   # the longest is the inertia run, not a ramp
    fits = {}
    if runs:
        i, j = max(runs, key=lambda r: r[1] - r[0])
        for name, acc in (('measured', d.acceleration[i:j]), ('desired', d.desired_acceleration[i:j])):
            if np.all(np.isfinite(acc)):
                fits[name] = estimate_mass(pull[i:j], acc, d.velocity[i:j])
    if 'measured' not in fits:
        raise TooLittleExcitation('the inertia experiment', 'no stretch of one-way sliding with a varying speed '
                                  'and the accelerometer (experiment "mass")')
    mass = fits['measured'].mass

    # break-away: a slow force ramp with the drive at rest, ended by a slip of the carriage
    # (BREAKAWAY_COUNTS its way within BREAKAWAY_WINDOW: creep and a flickering count are no slip)
    breakaway = {1.0: [], -1.0: []}
    du = np.diff(d.effort, prepend=d.effort[0])
    # a held sample (a late command in real time) does not end a ramp
    ramping = rest & (d.effort != 0) & ((np.sign(du) == np.sign(d.effort)) | (du == 0)) & (np.abs(du) < 0.02)
    lag = max(1, int(round(BREAKAWAY_WINDOW / dt)))
    for i, j in _runs(ramping):
        sign = float(np.sign(d.effort[i]))
        rise = sign * du[i + 1:j]
        if j - i < 50 or np.mean(rise > 0) < 0.5 or np.sum(rise) < 0.5:   # not a rising ramp
            continue
        end = min(len(d), j + 5)
        x = d.position[i:end]
        moved = sign * (x[lag:] - x[:-lag]) >= BREAKAWAY_COUNTS * count * (1 - 1e-6)
        if moved.any():
            k = i + lag + int(np.argmax(moved))
            breakaway[sign].append(float(np.max(sign * pull[i:k + 1])))
    if not breakaway[1.0] or not breakaway[-1.0]:
        missing = ' and '.join(n for s, n in ((1.0, '+'), (-1.0, '-')) if not breakaway[s])
        raise TooLittleExcitation('break-away', f'no slow force ramp that broke the carriage away in the '
                                  f'{missing} direction (experiment "breakaway")')
    fs_plus, fs_minus = np.mean(breakaway[1.0]), np.mean(breakaway[-1.0])
    static = 0.5 * (fs_plus + fs_minus)

    # the map: mean friction at each steady speed where the carriage slid steadily along
    speeds, forces, rejected, xs, fs = [], [], [], [], []
    for i, j in steady:
        vd = float(np.median(d.drive_velocity[i:j]))
        tt = d.t[i:j] - d.t[i]
        slope, icpt = np.polyfit(tt, d.position[i:j], 1)
        wobble = np.std(d.position[i:j] - (slope * tt + icpt))
        jitter = np.std(d.velocity[i:j]) / abs(vd)
        if abs(slope / vd - 1.0) > 0.05 or wobble > 2 * count or jitter > kn.max_jitter:
            rejected.append(vd)
            continue
        friction = pull[i:j] - mass * d.acceleration[i:j]
        speeds.append(vd)
        forces.append(float(np.mean(friction)))
        xs.append(d.position[i:j])
        fs.append(friction)
    speeds, forces = np.array(speeds), np.array(forces)
    delta = kn.stribeck_exponent or None
    both = bool(np.any(speeds > 0) and np.any(speeds < 0))
    try:
        fit = fit_friction_map(speeds, forces, delta, static=static, offset=both)
    except ValueError as e:
        raise TooLittleExcitation('the friction-velocity map', f'{e} with steady sliding (experiment '
                                  f'"staircase"; no steady sliding at {len(rejected)} speeds)') from None
    slowest = float(np.min(np.abs(speeds)))
    rise = (static - fit.coulomb) * math.exp(-(slowest / fit.stribeck_velocity) ** fit.stribeck_exponent)
    bounded = not (rise > 3.0 * fit.rms and fit.stderr['stribeck_velocity'] < 0.5 * fit.stribeck_velocity)
    if bounded:
        # the fitted Stribeck rise is under the noise at every measured speed: no vs in the data.
        # Fc and sigma2 from the straight line, and the largest vs the slowest steady speed allows
        line = fit_friction_map(speeds, forces, delta, static=static, offset=both, stribeck_velocity=1e-9)
        excess = 3.0 * max(line.rms, 1e-6)
        vs = slowest / (math.log(max(static - line.coulomb, 2 * excess) / excess)) ** (1.0 / line.stribeck_exponent)
        fit = dataclasses.replace(line, stribeck_velocity=vs, stderr={**line.stderr, 'stribeck_velocity': math.nan})
    sides = []
    for sign in (1.0, -1.0):
        sel = np.sign(speeds) == sign
        try:
            sides.append(fit_friction_map(sign * speeds[sel], sign * (forces[sel] - fit.offset), delta, static=static))
        except ValueError:
            sides.append(None)

    # pre-sliding: a force square wave with the drive at rest that never moved the carriage
    jumps = np.flatnonzero(rest & (np.abs(du) >= 0.05))
    groups = np.split(jumps, np.flatnonzero(np.diff(jumps) > int(round(0.1 / dt))) + 1) if jumps.size else []
    wave = None
    for g in groups:
        steps, gaps = du[g], np.diff(g)
        square = (g.size >= 6 and np.mean(np.sign(steps[1:]) != np.sign(steps[:-1])) > 0.8
                  and np.std(np.abs(steps)) < 0.2 * np.mean(np.abs(steps)) and np.std(gaps) < 0.2 * np.mean(gaps))
        if square:   # alternating steps of one size at a steady rate, not a controller's force
            i, j = max(0, g[0] - 1), min(len(d), g[-1] + int(np.median(gaps)))
            if np.ptp(d.position[i:j]) <= 2 * count * (1 + 1e-6) and (wave is None or j - i > wave[1] - wave[0]):
                wave = (i, j)
    if wave is None:
        raise TooLittleExcitation('pre-sliding', 'no force square wave below break-away with the drive at rest '
                                  '(experiment "presliding")')
    i, j = wave
    pre = fit_presliding(d.effort[i:j], d.acceleration[i:j], mass, dt, kn.belt_stiffness, kn.belt_damping,
                         fit.viscous)

    # position dependence: what the map leaves over, along the travel (a speed misfit is not)
    rel = [f_ / fit.force(v) - 1.0 for f_, v in zip(fs, speeds)]
    ripple = position_dependence(np.concatenate(xs), np.concatenate([r - np.mean(r) for r in rel]))
    static_stderr = max(abs(fs_plus - fs_minus) / 2.0, kn.belt_stiffness * count / np.sqrt(12.0))
    return Identification(fits['measured'], fits.get('desired'), fit, sides[0], sides[1],
                          (float(fs_plus), float(fs_minus)), float(static_stderr), pre, ripple, speeds, forces,
                          rejected, bounded)


def parameter_file(result: Identification, node: str = 'controller', source: str = '') -> str:
    """The controller's parameter file (``--params-file``) with the identified ``mass`` and ``friction.*``.

    Each line's comment gives the standard error, or says the value was
    taken as known or is a bound.
    """
    values, errors = result.parameters(), result.uncertainties()
    comments = {}
    for name, value in values.items():
        if name == 'friction.stribeck_velocity' and result.stribeck_bound:
            comments[name] = 'm/s; upper bound: no steady sliding where the Stribeck curve falls'
        elif name in errors and math.isfinite(errors[name]):
            comments[name] = f'+- {errors[name]:.2g} (1 standard error)'
        elif name == 'friction.stribeck_exponent':
            comments[name] = 'taken as known'
    m = result.mass_desired
    header = (f'Identified by {source or "stickslip_ros"}: load with --params-file.\n'
              f'mass from the accelerometer; from the desired acceleration: '
              + (f'{m.mass:.4g} +- {m.stderr:.2g} kg' if m else 'no trajectory in the data') + '\n'
              f'break-away force + / -: {result.breakaway[0]:.4g} / {result.breakaway[1]:.4g} N; '
              f'map from {len(result.speeds)} steady speeds, residual {result.friction.rms:.2g} N')
    return to_yaml(node, values, comments, header)
