"""
Adaptive feed-forward: an FIR control filter on the reference, tuned by filtered-reference NLMS.

The paper's eqs. (9)-(10): the output error e(n) = d(n) - g^T u(n) and the
cost J = E[e^2]. Here u(n) is the tap-delay vector of the reference signals
(desired acceleration, desired speed, smooth sign of the desired speed, each
normalised to about 1 by the trajectory limits), g the FIR coefficients in N,
and e the position error (m) left by the feedback loop. The gradient of e^2
passes through the secondary path: from feed-forward force to position error
with the PID loop closed, G(s) = s / (m s^3 + kd s^2 + kp s + ki), discretised
with a zero-order hold. Each reference channel is filtered by that model and
the coefficients move along the normalised filtered reference::

    g <- (1 - mu rho) g + mu e(n) u_f(n) / (delta + |u_f(n)|^2)

(step size mu, leakage rho, regulariser delta), then clipped to +- the
coefficient limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from ..params import param
from .pid import PIDGains
from .trajectory import Desired, TrajectoryLimits

CHANNELS = 3   # desired acceleration, desired speed, smooth sign of the desired speed


@dataclass(frozen=True)
class AdaptiveParams:
    """Adaptive feed-forward settings; the names are the ROS parameters under ``adaptive.``."""

    taps: int = param(4, '', 'FIR length per reference channel', 1, 256)
    step_size: float = param(0.02, '', 'NLMS step size mu (0 < mu < 2)', 0.0, 2.0)
    leakage: float = param(1e-5, '', 'coefficient leakage rho per sample', 0.0, 0.1)
    coefficient_limit: float = param(50.0, 'N', 'bound on each FIR coefficient', 0.0, 1e5)
    regularization: float = param(
        1e-11,
        'm^2/N^2',
        'delta: bounds the NLMS step when the filtered reference '
        'fades (slow or steady motion, which the loop integral rejects anyway)',
        1e-30,
        1.0,
    )


def secondary_path(gains: PIDGains, mass: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Discrete model (b, a) of feed-forward force (N) to position (m) with the PID loop closed."""
    b, a, _ = signal.cont2discrete(
        ([1.0, 0.0], [mass, gains.kd, gains.kp, gains.ki]), dt, method='zoh'
    )
    return np.ravel(b), np.ravel(a)


class AdaptiveFeedforward:
    """FIR feed-forward on the reference signals; ``step(des, error)`` returns its force in N."""

    def __init__(
        self,
        params: AdaptiveParams,
        gains: PIDGains,
        limits: TrajectoryLimits,
        smooth_velocity: float,
        mass: float,
        dt: float,
    ):
        self.dt = dt
        self.configure(params, gains, limits, smooth_velocity, mass)
        self.reset()

    def configure(self, params: AdaptiveParams, gains: PIDGains, limits: TrajectoryLimits,
                  smooth_velocity: float, mass: float) -> None:
        """
        Take new settings.

        The coefficients carry over (resized if the tap count changed).
        """
        self.p, self.limits, self.smooth = params, limits, smooth_velocity
        self.b, self.a = secondary_path(gains, mass, self.dt)
        if hasattr(self, 'weights') and self.weights.shape[0] != params.taps:
            self.reset()

    def reset(self) -> None:
        n = self.p.taps
        self.weights = np.zeros((n, CHANNELS))     # N per unit of each normalised channel
        self.history = np.zeros((n, CHANNELS))     # reference tap-delay line u(n)
        self.filtered = np.zeros((n, CHANNELS))    # the same through the secondary path
        self.zi = np.zeros((len(self.a) - 1, CHANNELS))

    def channels(self, des: Desired) -> np.ndarray:
        lim = self.limits
        return np.array([des.acceleration / lim.max_acceleration, des.velocity / lim.max_velocity,
                         np.tanh(des.velocity / self.smooth)])

    def step(self, des: Desired, error):
        """
        Adapt on the position error and return the force (N).

        The error in m, one per machine for a batch.
        """
        u = self.channels(des)
        uf, self.zi = signal.lfilter(self.b, self.a, u[None, :], axis=0, zi=self.zi)
        self.history = np.roll(self.history, 1, axis=0)
        self.filtered = np.roll(self.filtered, 1, axis=0)
        self.history[0], self.filtered[0] = u, uf[0]
        e = np.asarray(error, dtype=float)
        per_machine = (slice(None), slice(None)) + (None,) * e.ndim
        p = self.p
        norm = p.regularization + float(np.sum(self.filtered ** 2))
        if self.weights.ndim < 2 + e.ndim:   # first step of a batch: one filter per machine
            self.weights = self.weights[per_machine] + 0.0 * e
        self.weights = np.clip((1.0 - p.step_size * p.leakage) * self.weights
                               + p.step_size * e * self.filtered[per_machine] / norm,
                               -p.coefficient_limit, p.coefficient_limit)
        return np.sum(self.weights * self.history[per_machine], axis=(0, 1))
