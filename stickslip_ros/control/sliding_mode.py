"""
Discrete-time sliding-mode position control (reaching-law design, Gao et al. 1995).

Sliding variable on the position error e = x_des - x (m) and its rate::

    s = e' + lambda e                       (m/s)

Discrete reaching law over one sample period T::

    s(k+1) = (1 - q T) s(k) - eta T sat(s(k) / phi)

with the nominal model m x'' = u - d it gives the force::

    u = m (x_des'' + lambda e' + q s) + m eta sat(s / phi)

``use_model: false`` drops the equivalent-control part m (x_des'' + lambda e').
The switching force ``switching_gain`` = m eta (N) must exceed the friction and
other disturbances it has to reject. In discrete time the relay cannot slide
exactly: one sample of it moves s by eta T, so the boundary layer phi (m/s)
must be at least that wide or the law chatters; the validation keeps the whole
speed gain m (lambda + q) + m eta / phi below m / T. Inside that band stiction
can hold the carriage a few counts off, so an integral action with the
anti-hunting habits of the PID (:class:`~.pid.StictionIntegral`, gain
``integral_gain``) finishes the positioning. No friction model is needed.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..model.measurement import Measurement
from ..model.ops import backend_for
from ..params import check, param
from .pid import PIDGains, StictionIntegral
from .trajectory import Desired


@dataclass(frozen=True)
class SlidingModeParams:
    """Sliding-mode settings; the names are the ROS parameters under ``smc.``."""

    surface_bandwidth: float = param(
        150.0, '1/s', 'lambda: the sliding surface s = de/dt + lambda e', 0.0, 1e4
    )
    reaching_rate: float = param(
        50.0, '1/s', 'q: linear rate of the discrete reaching law (q T < 1)', 0.0, 1e5
    )
    switching_gain: float = param(
        20.0, 'N', 'force of the switching term, above the friction it rejects', 0.0, 1e5
    )
    boundary_layer: float = param(6e-3, 'm/s', 'phi: width of the boundary layer on s', 1e-9, 10.0)
    use_model: bool = param(
        True, '', 'add the nominal-model equivalent control m (a_des + lambda de/dt)'
    )
    integral_gain: float = param(
        4.0e6,
        'N/(m s)',
        'integral action on the position error (with the gains.* '
        'deadband, release and reset); 0 turns it off',
        0.0,
        1e12,
    )

    def validate(self, dt: float, mass: float) -> 'SlidingModeParams':
        check(self, 'smc.')
        if self.reaching_rate * dt >= 1.0:
            raise ValueError(
                f'smc.reaching_rate ({self.reaching_rate} 1/s) times the sample period '
                f'({dt} s) must stay below 1 for a stable discrete reaching law'
            )
        speed_gain = (
            mass * (self.surface_bandwidth + self.reaching_rate)
            + self.switching_gain / self.boundary_layer
        )
        if speed_gain * dt >= mass:
            raise ValueError(
                f'smc: the speed gain m (lambda + q) + switching_gain / boundary_layer = '
                f'{speed_gain:.4g} N s/m must stay below m / T = {mass / dt:.4g} N s/m, or the '
                f'discrete law chatters; widen smc.boundary_layer'
            )
        return self


class SlidingMode:
    """Discrete-time SMC; ``step()`` returns the force in N."""

    def __init__(
        self,
        params: SlidingModeParams,
        gains: PIDGains,
        mass: float,
        dt: float,
        effort_limit: float,
    ):
        self.integral = StictionIntegral(gains, params.integral_gain, dt)
        self.configure(params, gains, mass, effort_limit)

    def configure(
        self, params: SlidingModeParams, gains: PIDGains, mass: float, effort_limit: float
    ) -> None:
        self.p, self.mass, self.limit = params, mass, effort_limit
        self.integral.configure(gains, params.integral_gain)

    def reset(self) -> None:
        self.integral.reset()

    def sliding_variable(self, des: Desired, meas: Measurement):
        """Return the sliding variable s = e' + lambda e in m/s."""
        e = des.position - meas.position
        return (des.velocity - meas.velocity) + self.p.surface_bandwidth * e

    def step(self, des: Desired, meas: Measurement, known_force=0.0):
        """Force (N); ``known_force`` (N) is a modelled disturbance cancelled with the model."""
        p, m = self.p, self.mass
        s = self.sliding_variable(des, meas)
        ops = backend_for(s)
        u = m * p.reaching_rate * s + p.switching_gain * ops.clip(s / p.boundary_layer, -1.0, 1.0)
        if p.use_model:
            u = (
                u
                + m * (des.acceleration + p.surface_bandwidth * (des.velocity - meas.velocity))
                + known_force
            )
        raw = u + self.integral.value
        out = ops.clip(raw, -self.limit, self.limit)
        self.integral.update(des.position - meas.position, raw, out, des.velocity == 0.0)
        return out
