"""
The ``nidaqmx`` backend: a National Instruments DAQ device, as on the paper's rig.

Channels and scaling come from the ``daq.*`` parameters: an analog output to
the actuator amplifier (``volts_per_newton``, clipped at ``max_volts``), an
optional analog output to the drive's speed controller, an analog input for
the linear position transducer (``meters_per_volt``), an IEPE analog input for
the piezoelectric accelerometer (``accel_sensitivity`` V per m/s^2, excitation
``iepe_current``), and an optional counter for a linear encoder instead of the
transducer. Sampling is hardware-timed single-point at ``rate_hz``: a thread
waits for each sample clock, reads the inputs, calls ``rig_node`` back and
writes the outputs, so a command is applied at the next sample clock.

Needs the ``nidaqmx`` Python package (``pip install nidaqmx``) and NI's
NI-DAQmx driver; without either, or without the device, :meth:`open` raises
:class:`~.base.BackendError` saying which.
"""

from __future__ import annotations

import threading
from typing import Callable

from ...model.safety import ERROR
from ...model.sensors import SpeedObserver
from ...rig.config import RigConfig
from ...rig.sample import Sample
from ..base import BackendError, HardwareBackend
from .params import DaqParams


class NidaqmxBackend(HardwareBackend):
    """One NI-DAQmx device with the channels of ``daq.*``."""

    PREFIX = 'daq'
    PARAMS = DaqParams

    def __init__(self, cfg: RigConfig, params: DaqParams = DaqParams()):
        super().__init__(cfg, params)
        try:
            import nidaqmx
            from nidaqmx import constants
        except ImportError:
            raise BackendError(
                'the nidaqmx backend needs the nidaqmx package and the NI-DAQmx driver: '
                'pip install nidaqmx, then install NI-DAQmx (python -m nidaqmx installdriver)'
            ) from None
        self.nidaqmx, self.constants = nidaqmx, constants
        self.tasks = []
        self.command = (0.0, 0.0, False)
        self.error = ''
        self.running = False
        self.thread: threading.Thread | None = None
        self.speed = SpeedObserver(cfg.dt, cfg.sensor.velocity_bandwidth)
        self.drive_position = 0.0

    def open(self) -> None:
        d, c = self.params, self.constants
        name = d.device
        try:
            system = self.nidaqmx.system.System.local()
            if name not in [dev.name for dev in system.devices]:
                raise BackendError(
                    f'nidaqmx backend: no NI-DAQmx device {name!r} on this machine '
                    f'(found: {", ".join(dev.name for dev in system.devices) or "none"}); '
                    f'set daq.device'
                )
            rate = self.cfg.rate_hz
            self.ai = self.nidaqmx.Task()
            self.tasks.append(self.ai)
            self.ai.ai_channels.add_ai_voltage_chan(f'{name}/{d.position_channel}')
            acc = self.ai.ai_channels.add_ai_accel_chan(
                f'{name}/{d.accel_channel}',
                sensitivity=d.accel_sensitivity * 1000.0 * 9.80665,
                sensitivity_units=c.AccelSensitivityUnits.MILLIVOLTS_PER_G,
                current_excit_source=c.ExcitationSource.INTERNAL,
                current_excit_val=d.iepe_current,
            )
            acc.ai_coupling = c.Coupling.AC
            if d.drive_position_channel:
                self.ai.ai_channels.add_ai_voltage_chan(f'{name}/{d.drive_position_channel}')
            self.ai.timing.cfg_samp_clk_timing(
                rate, sample_mode=c.AcquisitionType.HW_TIMED_SINGLE_POINT
            )
            self.ao = self.nidaqmx.Task()
            self.tasks.append(self.ao)
            self.ao.ao_channels.add_ao_voltage_chan(
                f'{name}/{d.effort_channel}', min_val=-d.max_volts, max_val=d.max_volts
            )
            if d.drive_channel:
                self.ao.ao_channels.add_ao_voltage_chan(
                    f'{name}/{d.drive_channel}', min_val=-10.0, max_val=10.0
                )
            self.ao.timing.cfg_samp_clk_timing(rate, source=f'/{name}/ai/SampleClock',
                                               sample_mode=c.AcquisitionType.HW_TIMED_SINGLE_POINT)
            self.counter = None
            if d.encoder_counter:
                self.counter = self.nidaqmx.Task()
                self.tasks.append(self.counter)
                self.counter.ci_channels.add_ci_lin_encoder_chan(
                    f'{name}/{d.encoder_counter}', dist_per_pulse=d.encoder_meters_per_count
                )
                self.counter.timing.cfg_samp_clk_timing(
                    rate,
                    source=f'/{name}/ai/SampleClock',
                    sample_mode=c.AcquisitionType.HW_TIMED_SINGLE_POINT,
                )
        except self.nidaqmx.errors.DaqError as e:
            self.close()
            raise BackendError(f'nidaqmx backend: device {name!r}: {e}') from None

    def _volts(self, effort: float, drive_velocity: float) -> list[float]:
        d = self.params
        u = max(-d.max_volts, min(d.max_volts, effort * d.volts_per_newton))
        return [u, drive_velocity * d.volts_per_mps] if d.drive_channel else [u]

    def start(self, on_sample: Callable[[Sample], None]) -> None:
        self.on_sample = on_sample
        for task in self.tasks:
            task.start()
        self.running = True
        self.thread = threading.Thread(target=self._run, name='nidaqmx-rig', daemon=True)
        self.thread.start()

    def _run(self) -> None:
        d, dt, k = self.params, self.cfg.dt, 0
        while self.running:
            try:
                self.ai.wait_for_next_sample_clock()
                values = self.ai.read()
                x = (
                    self.counter.read()
                    if self.counter is not None
                    else values[0] * d.meters_per_volt
                )
                accel = values[1]
                effort, vd, enable = self.command
                if not enable:
                    effort = vd = 0.0
                self.drive_position = (values[2] * d.meters_per_volt if d.drive_position_channel
                                       else self.drive_position + vd * dt)
                self.ao.write(self._volts(effort, vd))
            except self.nidaqmx.errors.DaqError as e:
                self.error = str(e)
                self.running = False
                return
            k += 1
            on_carriage = self.cfg.actuator == 'carriage'
            self.on_sample(
                Sample(
                    t=k * dt,
                    position=x,
                    velocity=float(self.speed.update(x, accel)),
                    acceleration=accel,
                    drive_position=self.drive_position,
                    drive_velocity=vd,
                    carriage_effort=effort if on_carriage else 0.0,
                    drive_effort=0.0 if on_carriage else effort,
                )
            )

    def write(self, effort: float, drive_velocity: float, enable: bool = True) -> None:
        self.command = (float(effort), float(drive_velocity), bool(enable))

    def faults(self) -> dict[str, tuple[int, str]]:
        return (
            {'daq': (ERROR, f'NI-DAQmx error, sampling stopped: {self.error}: zero force')}
            if self.error
            else {}
        )

    def close(self) -> None:
        self.running = False
        if self.thread is not None:
            self.thread.join(timeout=1.0)
        for task in self.tasks:
            try:
                if task is getattr(self, 'ao', None):
                    task.write(self._volts(0.0, 0.0))
                task.stop()
                task.close()
            except self.nidaqmx.errors.DaqError:
                pass
        self.tasks = []
