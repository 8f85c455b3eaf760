"""
Parameters of the ``nidaqmx`` backend.

``rig_node`` declares them under ``daq.`` when the backend is selected.
"""

from __future__ import annotations

from dataclasses import dataclass

from ...model.sensors import COUNT
from ...params import param


@dataclass(frozen=True)
class DaqParams:
    """
    The ``nidaqmx`` backend's parameters (``daq.*``).

    Channels and scaling of an NI DAQ device.
    """

    device: str = param('Dev1', '', 'NI-DAQmx device name', read_only=True)
    effort_channel: str = param(
        'ao0', '', 'analog output to the actuator amplifier', read_only=True
    )
    volts_per_newton: float = param(
        0.2, 'V/N', 'amplifier input per newton of actuator force', 1e-6, 1e3
    )
    max_volts: float = param(10.0, 'V', 'limit of the actuator analog output', 0.01, 10.0)
    drive_channel: str = param(
        '', '', 'analog output to the drive speed controller; empty: none', read_only=True
    )
    volts_per_mps: float = param(
        50.0, 'V/(m/s)', 'drive speed controller input per m/s', 1e-6, 1e6
    )
    position_channel: str = param(
        'ai0', '', 'analog input of the linear position transducer', read_only=True
    )
    meters_per_volt: float = param(0.01, 'm/V', 'transducer scale', 1e-9, 1e3)
    drive_position_channel: str = param(
        '',
        '',
        'analog input of the drive position; empty: integrate the ' 'commanded drive speed',
        read_only=True,
    )
    accel_channel: str = param('ai1', '', 'IEPE analog input of the accelerometer', read_only=True)
    accel_sensitivity: float = param(
        0.0102, 'V/(m/s^2)', 'accelerometer sensitivity (100 mV/g)', 1e-9, 1e3
    )
    iepe_current: float = param(0.004, 'A', 'IEPE excitation current', 0.0, 0.02, read_only=True)
    encoder_counter: str = param(
        '',
        '',
        'counter input of an optional linear encoder (replaces the ' 'transducer); empty: none',
        read_only=True,
    )
    encoder_meters_per_count: float = param(COUNT, 'm', 'encoder count size', 1e-12, 1.0)
