"""
Friction and inertia estimators on sampled data (numpy, scipy; no ROS).

- :func:`steady_segments`: the stretches of a constant-velocity run where the
  speed has settled;
- :func:`fit_friction_map`: Coulomb + Stribeck + viscous fitted to (speed,
  friction force) points by scipy least squares, both directions at once or
  each on its own;
- :func:`estimate_mass`: the mass from force and acceleration, with the
  desired acceleration standing in for an unmeasured one (the paper's way);
- :func:`breakaway_force`: the force at which a slowly ramped carriage starts
  to move;
- :func:`fit_presliding`: the bristle stiffness and damping from the ring of
  a force square wave below break-away;
- :func:`position_dependence`: the friction ripple along the travel.

Each fit comes with standard errors (:func:`covariance`). Forces in N, speeds
in m/s, accelerations in m/s^2, positions in m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm
from scipy.optimize import least_squares
from scipy.signal import lfilter, lombscargle, ss2tf

from ..model.sensors import COUNT
from ..rig.config import RigConfig


def covariance(jacobian, residual) -> np.ndarray:
    """
    Parameter covariance of a least-squares fit: (J^T J)^-1 times the residual variance.

    ``jacobian`` (points x parameters) of the residual ``residual`` (points);
    the variance is the residuals' sum of squares over the degrees of freedom.
    A singular J^T J (a parameter the data do not determine) gives inf.
    """
    jacobian, residual = np.asarray(jacobian, float), np.asarray(residual, float)
    s2 = float(np.sum(residual ** 2) / max(1, residual.size - jacobian.shape[1]))
    try:
        return np.linalg.inv(jacobian.T @ jacobian) * s2
    except np.linalg.LinAlgError:
        return np.full((jacobian.shape[1],) * 2, np.inf)


def steady_segments(t, v, min_duration: float = 0.2, tolerance: float = 0.05, floor: float = 1e-4,
                    persist: int = 20) -> list[tuple[int, int]]:
    """
    Index ranges [i, j) where the speed stays near its median for at least ``min_duration`` s.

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
        """Return the fitted map at speeds v (m/s), N (offset included)."""
        return (
            _model(
                (self.coulomb, self.static, self.stribeck_velocity, self.viscous),
                np.asarray(v, float),
                self.stribeck_exponent,
            )
            + self.offset
        )

    def as_params(self) -> dict:
        """Return the ``friction.*`` parameter values (ROS names)."""
        return {
            'friction.coulomb': self.coulomb,
            'friction.static': self.static,
            'friction.stribeck_velocity': self.stribeck_velocity,
            'friction.viscous': self.viscous,
            'friction.stribeck_exponent': self.stribeck_exponent,
        }


def _model(p, v, delta):
    fc, fs, vs, s2 = p
    return np.sign(v) * (fc + (fs - fc) * np.exp(-np.abs(v / vs) ** delta)) + s2 * v


def carriage_plant(mass: float, fit: FrictionFit, belt_stiffness: float,
                   belt_damping: float) -> RigConfig:
    """
    Return the identified carriage set as a rig: the plant the fits on the plant run.

    ``mass`` kg, the friction map ``fit`` (a negative sigma2 is noise: none), the belt (N/m,
    N s/m); the drive a speed source, the actuator on the carriage, no friction ripple. The
    bristles are the default rig's: each fit sets its own.
    """
    return RigConfig().with_changes({
        'carriage.mass': mass, 'belt.stiffness': belt_stiffness, 'belt.damping': belt_damping,
        'friction.model': 'lugre', **fit.as_params(),
        'friction.static': max(fit.static, fit.coulomb),
        'friction.viscous': max(fit.viscous, 0.0),
        'friction.ripple_amplitude': 0.0, 'drive.mode': 'velocity', 'actuator': 'carriage',
    })


