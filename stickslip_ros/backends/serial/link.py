"""The ``serial`` backend: an I/O board that samples the rig and drives the actuator, over a serial port.

The board sends a SAMPLE frame every period (:mod:`.protocol`): transducer
counts of carriage and drive, the accelerometer, the force it applied; the
host turns counts into metres (count size from the board's HELLO), estimates
the speeds with the same observer as the simulated rig, and answers with a
COMMAND frame. A reader thread does the I/O and calls ``rig_node`` back per
sample.

Link faults, each an ERROR in :meth:`SerialBackend.faults` (``rig_node``
then commands zero force): the port vanishes (reopened every
``serial.reconnect_period`` until the board is back), no valid sample for
``serial.timeout`` (a stalled board), more than ``serial.max_bad_frames``
corrupt frames in a second, a protocol version other than
:data:`.protocol.VERSION`. The board's own watchdog zeroes the force when the
host falls silent.
"""
from __future__ import annotations

import threading
import time
from typing import Callable

from ...model.safety import ERROR, WARN
from ...model.sensors import SpeedObserver
from ...rig.config import RigConfig
from ...rig.sample import Sample
from ..base import BackendError, HardwareBackend
from . import protocol as proto
from .params import SerialParams

HEARTBEAT_PERIOD = 0.02   # s: the host's sign of life while it has no command to send


