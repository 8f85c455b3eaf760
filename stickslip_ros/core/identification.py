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

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares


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

    def as_params(self) -> dict:
        """The ``friction.*`` parameter values (ROS names)."""
        return {'friction.coulomb': self.coulomb, 'friction.static': self.static,
                'friction.stribeck_velocity': self.stribeck_velocity, 'friction.viscous': self.viscous,
                'friction.stribeck_exponent': self.stribeck_exponent}


def _model(p, v, delta):
    fc, fs, vs, s2 = p
    return np.sign(v) * (fc + (fs - fc) * np.exp(-np.abs(v / vs) ** delta)) + s2 * v


def fit_friction_map(v, f, stribeck_exponent: float | None = 2.0) -> FrictionFit:
    """Fit F(v) = sign(v) (Fc + (Fs - Fc) exp(-|v/vs|^delta)) + sigma2 v to speeds v and forces f.

    Use the points of one direction for an asymmetric map, or both for a
    symmetric one. ``stribeck_exponent`` None fits delta as well. The
    standard errors come from the residual variance and (J^T J)^-1.
    """
    v, f = np.asarray(v, float), np.asarray(f, float)
    if v.size < 5 or np.unique(np.round(np.abs(v), 12)).size < 4:
        raise ValueError(f'too little excitation: {v.size} points at '
                         f'{np.unique(np.round(np.abs(v), 12)).size} distinct speeds (need 4 or more)')
    slow = np.abs(v) <= np.percentile(np.abs(v), 25)
    fast = np.abs(v) >= np.percentile(np.abs(v), 75)
    s2 = max(0.0, np.polyfit(np.abs(v[fast]), np.abs(f[fast]), 1)[0]) if np.ptp(np.abs(v[fast])) > 0 else 0.0
    fc0 = max(1e-3, np.median(np.abs(f[fast]) - s2 * np.abs(v[fast])))
    fs0 = max(fc0 * 1.05, np.max(np.abs(f[slow])))
    x0 = [fc0, fs0, np.median(np.abs(v[slow])) * 2 + 1e-9, s2]
    names = ['coulomb', 'static', 'stribeck_velocity', 'viscous']
    if stribeck_exponent is None:
        x0.append(2.0)
        names.append('stribeck_exponent')

    def residual(p):
        delta = p[4] if stribeck_exponent is None else stribeck_exponent
        return _model(p[:4], v, delta) - f
    lo = [0.0, 0.0, 1e-9, 0.0] + ([0.2] if stribeck_exponent is None else [])
    hi = [np.inf, np.inf, np.inf, np.inf] + ([10.0] if stribeck_exponent is None else [])
    x0 = np.clip(x0, np.array(lo) + 1e-12, hi)
    sol = least_squares(residual, x0, bounds=(lo, hi), x_scale='jac')
    dof = max(1, v.size - len(x0))
    s2res = float(np.sum(sol.fun ** 2) / dof)
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * s2res
        err = np.sqrt(np.abs(np.diag(cov)))
    except np.linalg.LinAlgError:
        err = np.full(len(x0), np.inf)
    p = sol.x
    delta = p[4] if stribeck_exponent is None else stribeck_exponent
    return FrictionFit(float(p[0]), float(p[1]), float(p[2]), float(p[3]), float(delta),
                       dict(zip(names, map(float, err))), float(np.sqrt(np.mean(sol.fun ** 2))), int(v.size))


@dataclass(frozen=True)
class MassFit:
    mass: float          # kg
    stderr: float        # kg
    offset: float        # N, the constant force fitted with it (friction over the window)


def estimate_mass(force, acceleration) -> MassFit:
    """Least-squares m and a constant offset in force = m a + c (force in N, acceleration in m/s^2).

    Pass the desired acceleration when the accelerometer is missing, the
    measured one when it is there; the friction over the window must be
    (about) constant, e.g. a sliding move in one direction.
    """
    a, u = np.asarray(acceleration, float), np.asarray(force, float)
    if a.size < 3 or np.ptp(a) <= 0:
        raise ValueError('too little excitation: the acceleration does not vary')
    A = np.column_stack([a, np.ones_like(a)])
    coef, res, *_ = np.linalg.lstsq(A, u, rcond=None)
    dof = max(1, a.size - 2)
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
