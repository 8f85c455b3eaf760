"""
Stick-slip theory of the paper (Dragan & Hagiu, BALKANTRIB'05), eqs. (1)-(8).

The model is eq. (1): a mass ``m`` pulled at drive speed ``v`` through a
spring ``k`` with damping ``c1``; kinetic friction ``F - c2 x'`` while it slides,
static friction up to ``Fo`` while it sticks::

    m x'' + c1 (x' - v) - k (x0 + v t - x) + F - c2 x' = 0

Non-dimensional groups (the paper's notation)::

    alpha  = (c1 - c2) / (2 sqrt(k m))   damping ratio of the sliding motion, -
    omega0 = sqrt(k / m)                 natural frequency, rad/s
    A      = dF / (v sqrt(k m))          stick-slip number, -, dF = Fo - F in N

Each result exists twice where the paper approximates: ``*_published`` is the
formula as printed (small damping: damped frequency taken as omega0), the
plain name is the exact counterpart from the closed-form solution of eq. (1)
with damped frequency ``omega0 sqrt(1 - alpha^2)``.  Continuous sliding needs
``A < A_c(alpha)``; below ``v_c`` the motion is a periodic stick-slip.

All functions are plain numerics on floats; units are SI.
"""

from __future__ import annotations

import functools
import math

from scipy.optimize import brentq

__all__ = [
    'alpha', 'omega0', 'a_number', 'critical_a', 'critical_a_published',
    'critical_velocity', 'slip_velocity', 'slip_displacement', 'slip_duration',
    'jump', 'jump_published', 'stick_slip_period', 'worst_position_error',
    'least_added_damping', 'alpha_for_critical_a',
]

_A_MAX = 1e6        # upper end of the A search; A_c grows without bound as alpha -> 1
_ALPHA_MAX = 0.95   # largest damping ratio the inverse searches (exact A_c(0.95) ~ 1e4)


def alpha(c1: float, c2: float, stiffness: float, mass: float) -> float:
    """
    Damping ratio of the sliding motion, (c1 - c2) / (2 sqrt(k m)), dimensionless.

    c1: belt (spring) damping in N s/m; c2: slope of the falling kinetic
    friction curve in N s/m (positive when friction falls with speed);
    stiffness k in N/m; mass m in kg.
    """
    return (c1 - c2) / (2.0 * math.sqrt(stiffness * mass))


def omega0(stiffness: float, mass: float) -> float:
    """Undamped natural frequency sqrt(k/m) in rad/s."""
    return math.sqrt(stiffness / mass)


def a_number(delta_f: float, velocity: float, stiffness: float, mass: float) -> float:
    """Return the paper's A = dF / (v sqrt(k m)), dimensionless (dF in N, v in m/s)."""
    return delta_f / (velocity * math.sqrt(stiffness * mass))


def _beta(a: float) -> float:
    if not -1.0 < a < 1.0:
        raise ValueError(f'alpha must lie in (-1, 1) for the sliding motion to oscillate, got {a}')
    return math.sqrt(1.0 - a * a)


def _critical(excess, alpha_: float) -> float:
    """
    Return the root A_c of ``excess`` (eq. 4 in one of its forms) at damping ratio ``alpha_``.

    Undamped or negatively damped (alpha <= 0), the sliding oscillation never decays: stick-slip
    at every speed, A_c = 0. From alpha = 1 on, or with A_c beyond 10^6 (alpha above about
    0.975; v_c under 10^-6 dF / sqrt(k m), nanometres a second on a lab rig), it is taken as
    infinite: continuous sliding at every speed.
    """
    if alpha_ <= 0.0:
        return 0.0
    if alpha_ >= 1.0 or (excess(1e-9, alpha_) > 0) == (excess(_A_MAX, alpha_) > 0):
        return math.inf
    return brentq(excess, 1e-9, _A_MAX, args=(alpha_,), xtol=1e-14, rtol=1e-13)


def _theta_min(a_c: float, al: float, beta: float) -> float:
    """
    Phase omega0*t of the first velocity minimum after break-away.

    The stationary points of x'(t) satisfy tan(beta theta) = A beta / (A alpha - 1);
    atan2 picks the first one (the velocity maximum, in (0, pi)); the minimum
    is half a damped period later. This is the branch eq. (4) needs.
    """
    return (math.atan2(a_c * beta, a_c * al - 1.0) + math.pi) / beta


