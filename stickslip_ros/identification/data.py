"""
What identification takes in.

The sampled run, the knowns, and the error for missing experiments.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.sensors import COUNT
from ..rig.sample import Sample

COLUMNS = (
    't',
    'position',
    'velocity',
    'drive_position',
    'drive_velocity',
    'effort',
    'acceleration',
    'desired_acceleration',
    'drive_effort',
    'desired_velocity',
)


@dataclass
class ExperimentData:
    """
    Samples of an experiment run as the topics carry them (SI), one row per ``joint_states``.

    ``desired_acceleration`` and ``desired_velocity`` are NaN where no trajectory was published;
    ``drive_effort`` (the motor force of a rig whose actuator is on the drive) is 0 where it was
    not recorded.
    """

    t: np.ndarray                  # s
    position: np.ndarray           # carriage, m
    velocity: np.ndarray           # carriage, m/s
    drive_position: np.ndarray     # m
    drive_velocity: np.ndarray     # m/s
    effort: np.ndarray             # actuator force at the carriage, N
    acceleration: np.ndarray       # accelerometer, m/s^2
    desired_acceleration: np.ndarray
    drive_effort: np.ndarray | None = None      # actuator force at the drive (the motor), N
    desired_velocity: np.ndarray | None = None  # of the carriage, m/s

    def __post_init__(self):
        n = np.size(self.t)
        if self.drive_effort is None:
            self.drive_effort = np.zeros(n)
        if self.desired_velocity is None:
            self.desired_velocity = np.full(n, np.nan)
        for name in COLUMNS:
            setattr(self, name, np.asarray(getattr(self, name), float))

    def __len__(self) -> int:
        return self.t.size


@dataclass(frozen=True)
class Knowns:
    """
    What identification takes as given: the belt (from its data sheet) and the transducers.

    The carriage-actuator experiments take the belt as known; the experiments through the motor
    identify it and use the encoders' counts and noise instead.
    """

    belt_stiffness: float = 2.0e4          # k, N/m
    belt_damping: float = 60.0             # c1, N s/m
    resolution: float = COUNT              # transducer count, m
    stribeck_exponent: float = 2.0         # delta, fixed; 0 fits it
    settle: float = 0.25                   # s dropped at the start of each steady speed
    max_jitter: float = 0.25  # speed std over mean above which a speed step is not steady sliding
    breakaway_distance: float = 1.5e-5     # a slip this far (m) ...
    # a slip of breakaway_distance within this time (s) ends a break-away ramp (as the suite's)
    breakaway_window: float = 0.02
    # through the motor (:mod:`.motor_suite`): the drive encoder's count and the noise of both
    # position readings before quantisation, m (the rig's sensor.drive_resolution and
    # sensor.position_noise)
    drive_resolution: float = COUNT
    position_noise: float = 1e-6
    # carriage set: fit vs on the plant to the held break-aways (stribeck_fit; seconds of CPU);
    # False keeps the staircase's value or bound
    fit_transients: bool = True

    def belt_force(self, position, velocity, drive_position, drive_velocity):
        """Pull of the belt on the carriage, N: k (xd - x) + c1 (vd - v) (m, m/s; or arrays)."""
        return (self.belt_stiffness * (drive_position - position)
                + self.belt_damping * (drive_velocity - velocity))


class TooLittleExcitation(ValueError):
    """The data lack an experiment; ``experiment`` names it."""

    def __init__(self, experiment: str, detail: str):
        super().__init__(f'too little excitation for {experiment}: {detail}')
        self.experiment, self.detail = experiment, detail

    def __reduce__(self):
        return type(self), (self.experiment, self.detail)


class ExperimentRecorder:
    """Collects :class:`ExperimentData` one rig sample at a time."""

    def __init__(self):
        self.rows: list[tuple] = []

    def __len__(self) -> int:
        return len(self.rows)

    def add(self, s: Sample, desired_acceleration: float,
            desired_velocity: float = np.nan) -> None:
        """
        One sample as ``joint_states`` and ``acceleration`` carry it.

        With the desired acceleration in m/s^2 and the desired speed in m/s.
        """
        self.rows.append(
            (
                s.t,
                s.position,
                s.velocity,
                s.drive_position,
                s.drive_velocity,
                s.carriage_effort,
                s.acceleration,
                desired_acceleration,
                s.drive_effort,
                desired_velocity,
            )
        )

    def data(self) -> ExperimentData:
        if not self.rows:
            return ExperimentData(*(np.zeros(0) for _ in COLUMNS))
        return ExperimentData(*np.array(self.rows).T)
