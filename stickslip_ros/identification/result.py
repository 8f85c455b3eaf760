"""
What identification gives.

The identified parameters with their standard errors, and the YAML for them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..param_file import to_yaml
from .estimators import FrictionFit, MassFit, PreslidingFit

RIPPLE_FLOOR = 0.01   # relative friction ripple below this is not reported (map misfit reaches it)
# a value whose standard error is more than this share of it is not resolved by the data: it is
# given with its error and marked so (sigma2 0.5 N s/m on rigs of 10-21 N of friction: 14-54 %,
# vs on a staircase that barely reaches the Stribeck curve: 15-23 %)
RESOLVED = 0.1


@dataclass
class Identification:
    """Everything identified from one experiment run, with standard errors."""

    mass: MassFit                          # from the accelerometer
    mass_desired: MassFit | None  # from the desired acceleration (None without a trajectory)
    friction: FrictionFit                  # symmetric map, Fs from break-away
    plus: FrictionFit | None  # the map of each direction on its own (None: too few speeds)
    minus: FrictionFit | None
    breakaway: tuple[float, float]         # Fs measured in + and - direction, N (magnitudes)
    static_stderr: float  # half their spread, at least the belt force of a count, N
    presliding: PreslidingFit
    ripple: tuple[float, float, float]     # amplitude, period m, amplitude stderr
    speeds: np.ndarray                     # steady speeds of the map points, m/s
    forces: np.ndarray                     # their mean friction, N
    rejected: list[float]                  # speed steps left out (no steady sliding there), m/s
    # vs is only an upper bound: no steady sliding where the curve falls
    stribeck_bound: bool = False
    # sigma0 is only a lower bound: the pre-sliding ring and its alias about the Nyquist frequency
    # fit alike (or, without the plant fit, the ring is not resolved at the sample rate)
    sigma0_bound: bool = False
    # sigma0, sigma1 fitted on the simulated plant (detection.fit_presliding_on_plant): False
    # where the estimates made no plant (the linear ring fit as it read)
    presliding_on_plant: bool = False

    def parameters(self) -> dict:
        """Return the controller's parameters by their ROS names: ``mass`` and ``friction.*``."""
        amp, period, err = self.ripple
        significant = amp > max(4 * err, RIPPLE_FLOOR)
        return {
            'mass': self.mass.mass,
            'friction.model': 'lugre',
            **self.friction.as_params(),
            'friction.sigma0': self.presliding.sigma0,
            'friction.sigma1': max(0.0, self.presliding.sigma1),
            'friction.ripple_amplitude': amp if significant else 0.0,
            'friction.ripple_period': period if significant else 0.01,
        }

    def unresolved(self) -> dict:
        """
        Return the relative standard errors above :data:`RESOLVED`, by parameter name.

        These values are fitted, but the data do not pin them down; a bound has no standard
        error and is not among them.
        """
        values = self.parameters()
        return {name: err / abs(values[name]) for name, err in self.uncertainties().items()
                if math.isfinite(err) and err > RESOLVED * abs(values[name])}

    def caveats(self) -> dict:
        """
        Return, by parameter name, what keeps a value from being taken as identified.

        ``'upper bound'`` (vs), ``'lower bound'`` (sigma0), or ``'not resolved (N % standard
        error)'`` (:meth:`unresolved`); a value without a caveat is not listed.
        """
        out = {name: f'not resolved ({share:.0%} standard error)'
               for name, share in self.unresolved().items()}
        if self.stribeck_bound:
            out['friction.stribeck_velocity'] = 'upper bound'
        if self.sigma0_bound:
            out['friction.sigma0'] = 'lower bound'
        return out

    def uncertainties(self) -> dict:
        """
        Return the standard errors of :meth:`parameters`, by the same names.

        A fixed or given value has none.
        """
        f = self.friction.stderr
        out = {'mass': self.mass.stderr, 'friction.sigma0': self.presliding.stderr['sigma0'],
               'friction.sigma1': self.presliding.stderr['sigma1'],
               'friction.static': self.static_stderr}
        out.update({'friction.' + k: v for k, v in f.items() if k != 'offset'})
        if self.parameters()['friction.ripple_amplitude']:
            out['friction.ripple_amplitude'] = self.ripple[2]
        return out


def parameter_file(result: Identification, node: str = 'controller', source: str = '') -> str:
    """
    Return the controller's parameter file (``--params-file``) with the identified values.

    They are ``mass`` and ``friction.*``.

    Each line's comment gives the standard error, or says the value was
    taken as known or is a bound.
    """
    values, errors, loose = result.parameters(), result.uncertainties(), result.unresolved()
    comments = {}
    for name, value in values.items():
        if name == 'friction.stribeck_velocity' and result.stribeck_bound:
            comments[name] = 'm/s; upper bound: no steady sliding where the Stribeck curve falls'
        elif name == 'friction.sigma0' and result.sigma0_bound:
            comments[name] = ('N/m; lower bound: the pre-sliding ring is not resolved at the '
                              'sample rate (near half of it, it and its alias fit alike)')
        elif name in loose:
            comments[name] = (f'+- {errors[name]:.2g} (1 standard error, {loose[name]:.0%} of '
                              'it: not resolved by these data)')
        elif name in errors and math.isfinite(errors[name]):
            comments[name] = f'+- {errors[name]:.2g} (1 standard error)'
        elif name == 'friction.stribeck_exponent':
            comments[name] = 'taken as known'
    m = result.mass_desired
    header = (f'Identified by {source or "stickslip_ros"}: load with --params-file.\n'
              f'mass from the accelerometer; from the desired acceleration: '
              + (f'{m.mass:.4g} +- {m.stderr:.2g} kg' if m else 'no trajectory in the data') + '\n'
              f'break-away force + / -: {result.breakaway[0]:.4g} / {result.breakaway[1]:.4g} N; '
              f'map from {len(result.speeds)} steady speeds, '
              f'residual {result.friction.rms:.2g} N\n'
              'sigma0, sigma1 from the pre-sliding ring'
              + (', fitted on the simulated plant' if result.presliding_on_plant else
                 ' as the linear ring fit read it (not fitted on the simulated plant)'))
    return to_yaml(node, values, comments, header)