def fit_friction_map(v, f, stribeck_exponent: float | None = 2.0, static: float | None = None,
                     offset: bool = False, stribeck_velocity: float | None = None,
                     weights=None) -> FrictionFit:
    """
    Fit the steady friction map to speeds v and forces f.

    The map is F(v) = sign(v) (Fc + (Fs - Fc) exp(-|v/vs|^delta)) + sigma2 v (+ c0).

    Use the points of one direction for an asymmetric map, or both for a
    symmetric one. ``stribeck_exponent`` None fits delta as well; ``static``
    fixes Fs (N) at a value measured apart (the break-away force), since steady
    sliding below a few vs is not stable and the curve's top is not seen in
    a speed sweep; ``stribeck_velocity`` fixes vs (m/s); ``offset`` fits a
    constant force c0 (N) as well, a belt preload or a force-sensor offset,
    seen in both directions alike. ``weights`` (one per point, None: equal) are
    inverse to each force's error up to a common factor: a fast step's mean,
    over fewer samples, is the noisier. The standard errors come from the
    weighted residual variance and (J^T J)^-1.
    """
    v, f = np.asarray(v, float), np.asarray(f, float)
    w = np.ones_like(v) if weights is None else np.asarray(weights, float)
    distinct = np.unique(np.round(np.abs(v), 12)).size
    # the curve needs 4 speeds; with vs fixed, the straight line beyond it (Fc, sigma2) needs 2
    need, points = (4, 5) if stribeck_velocity is None else (2, 3 + bool(offset))
    if v.size < points or distinct < need:
        raise ValueError(
            f'too little excitation: {v.size} points at {distinct} distinct speeds (need '
            f'{need} or more)'
        )
    slow = np.abs(v) <= np.percentile(np.abs(v), 25)
    fast = np.abs(v) >= np.percentile(np.abs(v), 75)
    s2 = (
        max(0.0, np.polyfit(np.abs(v[fast]), np.abs(f[fast]), 1)[0])
        if np.ptp(np.abs(v[fast])) > 0
        else 0.0
    )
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
        return w * (_model((q['coulomb'], q['static'], q['stribeck_velocity'], q['viscous']), v,
                           q['stribeck_exponent']) + q['offset'] - f)
    lo, hi = np.array([r[2] for r in free]), np.array([r[3] for r in free])
    x0 = np.clip([r[1] for r in free], lo + 1e-12, hi)
    sol = least_squares(residual, x0, bounds=(lo, hi), x_scale='jac')
    err = np.sqrt(np.abs(np.diag(covariance(sol.jac, sol.fun))))
    q = unpack(sol.x)
    return FrictionFit(
        float(q['coulomb']),
        float(q['static']),
        float(q['stribeck_velocity']),
        float(q['viscous']),
        float(q['stribeck_exponent']),
        dict(zip(names, map(float, err))),
        float(np.sqrt(np.mean((sol.fun / w) ** 2))),
        int(v.size),
        float(q['offset']),
    )


@dataclass(frozen=True)
class MassFit:
    mass: float          # kg
    stderr: float        # kg
    offset: float        # N, the constant force fitted with it (friction over the window)


def estimate_mass(force, acceleration, velocity=None) -> MassFit:
    """
    Least-squares m and the friction in force = m a + c (+ sigma2 v) (N, m/s^2, m/s).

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
    cov = covariance(A, A @ coef - u)
    return MassFit(float(coef[0]), float(np.sqrt(cov[0, 0])), float(coef[1]))


def breakaway_force(force, position, counts: int = 2, resolution: float = COUNT) -> float:
    """
    Force (N) at the first sample where the position has moved ``counts`` counts.

    Transducer counts from its start.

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
    # where sigma0 is only a bound: (sigma0 N/m, sigma1 N s/m, their standard errors) of each of
    # the rings that fit the wave alike (a ring and its alias about the Nyquist frequency)
    aliases: tuple = ()


def _ring_filter(stiffness: float, damping: float, mass: float, dt: float):
    """
    (b, a) of the sampled force-to-acceleration response of a mass on a spring and damper.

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
    """
    sigma0, sigma1 of the LuGre bristles from a force square wave that never breaks the contact.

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
    grid = [
        (np.log(k), np.log(2 * z * np.sqrt(k * mass)))
        for k in np.geomspace(nyquist_k / 1e3, nyquist_k, 40)
        for z in (0.02, 0.05, 0.1, 0.2, 0.4)
    ]
    start = min(grid, key=lambda p: float(np.sum(residual(p) ** 2)))
    sol = least_squares(residual, start, x_scale=1.0)
    cov = covariance(sol.jac, sol.fun)
    K, c = np.exp(sol.x)
    return PreslidingFit(
        float(K - belt_stiffness),
        float(c - belt_damping - viscous),
        {
            'sigma0': float(K * np.sqrt(abs(cov[0, 0]))),
            'sigma1': float(c * np.sqrt(abs(cov[1, 1]))),
        },
        float(np.sqrt(K / mass) / (2 * np.pi)),
        float(np.sqrt(np.mean(sol.fun**2))),
    )


def position_dependence(x, relative, min_period: float = 5e-4, max_period: float = 0.05):
    """
    Friction ripple along the travel.

    (amplitude, period m, amplitude stderr) of the strongest sine.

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
    cov = covariance(A, A @ coef - r)
    amplitude = float(np.hypot(coef[0], coef[1]))
    return amplitude, period, float(np.sqrt((cov[0, 0] + cov[1, 1]) / 2))
