"""Discrete-time sliding-mode position control (reaching-law design, Gao et al. 1995).

Sliding variable on the position error e = x_des - x (m) and its rate::

    s = e' + lambda e                       (m/s)

Discrete reaching law over one sample period T::

    s(k+1) = (1 - q T) s(k) - eta T sat(s(k) / phi)

with the nominal model m x'' = u - d it gives the force::

    u = m (x_des'' + lambda e' + q s) + m eta sat(s / phi)

``use_model: false`` drops the equivalent-control part m (x_des'' + lambda e').
The switching force ``switching_gain`` = m eta (N) must exceed the friction and
other disturbances it has to reject; the boundary layer phi (m/s) turns the
relay into a steep linear law inside it, against chattering on the speed noise.
No friction model is needed: the switching term rejects it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .measurement import Measurement
from .params import check, param
from .trajectory import Desired


@dataclass(frozen=True)
class SlidingModeParams:
    """Sliding-mode settings; the names are the ROS parameters under ``smc.``."""

    surface_bandwidth: float = param(60.0, '1/s', 'lambda: the sliding surface s = de/dt + lambda e', 0.0, 1e4)
    reaching_rate: float = param(80.0, '1/s', 'q: linear rate of the discrete reaching law (q T < 1)', 0.0, 1e5)
    switching_gain: float = param(20.0, 'N', 'force of the switching term, above the friction it rejects',
                                  0.0, 1e5)
    boundary_layer: float = param(2e-3, 'm/s', 'phi: width of the boundary layer on s', 1e-9, 10.0)
    use_model: bool = param(True, '', 'add the nominal-model equivalent control m (a_des + lambda de/dt)')

    def validate(self, dt: float) -> 'SlidingModeParams':
        check(self, 'smc.')
        if self.reaching_rate * dt >= 1.0:
            raise ValueError(f'smc.reaching_rate ({self.reaching_rate} 1/s) times the sample period '
                             f'({dt} s) must stay below 1 for a stable discrete reaching law')
        return self


class SlidingMode:
    """Discrete-time SMC; ``step()`` returns the force in N."""

    def __init__(self, params: SlidingModeParams, mass: float, effort_limit: float):
        self.configure(params, mass, effort_limit)

    def configure(self, params: SlidingModeParams, mass: float, effort_limit: float) -> None:
        self.p, self.mass, self.limit = params, mass, effort_limit

    def reset(self) -> None:
        """Memoryless: nothing to clear."""

    def sliding_variable(self, des: Desired, meas: Measurement):
        """s = e' + lambda e in m/s."""
        e = des.position - meas.position
        return (des.velocity - meas.velocity) + self.p.surface_bandwidth * e

    def step(self, des: Desired, meas: Measurement, known_force=0.0):
        """Force (N); ``known_force`` (N) is a modelled disturbance cancelled with the model."""
        p, m = self.p, self.mass
        s = self.sliding_variable(des, meas)
        u = m * p.reaching_rate * s + p.switching_gain * np.clip(s / p.boundary_layer, -1.0, 1.0)
        if p.use_model:
            u = u + m * (des.acceleration + p.surface_bandwidth * (des.velocity - meas.velocity)) + known_force
        return np.clip(u, -self.limit, self.limit)
