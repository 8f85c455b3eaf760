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
from .stribeck_fit import StribeckFit
from .two_mass_fit import DriveResonance, TwoMassModel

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
    # vs fitted on the plant to the held break-aways (stribeck_fit), or why it is not (the
    # staircase's value or bound stands)
    stribeck: StribeckFit | str = 'not fitted'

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
        return {name: err / abs(values[name]) if values[name] else math.inf
                for name, err in self.uncertainties().items()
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

    def bounds(self) -> dict:
        """Return, by parameter name, the comment of a value that is only a bound."""
        out = {}
        if self.stribeck_bound:
            out['friction.stribeck_velocity'] = STRIBECK_BOUND
        if self.sigma0_bound:
            out['friction.sigma0'] = ('N/m; lower bound: the pre-sliding ring is not resolved '
                                      'at the sample rate (near half of it, it and its alias fit '
                                      'alike)')
        return out

    def header(self) -> list[str]:
        """Return the parameter file's summary lines: where the values came from."""
        m = self.mass_desired
        return ['mass from the accelerometer; from the desired acceleration: '
                + (f'{m.mass:.4g} +- {m.stderr:.2g} kg' if m else 'no trajectory in the data'),
                f'break-away force + / -: {self.breakaway[0]:.4g} / {self.breakaway[1]:.4g} N; '
                f'map from {len(self.speeds)} steady speeds, residual {self.friction.rms:.2g} N',
                'sigma0, sigma1 from the pre-sliding ring'
                + (', fitted on the simulated plant' if self.presliding_on_plant else
                   ' as the linear ring fit read it (not fitted on the simulated plant)')
                + ('; of it and its alias about half the sample rate, which fit it alike, the '
                   'one the break-aways\' transients kept'
                   if isinstance(self.stribeck, StribeckFit) and self.stribeck.ring else ''),
                self._stribeck_line()]

    def _stribeck_line(self) -> str:
        s = self.stribeck
        if isinstance(s, str):
            return f'stribeck_velocity from the staircase, not from the transients: {s}'
        return (f'stribeck_velocity fitted on the simulated plant to {s.ramps} held break-aways: '
                f'{s.stribeck_velocity:.3g} +- {s.stderr:.2g} m/s (the fit alone '
                f'{s.fit_stderr:.2g}; misfit {s.chi2:.2f} times the noise)'
                + (f'; left out: {"; ".join(s.left_out)}' if s.left_out else ''))


STRIBECK_BOUND = 'm/s; upper bound: no steady sliding where the Stribeck curve falls'


@dataclass
class MotorIdentification:
    """
    Everything identified through the motor alone (:mod:`.motor_suite`), with standard errors.

    The two-mass model from the sliding fit and the stuck ring, Fs from the break-away ramps
    through the belt, the friction map from the staircase; the ``two_mass`` settings derived
    from them by the commissioning rules (:mod:`..control.commissioning`).
    """

    model: TwoMassModel
    ring: DriveResonance | None            # the drive's ring against the stuck carriage
    friction: FrictionFit                  # symmetric map, Fs from break-away
    breakaway: tuple[float, float]         # Fs through the belt, + and - direction, N
    static_stderr: float
    speeds: np.ndarray                     # steady speeds of the map points, m/s
    forces: np.ndarray                     # their mean friction, N
    rejected: list[float]                  # speed steps without steady sliding, m/s
    stribeck_bound: bool
    settings: dict                         # the two_mass.* settings the rules give
    effort_limit: float | None             # the rig's motor limit, N (None: not known)
    mass_desired: None = None              # (the carriage set's second mass estimate)
    sigma0_bound: bool = False

    @property
    def carriage_mass(self) -> float:
        return self.model.carriage_mass

    def parameters(self) -> dict:
        """Return the controller's parameters by ROS name: the two-mass model, friction, gains."""
        m = self.model
        return {
            'mass': m.moved_mass,
            'two_mass.drive_mass': m.drive_mass,
            'two_mass.drive_damping': m.drive_damping,
            'belt.stiffness': m.belt_stiffness,
            'belt.damping': m.belt_damping,
            'friction.model': 'stribeck',
            **self.friction.as_params(),
            **({'effort_limit': self.effort_limit} if self.effort_limit is not None else {}),
            **self.settings,
        }

    def uncertainties(self) -> dict:
        """Return the standard errors of :meth:`parameters` (the identified ones), same names."""
        m, f = self.model, self.friction.stderr
        out = {'mass': m.moved_mass_stderr, 'two_mass.drive_mass': m.stderr['drive_mass'],
               'two_mass.drive_damping': m.stderr['drive_damping'],
               'belt.stiffness': m.stderr['belt_stiffness'],
               'belt.damping': m.stderr['belt_damping'], 'friction.static': self.static_stderr}
        out.update({'friction.' + k: v for k, v in f.items() if k != 'offset'})
        return out

    unresolved = Identification.unresolved
    caveats = Identification.caveats

    def bounds(self) -> dict:
        return {'friction.stribeck_velocity': STRIBECK_BOUND} if self.stribeck_bound else {}

    def header(self) -> list[str]:
        m, ring = self.model, self.ring
        return [f'through the motor alone: moved mass {m.moved_mass:.4g} kg, carriage '
                f'{m.carriage_mass:.4g} +- {m.stderr["carriage_mass"]:.2g} kg (mass less '
                f'two_mass.drive_mass)',
                'the drive ring against the stuck carriage: '
                + (f'{ring.frequency:.3g} Hz over {ring.counts:.0f} encoder counts' if ring
                   else 'not resolved by the encoder (the model from the sliding fit alone)'),
                f'break-away force through the belt + / -: {self.breakaway[0]:.4g} / '
                f'{self.breakaway[1]:.4g} N; map from {len(self.speeds)} steady speeds, '
                f'residual {self.friction.rms:.2g} N',
                'friction.sigma0, sigma1 are not identified through the motor (the belt hides '
                'the bristles): the controller keeps its own',
                'the two_mass settings below the model follow from it by the commissioning rules '
                '(control/commissioning.py)']


def parameter_file(result: Identification | MotorIdentification, node: str = 'controller',
                   source: str = '') -> str:
    """
    Return the controller's parameter file (``--params-file``) with the identified values.

    Each line's comment gives the standard error, or says the value was taken as known, is a
    bound, or was derived from the others.
    """
    values, errors, loose = result.parameters(), result.uncertainties(), result.unresolved()
    bounds = result.bounds()
    comments = {}
    for name, value in values.items():
        if name in bounds:
            comments[name] = bounds[name]
        elif name in loose:
            comments[name] = (f'+- {errors[name]:.2g} (1 standard error, {loose[name]:.0%} of '
                              'it: not resolved by these data)')
        elif name in errors and math.isfinite(errors[name]):
            comments[name] = f'+- {errors[name]:.2g} (1 standard error)'
        elif name == 'friction.stribeck_exponent':
            comments[name] = 'taken as known'
        elif name == 'effort_limit':
            comments[name] = "the rig's limits.max_effort"
        elif name.startswith('two_mass.'):
            comments[name] = 'derived'
    header = '\n'.join([f'Identified by {source or "stickslip_ros"}: load with --params-file.',
                        *result.header()])
    return to_yaml(node, values, comments, header)
