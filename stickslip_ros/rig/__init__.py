"""
The rig as a driver sees it.

Its parameter set, one sample, the simulated rig, the paper's operating point.

- :mod:`.config`: :class:`RigConfig`, every parameter of ``rig_node`` but a backend's own;
- :mod:`.sample`: :class:`Sample`, one reading of the sensors and the forces;
- :mod:`.sim`: :class:`SimRig`, plant + sensors + actuator guard behind the one sample step;
- :mod:`.operating_point`: alpha, A, v_c and the jump of eq. (1) for a configuration.
"""

from .config import RigConfig, SimParams
from .operating_point import OperatingPoint, operating_point
from .sample import Sample
from .sim import SimRig

__all__ = ['OperatingPoint', 'RigConfig', 'Sample', 'SimParams', 'SimRig', 'operating_point']