def _excess_published(a_c: float, al: float) -> float:
    # eq. (4): 2 alpha arctg(A/(A alpha - 1)) - ln(1 + A^2 - 2 A alpha) = 0 on the branch above
    return 2.0 * al * _theta_min(a_c, al, 1.0) - math.log(1.0 + a_c * a_c - 2.0 * a_c * al)


def _excess_exact(a_c: float, al: float) -> float:
    # log of e^{-alpha theta}[cos + b sin] at the first minimum; x'_min = 0 <=> value 1
    beta = _beta(al)
    th = _theta_min(a_c, al, beta)
    b = (al - a_c) / beta
    val = math.exp(-al * th) * (math.cos(beta * th) + b * math.sin(beta * th))
    return -math.log(val) if val > 0 else -math.inf


@functools.lru_cache(maxsize=1024)
def critical_a_published(alpha_: float) -> float:
    """A_c(alpha) from eq. (4) as printed (small-damping form), dimensionless; see _critical."""
    return _critical(_excess_published, alpha_)


@functools.lru_cache(maxsize=1024)
def critical_a(alpha_: float, exact: bool = False) -> float:
    """
    Critical stick-slip number A_c of eq. (4), dimensionless.

    ``exact=False`` solves eq. (4) as published; ``exact=True`` solves the exact
    condition (the first velocity minimum of the sliding solution touches zero,
    with the damped frequency). Continuous sliding needs A < A_c.

    0 for alpha <= 0 (stick-slip at every speed), infinite from alpha = 1 on (continuous
    sliding at every speed); see :func:`_critical`. Both are remembered per alpha: a rig's
    stick-slip monitor asks again at every new drive speed (once a sample while the
    identification sweeps it), with the same alpha.
    """
    if not exact:
        return critical_a_published(alpha_)
    return _critical(_excess_exact, alpha_)


def critical_velocity(delta_f: float, alpha: float, stiffness: float, mass: float,
                      exact: bool = False) -> float:
    """
    Critical drive speed v_c = dF / (A_c sqrt(k m)) of eq. (5), in m/s.

    Below v_c the carriage stick-slips. delta_f = Fo - F in N, stiffness in
    N/m, mass in kg; ``exact`` selects the exact A_c instead of eq. (4). Infinite without
    damping (alpha <= 0), 0 from alpha = 1 on.
    """
    a_c = critical_a(alpha, exact)
    return math.inf if a_c == 0.0 else delta_f / (a_c * math.sqrt(stiffness * mass))


def slip_velocity(t, velocity: float, alpha_: float, a: float, omega: float,
                  exact: bool = True):
    """
    Carriage speed x'(t) in m/s during a slip that starts from rest at t=0 (eq. 3).

    t in s (scalar or numpy array), velocity = drive speed v in m/s, a = A,
    omega = omega0 in rad/s. ``exact=False`` is eq. (3) as printed.
    """
    import numpy as np
    beta = _beta(alpha_) if exact else 1.0
    th = omega * np.asarray(t, dtype=float)
    b = (alpha_ - a) / beta
    return velocity * (1.0 - np.exp(-alpha_ * th) * (np.cos(beta * th) + b * np.sin(beta * th)))


def slip_displacement(t, velocity: float, alpha_: float, a: float, omega: float,
                      exact: bool = True):
    """Carriage travel x(t) - x(0) in m since break-away (the integral of eq. 3; eq. 2)."""
    import numpy as np
    beta = _beta(alpha_) if exact else 1.0
    th = omega * np.asarray(t, dtype=float)
    b = (alpha_ - a) / beta
    # antiderivative of e^{-alpha th}(cos + b sin) in th (alpha^2 + beta^2 = 1 when exact)
    norm = alpha_ * alpha_ + beta * beta

    def prim(u):
        e = np.exp(-alpha_ * u)
        c, s = np.cos(beta * u), np.sin(beta * u)
        return e * ((-alpha_ * c + beta * s) + b * (-alpha_ * s - beta * c)) / norm

    return velocity / omega * (th - (prim(th) - prim(0.0)))


