"""
Friction models: Coulomb + viscous + stiction, Stribeck, LuGre; position and load dependence.

One parameter set, :class:`FrictionParams`, and plain functions on it serve the
plant (the simulated truth), the controller's feed-forward and the
identification. Every function accepts scalars or numpy arrays for velocity
and position (vectorised over samples), and parameter fields may themselves be
arrays (one value per simulated machine).

Friction force convention: the force the contact exerts *against* the motion,
so a carriage sliding at v > 0 feels ``-F`` with ``F = steady_state(p, v) > 0``.

The friction level scales with a position- and load-dependent factor::

    s(x) = (N / N0) (1 + r sin(2 pi x / lambda))

(``normal_force`` N over ``normal_force_nominal`` N0, ripple amplitude r along
the travel with period lambda), the model of a preload that varies along the
guide.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..params import check, param
from .jit import kernel

MODELS = ('coulomb', 'stribeck', 'lugre')


@dataclass(frozen=True)
class FrictionParams:
    """Friction parameters; the names are the ROS parameters under ``friction.``."""

    model: str = param('lugre', '', 'friction model', choices=MODELS)
    coulomb: float = param(8.0, 'N', 'kinetic (Coulomb) friction Fc', 0.0, 1e4)
    static: float = param(10.0, 'N', 'static friction (break-away) Fs', 0.0, 1e4)
    stribeck_velocity: float = param(2e-4, 'm/s', 'Stribeck velocity vs', 1e-7, 10.0)
    stribeck_exponent: float = param(2.0, '', 'Stribeck exponent delta', 0.1, 10.0)
    viscous: float = param(3.0, 'N s/m', 'viscous friction sigma2', 0.0, 1e5)
    sigma0: float = param(3e7, 'N/m', 'LuGre bristle stiffness sigma0', 1.0, 1e10)
    sigma1: float = param(2.5e3, 'N s/m', 'LuGre bristle damping sigma1', 0.0, 1e7)
    ripple_amplitude: float = param(
        0.0, '', 'relative friction variation along the travel (0.1 = +-10%)', 0.0, 0.9)
    ripple_period: float = param(
        0.01, 'm', 'period of the friction ripple along the travel', 1e-6, 10.0
    )
    normal_force: float = param(50.0, 'N', 'normal load on the contact N', 0.0, 1e6)
    normal_force_nominal: float = param(
        50.0, 'N', 'normal load N0 at which coulomb and static are given', 1e-6, 1e6)

    def validate(self) -> 'FrictionParams':
        """Raise ValueError with a reason if the set is not physical; return self."""
        check(self, 'friction.')
        if np.any(np.asarray(self.static) < np.asarray(self.coulomb)):
            raise ValueError(
                f'friction.static ({self.static}) must be >= friction.coulomb ({self.coulomb})'
            )
        return self

    def replace(self, **changes) -> 'FrictionParams':
        return dataclasses.replace(self, **changes).validate()


def stiction_drop(p: FrictionParams):
    """Return the paper's dF = Fo - F in N: static minus kinetic level at the normal load."""
    return p.normal_force / p.normal_force_nominal * (p.static - p.coulomb)


@kernel
def level_factor(x, ripple_amplitude, ripple_period, normal_force, normal_force_nominal):
    """
    Return s(x), the dimensionless friction level at carriage position x (m).

    It comes from the load and the ripple.
    """
    return (
        normal_force
        / normal_force_nominal
        * (1.0 + ripple_amplitude * np.sin(2.0 * np.pi * x / ripple_period))
    )


@kernel
def stribeck_curve(v, s, coulomb, static, stribeck_velocity, stribeck_exponent, kinetic_only):
    """
    Return the Stribeck curve g(v) in N at speed v (m/s) and level factor s.

    s Fc if ``kinetic_only`` (the Coulomb model), else s (Fc + (Fs - Fc) exp(-|v/vs|^delta)).
    """
    if kinetic_only:
        return s * coulomb + 0.0 * v
    return s * (
        coulomb + (static - coulomb) * np.exp(-np.abs(v / stribeck_velocity) ** stribeck_exponent)
    )


@kernel
def kinetic_from(coulomb, static, stribeck_velocity, stribeck_exponent):
    """
    Return the speed in m/s beyond which the Stribeck curve is s Fc to the last bit.

    There (Fs - Fc) exp(-|v/vs|^delta) is below a quarter of the last bit of Fc, so adding it
    rounds to Fc: the plant need not take the power and the exponential. Infinite when Fc is
    not above 0 (no level to round to).
    """
    if not coulomb > 0.0:
        return math.inf
    if not static > coulomb:
        return 0.0
    # |v/vs|^delta beyond this: the term below Fc 2^-55 (half a bit is at least Fc 2^-54), with
    # e^-1 to spare for the rounding of the power and the quotient
    exponent = math.log((static - coulomb) / (coulomb * 2.0 ** -55)) + 1.0
    if exponent <= 0.0:
        return 0.0
    return stribeck_velocity * exponent ** (1.0 / stribeck_exponent) * (1.0 + 1e-9)


def scale(p: FrictionParams, x=0.0):
    """Dimensionless friction level factor s(x) at carriage position x (m)."""
    return level_factor.py_func(
        np.asarray(x, dtype=float),
        p.ripple_amplitude,
        p.ripple_period,
        p.normal_force,
        p.normal_force_nominal,
    )


def level(p: FrictionParams, v, x=0.0):
    """
    Kinetic friction level g(v) > 0 in N at speed v (m/s): the Stribeck curve.

    Coulomb model: s Fc. Stribeck and LuGre: s (Fc + (Fs - Fc) exp(-|v/vs|^delta)).
    """
    return stribeck_curve.py_func(
        np.asarray(v, dtype=float),
        scale(p, x),
        p.coulomb,
        p.static,
        p.stribeck_velocity,
        p.stribeck_exponent,
        p.model == 'coulomb',
    )


def breakaway(p: FrictionParams, x=0.0):
    """Largest static friction force in N at position x: s(x) Fs."""
    return scale(p, x) * p.static


def steady_state(p: FrictionParams, v, x=0.0, smooth_velocity: float = 0.0):
    """
    Friction-velocity map: steady sliding friction in N at speed v (m/s), position x (m).

    ``g(v) sign(v) + sigma2 v``; with ``smooth_velocity`` > 0 the sign is
    replaced by tanh(v / smooth_velocity), the form a feed-forward uses to
    pass through zero without a jump. At v = 0 the value is 0: standing
    still, friction takes any value in [-Fs, Fs].
    """
    v = np.asarray(v, dtype=float)
    sgn = np.tanh(v / smooth_velocity) if smooth_velocity > 0 else np.sign(v)
    return sgn * level(p, v, x) + p.viscous * v
