"""
The drive, belt and carriage identified through the motor: grey-box fits of the two-mass model.

The paper's rig seen from its motor: a drive mass md pushed by the motor force u, the belt
(stiffness k, damping c1) to the carriage m, drive damping bd, and while the carriage slides one
way a friction Fc + sigma2 v against it::

    m v'   = k (xd - x) + c1 (vd - v) - sigma2 v - Fc sign(v)
    md vd' = u - k (xd - x) - c1 (vd - v) - bd vd

Two regimes give the data (the experiments of :mod:`.motor_suite`):

- **stuck**: the carriage held by stiction, the drive rings on the belt as md y'' + (c1 + bd) y' +
  k y = u, seen by the drive encoder (:func:`drive_resonance`);
- **sliding**: one-way sliding at speeds well above the Stribeck curve, where the model above is
  linear; the motor force, the carriage transducer, the drive encoder and the accelerometer all
  constrain it (:func:`fit_two_mass`).

The fits simulate the model exactly (zero-order hold of u over each period, the force of sample
k acting over the period that ends there, as ``joint_states`` reports it) and match it to the
readings, each weighted by its noise (:class:`ReadingNoise`), with scipy least squares. The
sliding data are cut into segments of at most ``CHUNK`` samples, each started from its own
state (multiple shooting): a long output-error simulation of a double integrator drifts on small
parameter errors and the fit loses its way; 250 samples keep each run short of that. Stated
standard errors come from the Jacobian, scaled up by the residual variance where it exceeds the
noise model's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm
from scipy.optimize import least_squares
from scipy.signal import lfilter, ss2tf

from ..model.jit import kernel

CHUNK = 250            # samples of one shooting segment
TRIM = 20              # samples left out at each end of a one-way slide (the turn, the stick)
MIN_SEGMENT = 100      # samples a segment needs
SLIDING_FLOOR = 2e-3   # m/s: slower than this the Stribeck curve and the turns are near
FIT_SPAN = math.log(8.0)   # the fits keep each parameter within this factor of its start
# the dampings of the drive and of the carriage (sigma2) each start at half the rigid body's and
# may take nearly all of it or a small share: sigma2 spans 0.5-30 N s/m beside a drive's 1.5-15.
# (From a fixed start of 1 N s/m, sigma2 had stood at its bound of 8 on rigs of 14-24, the drive's
# damping took the rest, and k and md came out 1-2.6 % off, four to five stated errors.)
DAMPING_SPAN = math.log(64.0)
# relative standard error no fitted two-mass parameter is stated below: the linear model leaves out
# the LuGre bristles (the stuck carriage is no rigid body on them), the Stribeck tail of the
# sliding friction and the non-white part of the counts' quantisation, which moved the masses and
# k by 0.1-0.7 % on rigs where the Jacobian stated 0.01-0.1 % (identification study)
MODEL_FLOOR = 0.005
# the drive mass's floor: it came out 0.7-2.9 % low on 5 of the identification study's 20 belt
# rigs (draw 2: 0.54 kg on 28 kN/m -2.9 %, 1.45 kg under an 18.6 kg carriage -1.9 %), alike on
# every noise seed, where the Jacobian stated 0.1 %: a model error the fit cannot see, and 11 of
# the 60 stated errors had the truth more than two of them off at MODEL_FLOOR. With the dampings
# started from the rigid body (DAMPING_SPAN) it is within 1.0 % on draws 2 and 8, still low
DRIVE_MASS_FLOOR = 0.015
FLOORS = {'drive_mass': DRIVE_MASS_FLOOR}
NAMES = ('carriage_mass', 'drive_mass', 'belt_stiffness', 'belt_damping', 'drive_damping',
         'viscous')
SPANS = np.array([FIT_SPAN] * 4 + [DAMPING_SPAN] * 2)   # in the order of NAMES


@dataclass(frozen=True)
class ReadingNoise:
    """One standard deviation of each reading the fits compare (m, m, m/s^2)."""

    position: float        # carriage transducer: count / sqrt(12) with its noise
    drive_position: float  # drive encoder: count / sqrt(12) with its noise
    acceleration: float    # accelerometer

    @classmethod
    def of(cls, resolution: float, drive_resolution: float, position_noise: float,
           acceleration_noise: float) -> 'ReadingNoise':
        """From the counts (m), the position noise (m) and the accelerometer noise (m/s^2)."""
        return cls(math.hypot(resolution / math.sqrt(12.0), position_noise),
                   math.hypot(drive_resolution / math.sqrt(12.0), position_noise),
                   max(acceleration_noise, 1e-6))


@dataclass(frozen=True)
class DriveResonance:
    """The drive ringing on the belt against the stuck carriage (:func:`drive_resonance`)."""

    drive_mass: float       # md, kg
    damping: float          # c1 + bd, N s/m
    belt_stiffness: float   # k, N/m
    stderr: dict            # the same names, same units
    counts: float           # drive encoder counts the excitation spanned

    @property
    def frequency(self) -> float:
        """Undamped ring frequency sqrt(k / md) / 2 pi, Hz."""
        return math.sqrt(self.belt_stiffness / self.drive_mass) / (2.0 * math.pi)


@dataclass(frozen=True)
class TwoMassModel:
    """The two-mass model fitted through the motor, with standard errors (the same names)."""

    carriage_mass: float    # m, kg
    drive_mass: float       # md, kg (motor and pulley reflected to the belt)
    belt_stiffness: float   # k, N/m
    belt_damping: float     # c1, N s/m
    drive_damping: float    # bd, N s/m
    viscous: float          # sigma2, N s/m
    coulomb: float          # Fc of the sliding segments, N
    stderr: dict
    chi2: float = 1.0       # residual variance over the noise model's, per degree of freedom

    @property
    def moved_mass(self) -> float:
        """Carriage and drive, kg: what a force at the belt accelerates as one."""
        return self.carriage_mass + self.drive_mass

    @property
    def moved_mass_stderr(self) -> float:
        """Return the moved mass's standard error, kg (the two masses' errors nearly cancel)."""
        return self.stderr.get('moved_mass', math.hypot(self.stderr['carriage_mass'],
                                                        self.stderr['drive_mass']))

    def frequencies(self) -> tuple[float, float]:
        """
        Return the belt's resonance with the carriage stuck and with it free, Hz.

        sqrt(k / md) and sqrt(k (1/m + 1/md)): the drive on the belt, and the two masses against
        each other.
        """
        k, m, md = self.belt_stiffness, self.carriage_mass, self.drive_mass
        return (math.sqrt(k / md) / (2 * math.pi), math.sqrt(k * (1 / m + 1 / md)) / (2 * math.pi))


def _continuous(m, md, k, c1, bd, s2):
    """Return A (4x4) and B (4x2, inputs u and the signed friction) of x, v, xd, vd."""
    A = np.array([[0.0, 1.0, 0.0, 0.0],
                  [-k / m, -(c1 + s2) / m, k / m, c1 / m],
                  [0.0, 0.0, 0.0, 1.0],
                  [k / md, c1 / md, -k / md, -(c1 + bd) / md]])
    B = np.array([[0.0, 0.0], [0.0, -1.0 / m], [0.0, 0.0], [1.0 / md, 0.0]])
    return A, B


def _hold(A, B, dt):
    """Return the zero-order-hold discretization (Ad, Bd) of x' = A x + B u over ``dt`` s."""
    n, p = B.shape
    M = expm(np.block([[A, B], [np.zeros((p, n + p))]]) * dt)
    return np.ascontiguousarray(M[:n, :n]), np.ascontiguousarray(M[:n, n:])


