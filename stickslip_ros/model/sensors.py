"""
Rig sensors: a quantised linear transducer, an accelerometer, and the speed a rig would estimate.

The true state stays with the plant; these functions turn it into what the
DAQ reads. Noise comes from a seeded numpy Generator, so a run is repeatable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..params import param

COUNT = 5e-6   # m, one count of the paper's linear transducer: the default resolution
NORMAL_BLOCK = 1024   # standard normal draws taken at a time for one machine's noise


@dataclass(frozen=True)
class SensorParams:
    """Sensor chain; the names are the ROS parameters under ``sensor.``."""

    position_resolution: float = param(
        COUNT, 'm', 'linear transducer resolution (one count)', 0.0, 1e-2
    )
    drive_resolution: float = param(
        COUNT,
        'm',
        'drive position encoder resolution (the motor encoder, ' 'one count at the belt)',
        0.0,
        1e-2,
    )
    position_noise: float = param(1e-6, 'm', 'position noise std before quantisation', 0.0, 1e-2)
    acceleration_noise: float = param(0.01, 'm/s^2', 'accelerometer noise std', 0.0, 100.0)
    velocity_bandwidth: float = param(
        50.0,
        'Hz',
        'bandwidth of the speed observer that fuses position and acceleration',
        0.1,
        1e4,
    )


def quantise(x, resolution: float):
    """Transducer reading of position x (m): the nearest multiple of ``resolution`` (m)."""
    if resolution <= 0:
        return x
    if isinstance(x, float):   # one machine: plain floats, as numpy gives them (-0.0 included)
        q = x / resolution
        return math.copysign(round(q), q) * resolution
    return np.round(np.asarray(x) / resolution) * resolution


class SpeedObserver:
    """
    Speed estimate from quantised position and measured acceleration.

    A two-state observer (position, speed) driven by the accelerometer and
    corrected by the transducer, poles critically damped at
    ``bandwidth_hz``: what a rig with a 5 um transducer and an accelerometer
    really has for speed. Without an accelerometer, pass acceleration 0: it is
    then a second-order filtered differentiator. Scalar or batch.
    """

    def __init__(self, dt: float, bandwidth_hz: float):
        self.dt = dt
        self.set_bandwidth(bandwidth_hz)
        self.x = None
        self.v = 0.0

    def set_bandwidth(self, bandwidth_hz: float) -> None:
        wn = 2.0 * math.pi * bandwidth_hz
        # discrete poles at exp(-wn dt) (double): gains of x+ = x + l1 r, v+ = v + l2 r / dt
        pole = math.exp(-wn * self.dt)
        self.l1 = 1.0 - pole * pole
        self.l2 = (1.0 - pole) ** 2

    def reset(self, x=None) -> None:
        self.x, self.v = x, 0.0 * (x if x is not None else 0.0)

    def update(self, x_meas, accel):
        """Feed one sample: measured position (m), acceleration (m/s^2); returns speed (m/s)."""
        if self.x is None:
            self.reset(x_meas)
            return self.v
        dt = self.dt
        xp = self.x + dt * self.v + 0.5 * dt * dt * accel
        vp = self.v + dt * accel
        r = x_meas - xp
        self.x = xp + self.l1 * r
        self.v = vp + self.l2 * r / dt
        return self.v


class Sensors:
    """The rig's measurement chain for carriage and drive: positions, speeds, acceleration."""

    def __init__(self, params: SensorParams, dt: float, seed: int | None = 0):
        self.params = params
        self.dt = dt
        self.rng = np.random.default_rng(seed)
        # one machine's standard normal draws, taken from the generator a block at a time (the
        # same numbers, in the same order, as one draw per call: 2 us less per draw)
        self._normals: list[float] = []
        self._next = 0
        self.carriage = SpeedObserver(dt, params.velocity_bandwidth)
        self.drive = SpeedObserver(dt, params.velocity_bandwidth)

    def set_params(self, params: SensorParams) -> None:
        self.params = params
        self.carriage.set_bandwidth(params.velocity_bandwidth)
        self.drive.set_bandwidth(params.velocity_bandwidth)

    def reset(self) -> None:
        self.carriage.reset()
        self.drive.reset()

    def _noise(self, std, like):
        if std <= 0:
            return 0.0 * like
        if isinstance(like, np.ndarray):
            return self.rng.normal(0.0, std, like.shape)
        if self._next == len(self._normals):
            self._normals, self._next = self.rng.standard_normal(NORMAL_BLOCK).tolist(), 0
        self._next += 1
        return 0.0 + std * self._normals[self._next - 1]

    def read(self, x, accel, xd):
        """Measured carriage position, speed and acceleration, drive position and speed."""
        p = self.params
        xm = quantise(x + self._noise(p.position_noise, x), p.position_resolution)
        am = accel + self._noise(p.acceleration_noise, accel)
        xdm = quantise(xd + self._noise(p.position_noise, xd), p.drive_resolution)
        if not isinstance(xm, np.ndarray):
            xm, xdm, am = float(xm), float(xdm), float(am)
        return xm, self.carriage.update(xm, am), am, xdm, self.drive.update(xdm, 0.0)
