"""
The paper's optimum active control: the least added damping that ends the autovibrations.

With the drive a velocity source at speed v below v_c, an actuator on the
carriage applies ``u = c_a (v_drive - x')``: damping on the speed relative to
the drive, so it adds to the belt damping c1 in eq. (1) and lifts
alpha = (c1 + c_a - c2) / (2 sqrt(k m)). The gain c_a (N s/m) is the least one
for which A_c(alpha) exceeds the operating A = dF / (v sqrt(k m)) by the
margin (:func:`stickslip_ros.theory.equations.least_added_damping`), recomputed as
the measured drive speed changes. The carriage speed x' comes from the
controller's own observer on the transducer, fused with the accelerometer
when ``use_accelerometer`` is set.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.friction import FrictionParams, stiction_drop
from ..model.measurement import Measurement
from ..model.ops import backend_for
from ..model.plant import BeltParams
from ..model.sensors import SpeedObserver
from ..params import param
from ..theory import equations as theory


@dataclass(frozen=True)
class ActiveDampingParams:
    """Active-damping settings; the names are the ROS parameters under ``active_damping.``."""

    margin: float = param(
        0.2,
        '',
        'relative margin of A_c(alpha) over the operating A (covers the Stribeck '
        'rise near zero speed that the sudden-drop theory leaves out)',
        0.0,
        10.0,
    )
    gain: float = param(
        0.0, 'N s/m', 'fixed added damping c_a; 0 selects the optimum from the theory', 0.0, 1e6
    )
    max_gain: float = param(
        5000.0, 'N s/m', 'ceiling of the optimum added damping (slow drive speeds)', 0.0, 1e6
    )
    min_velocity: float = param(1e-5, 'm/s', 'drive speed floor for the optimum gain', 1e-9, 10.0)
    use_accelerometer: bool = param(
        True, '', 'fuse the accelerometer into the carriage speed estimate'
    )
    observer_bandwidth: float = param(
        50.0, 'Hz', 'bandwidth of the carriage speed observer', 0.1, 1e4
    )
    auto: bool = param(
        False,
        '',
        'controller_node: switch to active_damping when its stick-slip monitor sees '
        'stick-slip while drive_velocity drives the rig and the actuator is on the carriage '
        '(belt_compensation true); back to the mode before when the drive stops',
    )


def optimum_gain(
    params: ActiveDampingParams,
    friction: FrictionParams,
    belt: BeltParams,
    mass: float,
    drive_speed: float,
) -> float:
    """Least added damping (N s/m) at drive speed ``drive_speed`` (m/s), capped at ``max_gain``."""
    v = max(abs(drive_speed), params.min_velocity)
    c = theory.least_added_damping(stiction_drop(friction), v, belt.stiffness, mass, belt.damping,
                                   -friction.viscous, params.margin, exact=True)
    return min(c, params.max_gain)


class ActiveDamping:
    """
    Carriage force from the carriage speed that adds the optimum damping.

    ``step()`` returns N.
    """

    def __init__(
        self,
        params: ActiveDampingParams,
        friction: FrictionParams,
        belt: BeltParams,
        mass: float,
        dt: float,
        effort_limit: float,
    ):
        self.dt = dt
        self.observer = SpeedObserver(dt, params.observer_bandwidth)
        self.configure(params, friction, belt, mass, effort_limit)
        self.reset()

    def configure(
        self,
        params: ActiveDampingParams,
        friction: FrictionParams,
        belt: BeltParams,
        mass: float,
        effort_limit: float,
    ) -> None:
        self.p, self.friction, self.belt, self.mass, self.limit = (
            params,
            friction,
            belt,
            mass,
            effort_limit,
        )
        self.observer.set_bandwidth(params.observer_bandwidth)
        self.gain_speed = None   # drive speed the gain was computed for, m/s

    def reset(self) -> None:
        self.observer.reset()
        self.gain = 0.0

    def _update_gain(self, drive_speed: float) -> None:
        if self.p.gain > 0:
            self.gain = self.p.gain
            return
        v = float(np.max(np.abs(drive_speed)))
        # the exact A_c needs a root solve: redo it only when the speed moved by 2 %
        if self.gain_speed is None or abs(v - self.gain_speed) > 0.02 * max(
            self.gain_speed, self.p.min_velocity
        ):
            self.gain = optimum_gain(self.p, self.friction, self.belt, self.mass, v)
            self.gain_speed = v

    def step(self, meas: Measurement):
        self._update_gain(meas.drive_velocity)
        accel = meas.acceleration if self.p.use_accelerometer else 0.0 * meas.acceleration
        v = self.observer.update(meas.position, accel)
        u = self.gain * (meas.drive_velocity - v)
        return backend_for(u).clip(u, -self.limit, self.limit)