@kernel
def _shoot(Ad, Bd, arow, brow, u, friction, starts, stops, initial, x, xd, acc):
    """
    Simulate each segment [starts[j], stops[j]) from its state ``initial[j]`` (x, v, xd, vd).

    ``friction[j]``: the signed friction force of the segment, N. Writes the carriage and drive
    positions (m) and the carriage acceleration (m/s^2) of every sample of the segments.
    """
    for j in range(starts.size):
        s0, s1, s2, s3 = initial[j, 0], initial[j, 1], initial[j, 2], initial[j, 3]
        f = friction[j]
        for i in range(starts[j], stops[j]):
            w = u[i]
            n0 = Ad[0, 0] * s0 + Ad[0, 1] * s1 + Ad[0, 2] * s2 + Ad[0, 3] * s3 + Bd[0, 0] * w \
                + Bd[0, 1] * f
            n1 = Ad[1, 0] * s0 + Ad[1, 1] * s1 + Ad[1, 2] * s2 + Ad[1, 3] * s3 + Bd[1, 0] * w \
                + Bd[1, 1] * f
            n2 = Ad[2, 0] * s0 + Ad[2, 1] * s1 + Ad[2, 2] * s2 + Ad[2, 3] * s3 + Bd[2, 0] * w \
                + Bd[2, 1] * f
            n3 = Ad[3, 0] * s0 + Ad[3, 1] * s1 + Ad[3, 2] * s2 + Ad[3, 3] * s3 + Bd[3, 0] * w \
                + Bd[3, 1] * f
            s0, s1, s2, s3 = n0, n1, n2, n3
            x[i] = s0
            xd[i] = s2
            acc[i] = arow[0] * s0 + arow[1] * s1 + arow[2] * s2 + arow[3] * s3 + brow[1] * f


