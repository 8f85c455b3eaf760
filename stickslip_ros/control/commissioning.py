"""
The ``two_mass`` settings derived from an identified drive, by stated rules: commissioning.

An identification through the motor (:mod:`stickslip_ros.identification.motor_suite`) gives the
two-mass model and the friction levels; :func:`two_mass_settings` turns them, with the rig's
counts, its accelerometer noise, the motor limit and the sample period, into the ``two_mass.*``
parameters, so that the identified file alone configures the controller. Each rule says why it
is so. :func:`two_mass_concerns` says where a rule cannot serve a machine, for the controller to
say at start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# the tension loop: a tenth of the sample rate's angular Nyquist band, 60 Hz at 1 kHz (the
# closed-loop study's setting on the paper's rig); its delay of a sample and a half then costs
# 32 degrees at its crossover
INNER_SHARE = 0.06       # inner bandwidth over the sample rate
INNER_MAX = 60.0         # Hz
# the carriage loop of a move: a sixth of the tension loop at most, so the tension it commands is
# there within its own period
OUTER_SHARE = 1.0 / 6.0
OUTER_MAX = 10.0         # Hz
DRIVE_OBSERVER_SHARE = 2.5   # the drive speed observer's bandwidth over the tension loop's
# the break-away seen on the accelerometer: this many standard deviations of its noise (0.08
# m/s^2 on the 0.01 m/s^2 accelerometer of the paper's rig), two samples in a row
BREAKAWAY_SIGMAS = 8.0
MOTOR_MARGIN = 1.5       # the motor limit over the largest tension a correction may wind
WIND_RATE = 400.0        # N/s: two_mass.wind_rate, kept at its default (see two_mass_settings)
# the longest a correction winds from its start to the break-away, s: from half of a large
# break-away force at the wind rate, the contact creeps before it breaks
WIND_TIME = 0.015
WIND_START_MIN = 0.5     # the default share of the break-away force a correction starts from


@dataclass(frozen=True)
class Drive:
    """An identified drive as the rules take it (SI)."""

    moved_mass: float          # carriage and drive, kg
    drive_mass: float          # kg
    belt_stiffness: float      # N/m
    coulomb: float             # N
    static: float              # break-away, N
    resolution: float          # carriage transducer count, m
    acceleration_noise: float  # accelerometer noise std, m/s^2
    effort_limit: float        # the motor's force limit, N
    dt: float                  # sample period, s


def two_mass_settings(d: Drive) -> dict:
    """
    Return the ``two_mass.*`` parameters (ROS names) the rules give for the drive ``d``.

    The loops' gains follow from the model in :class:`~.two_mass.TwoMass` (the tension loop's
    md w^2, the carriage loop's m w^2); these are their bandwidths and the endgame's thresholds.
    The endgame's wind rate stays the default 400 N/s: scaled to the break-away force (Fs over
    25 ms), a 3 N contact was wound at 127 N/s, crept instead of breaking away, and 3 of 20 rigs
    of the identification study's population ended a move 2 counts off that ended within one at
    400 N/s, as did a 20 N one wound at 816 N/s. Its start rises instead, so that the wind to
    break-away takes at most ``WIND_TIME``: a 2.6 kg carriage on a 17.6 N contact, wound from
    half of it for 22 ms, ended a 90 um move 3 counts off with the true model as with the
    identified one; from 0.66 of it, within a count (over two draws of the population, 99.4 ->
    99.7 % of the moves, the worst true error 3.2 -> 1.1 counts; at 10 ms, 97 %).
    """
    inner = min(INNER_MAX, INNER_SHARE / d.dt)
    return {
        'two_mass.inner_bandwidth': inner,
        'two_mass.drive_observer_bandwidth': DRIVE_OBSERVER_SHARE * inner,
        'two_mass.outer_bandwidth': min(OUTER_MAX, OUTER_SHARE * inner),
        'two_mass.breakaway_acceleration': max(BREAKAWAY_SIGMAS * d.acceleration_noise, 1e-4),
        'two_mass.tolerance': 0.5 * d.resolution,
        'two_mass.wind_start': max(WIND_START_MIN, 1.0 - WIND_RATE * WIND_TIME / d.static),
    }


def two_mass_concerns(moved_mass: float, drive_mass: float, belt_stiffness: float, static: float,
                      wind_max: float, inner_bandwidth: float, effort_limit: float,
                      dt: float) -> list[str]:
    """
    Say where ``two_mass`` cannot serve a machine with these settings (one sentence each).

    Masses kg, stiffness N/m, the break-away force N, the tension loop's bandwidth Hz, the motor
    limit N, the sample period s.
    """
    out = []
    if drive_mass >= moved_mass:
        out.append(f'two_mass.drive_mass {drive_mass:g} kg is not below mass {moved_mass:g} kg '
                   '(the carriage is mass less the drive)')
    if effort_limit < MOTOR_MARGIN * wind_max * static:
        out.append(f'the motor limit {effort_limit:g} N is below {MOTOR_MARGIN:g} times the '
                   f'largest tension a correction winds ({wind_max:g} x break-away '
                   f'{static:g} N): corrections may not break the carriage away')
    drive_ring = math.sqrt(belt_stiffness / drive_mass) / (2 * math.pi)
    if inner_bandwidth > 0.2 / dt:
        out.append(f'two_mass.inner_bandwidth {inner_bandwidth:g} Hz is above a fifth of the '
                   f'sample rate {1 / dt:g} Hz: the tension loop rings')
    if drive_ring > 0.45 / dt:
        out.append(f'the drive rings on the belt at {drive_ring:.0f} Hz, near the Nyquist '
                   f'frequency {0.5 / dt:g} Hz: the tension loop cannot see it')
    return out
