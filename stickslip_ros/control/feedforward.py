"""
Model-based feed-forward: the force the trajectory needs, from the friction model and the mass.

The paper's way round an acceleration that is rarely measurable: evaluate the
models at the *desired* motion. Friction at the desired speed with a smooth
sign through zero (tanh), so the feed-forward has no jump when a move starts
or ends; inertia as mass times the desired acceleration; and, with the
actuator on the carriage, the belt's pull computed from the measured carriage
and drive positions (the compliance of eq. 1 is a known force, not a
disturbance).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..model import friction as fr
from ..model.friction import FrictionParams
from ..model.measurement import Measurement
from ..model.plant import BeltParams
from ..params import param
from .trajectory import Desired


@dataclass(frozen=True)
class FeedforwardParams:
    """Feed-forward settings; the names are the ROS parameters under ``feedforward.``."""

    smooth_velocity: float = param(
        5e-5,
        'm/s',
        'speed scale of the tanh that replaces sign(v) in the friction ' 'feed-forward',
        1e-9,
        1.0,
    )
    friction_gain: float = param(1.0, '', 'share of the modelled friction fed forward', 0.0, 2.0)
    inertia_gain: float = param(
        1.0, '', 'share of mass times desired acceleration fed forward', 0.0, 2.0
    )


def friction_feedforward(friction: FrictionParams, des: Desired, smooth_velocity: float):
    """
    Friction force (N) the carriage meets at the desired speed and position.

    The compensation.
    """
    return fr.steady_state(friction, des.velocity, des.position, smooth_velocity)


def belt_compensation(belt: BeltParams, meas: Measurement):
    """
    Minus the belt's pull on the carriage (N), from the readings.

    The pull is k (x_drive - x) + c1 (v_drive - v).
    """
    return -(belt.stiffness * (meas.drive_position - meas.position)
             + belt.damping * (meas.drive_velocity - meas.velocity))


def inertia_feedforward(mass: float, des: Desired):
    """Force (N) that accelerates ``mass`` (kg) at the desired acceleration."""
    return mass * des.acceleration
