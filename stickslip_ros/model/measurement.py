"""
What a controller sees at one sample: the rig's readings, in SI units.

Fields are floats for one machine or numpy arrays (one element per machine)
for a batch; the controllers in :mod:`stickslip_ros.core` accept both.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Measurement:
    """One sample of the rig's sensors, as published on ``joint_states`` and ``acceleration``."""

    position: object = 0.0          # carriage position, m (5 um transducer)
    velocity: object = 0.0          # carriage speed estimate, m/s
    acceleration: object = 0.0      # carriage accelerometer, m/s^2
    drive_velocity: object = 0.0    # drive (belt end) speed, m/s
    drive_position: object = 0.0    # drive (belt end) position, m
    complete: bool = True  # False: a reading was missing or non-finite and stands replaced
