"""
Friction and inertia identification.

The experiment suite, the estimators, finding experiments in data.

- :mod:`.experiments`: the suite as a per-sample schedule, and its simulation;
- :mod:`.data`: the sampled run and what is taken as known;
- :mod:`.estimators`: the fits (friction map, mass, break-away, pre-sliding, ripple);
- :mod:`.detection`: :func:`identify`, the experiments found in the samples and fitted;
- :mod:`.result`: the identified parameters, their standard errors, the YAML.
"""

from .data import ExperimentData, Knowns, TooLittleExcitation
from .detection import identify
from .estimators import (
    breakaway_force,
    estimate_mass,
    fit_friction_map,
    fit_presliding,
    steady_segments,
)
from .result import Identification, parameter_file

__all__ = [
    'ExperimentData',
    'Identification',
    'Knowns',
    'TooLittleExcitation',
    'breakaway_force',
    'estimate_mass',
    'fit_friction_map',
    'fit_presliding',
    'identify',
    'parameter_file',
    'steady_segments',
]