def slip_duration(alpha_: float, a: float, omega: float) -> float:
    """
    Duration in s of one slip (break-away to re-stick) of the exact solution.

    Raises ValueError when A < A_c (the carriage never sticks again).
    """
    beta = _beta(alpha_)
    th_max = (math.atan2(a * beta, a * alpha_ - 1.0)) / beta
    th_min = th_max + math.pi / beta

    def w(th):
        return 1.0 - math.exp(-alpha_ * th) * (
            math.cos(beta * th) + (alpha_ - a) / beta * math.sin(beta * th)
        )

    if w(th_min) > 0.0:
        raise ValueError(
            f'A = {a:.4g} is below A_c({alpha_:.4g}) = {critical_a(alpha_, True):.4g}: '
            'continuous sliding, no stick-slip'
        )
    return brentq(w, th_max, th_min, xtol=1e-14) / omega


def jump_published(delta_f: float, stiffness: float, alpha_: float) -> float:
    """Jump s = dF/k (2 - pi alpha) of eq. (7), in m (the v -> 0, small-damping limit)."""
    return delta_f / stiffness * (2.0 - math.pi * alpha_)


def jump(delta_f: float, stiffness: float, mass: float, alpha_: float, velocity: float) -> float:
    """
    Exact carriage travel in m during one slip at drive speed ``velocity`` (m/s).

    Counterpart of eq. (7) without its approximations; tends to
    dF/k (1 + exp(-pi alpha / sqrt(1 - alpha^2))) as v -> 0.
    """
    a = a_number(delta_f, velocity, stiffness, mass)
    om = omega0(stiffness, mass)
    ts = slip_duration(alpha_, a, om)
    return float(slip_displacement(ts, velocity, alpha_, a, om))


def stick_slip_period(delta_f: float, stiffness: float, mass: float, alpha_: float,
                      velocity: float) -> float:
    """
    Period in s of the stick-slip cycle.

    Jump / drive speed (the carriage keeps up on average).
    """
    return jump(delta_f, stiffness, mass, alpha_, velocity) / velocity


def worst_position_error(delta_f: float, stiffness: float) -> float:
    """Worst-case positioning error 2 dF/k of eq. (8) (alpha = 0), in m."""
    return 2.0 * delta_f / stiffness


def alpha_for_critical_a(a: float, exact: bool = True) -> float:
    """
    Smallest damping ratio alpha whose A_c(alpha) equals ``a`` (A_c rises with alpha).

    0 where ``a`` is at most A_c(10^-6) (0.0035): the answer lies below 10^-6.
    """
    if a <= critical_a(1e-6, exact):
        return 0.0
    top = critical_a(_ALPHA_MAX, exact)
    if a >= top:
        raise ValueError(f'A = {a:.4g} needs alpha above {_ALPHA_MAX} (A_c there is {top:.4g}): '
                         'no damping ratio below critical keeps this speed sliding')
    return brentq(lambda al: critical_a(al, exact) - a, 1e-6, _ALPHA_MAX, xtol=1e-13)


def least_added_damping(delta_f: float, velocity: float, stiffness: float, mass: float,
                        c1: float, c2: float = 0.0, margin: float = 0.0,
                        exact: bool = True) -> float:
    """
    Least extra damping in N s/m that keeps drive speed ``velocity`` free of stick-slip.

    The "optimum active control": the smallest added c such that
    A_c((c1 + c - c2) / (2 sqrt(k m))) >= (1 + margin) A at this speed.
    Zero when the speed is already above v_c with that margin. Where A is beyond A_c(0.95)
    (a slow drive with a large stiction drop), it is the damping to alpha = 1, which keeps every
    speed sliding; the least lies between.
    """
    target = (1.0 + margin) * a_number(delta_f, velocity, stiffness, mass)
    needed = alpha_for_critical_a(target, exact) if target < critical_a(_ALPHA_MAX, exact) else 1.0
    return max(0.0, 2.0 * math.sqrt(stiffness * mass) * needed - (c1 - c2))