def sliding_segments(velocity: np.ndarray, floor: float = SLIDING_FLOOR, trim: int = TRIM,
                     minimum: int = MIN_SEGMENT,
                     chunk: int = CHUNK) -> list[tuple[int, int, float]]:
    """
    Return (start, stop, sign) of the stretches of one-way sliding faster than ``floor`` (m/s).

    Each stretch loses ``trim`` samples at both ends and is cut into pieces of at most ``chunk``
    samples (the last piece takes what would be shorter than ``minimum``).
    """
    v = np.asarray(velocity, float)
    sign = np.where(v > floor, 1, np.where(v < -floor, -1, 0))
    edges = np.flatnonzero(np.diff(np.concatenate([[0], sign, [0]])) != 0)
    out = []
    for i, j in zip(edges[:-1], edges[1:]):
        if sign[i] == 0:
            continue
        a, b = int(i) + trim, int(j) - trim
        while b - a >= minimum:
            e = a + chunk if b - a - chunk >= minimum else b
            out.append((a, e, float(sign[i])))
            a = e
    return out


def _position_filter(k: float, c: float, md: float, dt: float):
    """(b, a) of the sampled motor-force-to-drive-position response of md y'' + c y' + k y = u."""
    A = np.array([[0.0, 1.0], [-k / md, -c / md]])
    Ad, Bd = _hold(A, np.array([[0.0], [1.0 / md]]), dt)
    # x_k = Ad x_{k-1} + Bd u_k, y_k = x_k[0]: in s_k = x_k - Bd u_k the standard form
    b, a = ss2tf(Ad, Ad @ Bd, np.array([[1.0, 0.0]]), Bd[:1, :])
    return b[0], a


def drive_resonance(effort: np.ndarray, drive_position: np.ndarray, dt: float,
                    noise: ReadingNoise) -> DriveResonance:
    """
    Fit md, c1 + bd and k of the drive ringing against the stuck carriage.

    ``effort``: the motor force (N) of a stretch that starts at rest with the force at 0;
    ``drive_position``: the encoder over it (m). The start comes from a grid over stiffness and
    mass (the ring may lie anywhere between a few and a few hundred Hz), the fit from scipy least
    squares on the encoder reading. ValueError when the encoder did not move.
    """
    u = np.asarray(effort, float)
    y = np.asarray(drive_position, float) - drive_position[0]
    counts = float(np.ptp(y)) / max(noise.drive_position * math.sqrt(12.0), 1e-12)
    if np.ptp(y) <= 0:
        raise ValueError('the drive encoder did not move under the excitation')

    def residual(q):
        b, a = _position_filter(math.exp(q[0]), math.exp(q[1]), math.exp(q[2]), dt)
        return (lfilter(b, a, u) + q[3] - y) / noise.drive_position

    grid = [(math.log(k), math.log(0.4 * math.sqrt(k * md)), math.log(md), 0.0)
            for k in np.geomspace(1e3, 1e6, 31) for md in np.geomspace(0.03, 30.0, 19)]
    start = min(grid, key=lambda q: float(np.sum(residual(q) ** 2)))
    sol = least_squares(residual, start)
    err = np.sqrt(np.abs(np.diag(covariance(sol.jac, sol.fun))))
    k, c, md = np.exp(sol.x[:3])
    return DriveResonance(float(md), float(c), float(k),
                          {'drive_mass': float(md * err[2]), 'damping': float(c * err[1]),
                           'belt_stiffness': float(k * err[0])}, counts)