class SerialBackend(HardwareBackend):
    """An I/O board on ``serial.port`` speaking protocol version 1."""

    PREFIX = 'serial'
    PARAMS = SerialParams

    def __init__(self, cfg: RigConfig, params: SerialParams = SerialParams()):
        super().__init__(cfg, params)
        try:
            import serial  # pyserial
        except ImportError:
            raise BackendError('the serial backend needs pyserial: pip install pyserial') from None
        self.serial = serial
        self.port = None
        self.lock = threading.Lock()      # one writer at a time on the port
        self.thread: threading.Thread | None = None
        self.running = False
        self.parser = proto.Parser()
        self.seq = 0
        self.count = cfg.sensor.position_resolution   # m per count until the board's HELLO says
        self.version_error = ''
        self.lost_since: float | None = None          # monotonic time the port went away
        self.lost_reason = ''
        self.last_sample = time.monotonic()
        self.last_write = 0.0
        self.bad_times: list[float] = []
        self.board_status = 0
        self.samples = 0
        self._observers()

    def _observers(self) -> None:
        dt, bw = self.cfg.dt, self.cfg.sensor.velocity_bandwidth
        self.carriage_speed, self.drive_speed = SpeedObserver(dt, bw), SpeedObserver(dt, bw)

    # --- the port -----------------------------------------------------------------------
    def open(self) -> None:
        try:
            self._connect()
        except (OSError, self.serial.SerialException) as e:
            raise BackendError(f'serial backend: cannot open {self.params.port}: {e} (is the board '
                               f'connected? set serial.port)') from None

    def _connect(self) -> None:
        s = self.params
        self.port = self.serial.Serial(s.port, s.baud, timeout=0.005, write_timeout=0.01)
        self.parser = proto.Parser()
        self._observers()
        self.lost_since = None
        self.last_sample = time.monotonic()

    def _lose(self, why: str) -> None:
        if self.port is not None:
            try:
                self.port.close()
            except (OSError, self.serial.SerialException):
                pass
        self.port = None
        self.lost_reason = why
        if self.lost_since is None:
            self.lost_since = time.monotonic()

    # --- the reader thread --------------------------------------------------------------
    def start(self, on_sample: Callable[[Sample], None]) -> None:
        self.on_sample = on_sample
        self.running = True
        self.thread = threading.Thread(target=self._run, name='serial-rig', daemon=True)
        self.thread.start()

    def _run(self) -> None:
        next_try = 0.0
        while self.running:
            if self.port is None:
                now = time.monotonic()
                if now >= next_try:
                    next_try = now + self.params.reconnect_period
                    try:
                        self._connect()
                    except (OSError, self.serial.SerialException):
                        pass
                time.sleep(0.005)
                continue
            try:
                data = self.port.read(max(1, self.port.in_waiting))
            except (OSError, self.serial.SerialException, TypeError) as e:
                self._lose(f'read failed: {e}')
                continue
            bad = self.parser.bad
            for msg in self.parser.feed(data):
                self._handle(msg)
            if self.parser.bad > bad:
                self.bad_times += [time.monotonic()] * (self.parser.bad - bad)
            if time.monotonic() - self.last_write > HEARTBEAT_PERIOD:
                self._send(proto.Frame(proto.HEARTBEAT, self.seq, ()))

    def _handle(self, msg) -> None:
        if isinstance(msg, proto.Hello):
            self.version_error = '' if msg.version == proto.VERSION else (
                f'board speaks protocol version {msg.version}, rig_node {proto.VERSION}')
            if msg.count_nm > 0:
                self.count = msg.count_nm * 1e-9
        elif isinstance(msg, proto.Sample) and not self.version_error:
            self.last_sample = time.monotonic()
            self.board_status = msg.status
            self.samples += 1
            x, xd = msg.carriage_counts * self.count, msg.drive_counts * self.count
            on_carriage = self.cfg.actuator == 'carriage'
            self.on_sample(Sample(t=msg.time_us * 1e-6, position=x,
                                  velocity=float(self.carriage_speed.update(x, msg.acceleration)),
                                  acceleration=msg.acceleration, drive_position=xd,
                                  drive_velocity=msg.drive_velocity if self.cfg.drive.mode == 'velocity'
                                  else float(self.drive_speed.update(xd, 0.0)),
                                  carriage_effort=msg.applied if on_carriage else 0.0,
                                  drive_effort=0.0 if on_carriage else msg.applied))

    # --- commands -----------------------------------------------------------------------
    def write(self, effort: float, drive_velocity: float, enable: bool = True) -> None:
        self._send(proto.Frame(proto.COMMAND, self.seq, (float(effort), float(drive_velocity), int(enable))))

    def _send(self, frame: proto.Frame) -> None:
        with self.lock:
            port = self.port
            if port is None:
                return
            try:
                port.write(frame.encode())
                self.seq = (self.seq + 1) & 0xFFFF
                self.last_write = time.monotonic()
            except (OSError, self.serial.SerialException) as e:
                self._lose(f'write failed: {e}')

    def faults(self) -> dict[str, tuple[int, str]]:
        s, now = self.params, time.monotonic()
        out = {}
        if self.port is None:
            out['link'] = (ERROR, f'link lost: serial port {s.port} ({self.lost_reason}): zero force, '
                                  f'reopening every {s.reconnect_period:g} s')
        elif now - self.last_sample > s.timeout:
            out['stalled'] = (ERROR, f'board stalled: no valid sample for {now - self.last_sample:.3f} s '
                                     f'(> serial.timeout {s.timeout:g} s): zero force')
        self.bad_times = [t for t in self.bad_times if now - t < 1.0]
        if len(self.bad_times) > s.max_bad_frames:
            out['corrupt'] = (ERROR, f'{len(self.bad_times)} corrupt frames in the last second '
                                     f'(> serial.max_bad_frames {s.max_bad_frames}): zero force')
        elif self.bad_times:
            out['corrupt'] = (WARN, f'{len(self.bad_times)} corrupt frames in the last second (dropped)')
        if self.version_error:
            out['version'] = (ERROR, self.version_error + ': zero force')
        if self.board_status & proto.FAULT:
            out['board'] = (ERROR, 'the board reports a fault: zero force')
        elif self.board_status & proto.WATCHDOG:
            out['board'] = (WARN, 'the board\'s command watchdog tripped: it holds zero force')
        return out

    def close(self) -> None:
        self.write(0.0, 0.0, enable=False)
        self.running = False
        if self.thread is not None:
            self.thread.join(timeout=1.0)
        with self.lock:
            self._lose('closed')