def covariance(jacobian: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """
    Parameter covariance of a fit whose residuals are divided by their noise.

    (J^T J)^+ times max(chi2, 1): the noise model's, scaled up where the residuals say it is
    too low, never down. The pseudo-inverse gives a parameter the data do not pin (a bound
    that holds it) no number from a near-singular inverse.
    """
    chi2 = float(np.sum(residual ** 2) / max(1, residual.size - jacobian.shape[1]))
    return np.linalg.pinv(jacobian.T @ jacobian) * max(chi2, 1.0)


def fit_two_mass(effort, position, velocity, drive_position, drive_velocity, acceleration,
                 dt: float, noise: ReadingNoise, start: TwoMassModel,
                 segments: list[tuple[int, int, float]],
                 stuck: tuple[np.ndarray, np.ndarray] | None = None) -> TwoMassModel:
    """
    Fit the two-mass model to the sliding ``segments`` (and the stuck stretch) of a run.

    The arrays are the run's samples (SI: N, m, m/s, m, m/s, m/s^2). ``segments``: one-way
    slides (:func:`sliding_segments`), each simulated from a state of its own (fitted, started
    at the readings); ``stuck``: the motor force and the drive encoder (N, m) of the drive
    ringing against the stuck carriage, from rest with the force at 0, which pins md, k and
    c1 + bd where the encoder resolves it. Every parameter stays within a factor ``FIT_SPAN``
    of ``start`` (the two dampings ``DAMPING_SPAN``); an offset between the encoder and the
    transducer is fitted too. ValueError without segments.
    """
    if not segments:
        raise ValueError('no stretch of one-way sliding above '
                         f'{SLIDING_FLOOR * 1e3:g} mm/s to fit the two-mass model on')
    u, x, v, xd, vd, a = (np.asarray(q, float) for q in (
        effort, position, velocity, drive_position, drive_velocity, acceleration))
    starts = np.array([s for s, _, _ in segments], np.int64)
    stops = np.array([e for _, e, _ in segments], np.int64)
    signs = np.array([g for _, _, g in segments])
    rows = np.concatenate([np.arange(s, e) for s, e, _ in segments])
    base = np.array([[x[s - 1], v[s - 1], xd[s - 1], vd[s - 1]] for s in starts])
    steps = np.array([noise.position, 1e-3, noise.drive_position, 1e-3])
    sim_x, sim_xd, sim_a = np.zeros(u.size), np.zeros(u.size), np.zeros(u.size)
    n_seg = starts.size
    if stuck is not None:
        u_stuck = np.asarray(stuck[0], float)
        y_stuck = np.asarray(stuck[1], float) - stuck[1][0]
    values = [getattr(start, n) for n in NAMES]
    if min(values) <= 0 or start.coulomb < 0:
        raise ValueError(f'no positive start for the two-mass fit: {start}')

    def unpack(q):
        theta = np.exp(q[:6])
        initial = base + q[9:].reshape(n_seg, 4) * steps
        return theta, q[6], q[7] * noise.drive_position, q[8], initial

    def residual(q):
        theta, fc, offset, stuck_offset, initial = unpack(q)
        A, B = _continuous(*theta)
        Ad, Bd = _hold(A, B, dt)
        _shoot(Ad, Bd, A[1].copy(), B[1].copy(), u, signs * fc, starts, stops, initial, sim_x,
               sim_xd, sim_a)
        parts = [(sim_x[rows] - x[rows]) / noise.position,
                 (sim_xd[rows] + offset - xd[rows]) / noise.drive_position,
                 (sim_a[rows] - a[rows]) / noise.acceleration]
        if stuck is not None:
            m, md, k, c1, bd, _ = theta
            b_, a_ = _position_filter(k, c1 + bd, md, dt)
            parts.append((lfilter(b_, a_, u_stuck) + stuck_offset * noise.drive_position
                          - y_stuck) / noise.drive_position)
        return np.concatenate(parts)

    def solve(values):
        q0 = np.concatenate([np.log(values), [start.coulomb, 0.0, 0.0], np.zeros(4 * n_seg)])
        lo = np.concatenate([q0[:6] - SPANS, [0.0, -100.0, -100.0],
                             np.full(4 * n_seg, -100.0)])
        hi = np.concatenate([q0[:6] + SPANS, [3.0 * start.coulomb + 1.0, 100.0, 100.0],
                             np.full(4 * n_seg, 100.0)])
        scale = np.concatenate([np.ones(6), [max(start.coulomb, 1.0), 1.0, 1.0],
                                np.ones(4 * n_seg)])
        return least_squares(residual, q0, bounds=(lo, hi), x_scale=scale, max_nfev=400)
    # the carriage's acceleration answers the motor alike with the two masses swapped: without
    # the stuck ring to tell them apart, the fit starts from either and keeps the better (from
    # the one start alone it had ended at md 4.7 kg for 2.8, the carriage 0.9 for 2.8)
    tries = [values] if stuck is not None else [values, [values[1], values[0]] + values[2:]]
    sol = min((solve(v) for v in tries), key=lambda s_: s_.cost)
    cov = covariance(sol.jac, sol.fun)
    theta, fc, *_ = unpack(sol.x)
    err = np.sqrt(np.abs(np.diag(cov)))
    stderr = {n: float(t * max(e, FLOORS.get(n, MODEL_FLOOR)))
              for n, t, e in zip(NAMES, theta, err[:6])}
    stderr['coulomb'] = float(max(err[6], MODEL_FLOOR * fc))
    # the moved mass m + md: the sum's variance with the two masses' covariance
    jac_sum = np.zeros(sol.x.size)
    jac_sum[:2] = theta[:2]
    stderr['moved_mass'] = float(max(math.sqrt(max(jac_sum @ cov @ jac_sum, 0.0)),
                                     MODEL_FLOOR * (theta[0] + theta[1])))
    chi2 = float(np.sum(sol.fun ** 2) / max(1, sol.fun.size - sol.x.size))
    return TwoMassModel(*map(float, theta), float(fc), stderr, chi2)


def starting_model(resonance: DriveResonance | None, moved_mass: float, coulomb: float,
                   damping: float) -> TwoMassModel:
    """
    Return a start for :func:`fit_two_mass` from the stuck ring and the rigid body.

    ``moved_mass`` (kg), ``coulomb`` (N) and ``damping`` (N s/m, sigma2 and the drive's
    together) of the inertia run taken as one rigid body. ``resonance``: the ring as fitted
    (within a factor of two at two counts), or None where there is none: then a drive of a fifth
    of the moved mass on a belt the encoder could not see stretch (100 kN/m, 10 N s/m). The
    carriage is the moved mass less the drive mass (at least a tenth of the moved mass). Half
    the rigid body's damping starts as sigma2, half as the drive's (at most nine tenths of the
    ring's c1 + bd), and the ring's rest as the belt's; a damping the run did not resolve (not
    positive) counts as 1 N s/m for each. The Coulomb level starts at 1 mN at least.
    """
    ring = resonance or DriveResonance(0.2 * moved_mass, 10.0, 1e5, {}, 0.0)
    md = min(ring.drive_mass, 0.9 * moved_mass)
    half = 0.5 * damping if damping > 0 else 1.0
    bd = min(half, 0.9 * ring.damping)
    return TwoMassModel(max(moved_mass - md, 0.1 * moved_mass), md, ring.belt_stiffness,
                        ring.damping - bd, bd, half, max(coulomb, 1e-3),
                        {n: math.nan for n in NAMES})
