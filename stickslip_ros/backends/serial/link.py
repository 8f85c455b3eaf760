"""
The ``serial`` backend.

An I/O board that samples the rig and drives the actuator, over a serial port.

The board sends a SAMPLE frame every period (:mod:`.protocol`): transducer
counts of carriage and drive, the accelerometer, the force it applied; the
host turns counts into metres (count size from the board's HELLO), estimates
the speeds with the same observer as the simulated rig, and answers with a
COMMAND frame. A reader thread does the I/O and calls ``rig_node`` back per
sample.

Threads: the reader thread and the executor's callbacks share the port. One
lock covers every use of it that can change it: a write, and losing the link
(closing the port), which happens in one place, :meth:`SerialBackend._lose`;
the reader reads from the port it took under that lock, and a read that
fails because the port went away is a lost link, whatever pyserial raises.
The corrupt-frame times are kept by the reader thread alone.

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
from collections import deque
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
        self.lock = threading.Lock()      # the port: writes, and losing it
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
        self.write_timeouts = 0           # frames the port would not take in time (dropped)
        self.last_timeout = -1e9          # monotonic time of the last one
        # monotonic times of corrupt frames (the reader's alone)
        self.bad_times: deque[float] = deque()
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
            raise BackendError(
                f'serial backend: cannot open {self.params.port}: {e} (is the board '
                f'connected? set serial.port)'
            ) from None

    def _connect(self) -> None:
        s = self.params
        self.port = self.serial.Serial(s.port, s.baud, timeout=0.005, write_timeout=0.01)
        self.parser = proto.Parser()
        self._observers()
        self.lost_since = None
        self.last_sample = time.monotonic()

    def _lose(self, why: str, port=None) -> None:
        """
        Close the port (``port``, only if it is still that one) and note why.

        The link is gone.
        """
        with self.lock:
            if self.port is None or (port is not None and port is not self.port):
                return   # already lost (and perhaps reopened since): nothing to close
            try:
                self.port.close()
            except Exception:   # a port that failed may fail to close too: it is gone either way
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
            port = self.port   # one look per pass: a writer may lose it meanwhile
            if port is None:
                now = time.monotonic()
                if now >= next_try:
                    next_try = now + self.params.reconnect_period
                    try:
                        with self.lock:
                            self._connect()
                    except (OSError, self.serial.SerialException):
                        pass
                time.sleep(0.005)
                continue
            try:
                data = port.read(max(1, port.in_waiting))
            except (
                Exception
            ) as e:  # closed under the read (pyserial: TypeError, AttributeError) or gone
                self._lose(f'read failed: {type(e).__name__}: {e}', port)
                continue
            bad = self.parser.bad
            for msg in self.parser.feed(data):
                self._handle(msg)
            now = time.monotonic()
            if self.parser.bad > bad:
                self.bad_times.extend([now] * (self.parser.bad - bad))
            while self.bad_times and now - self.bad_times[0] >= 1.0:
                self.bad_times.popleft()
            if now - self.last_write > HEARTBEAT_PERIOD:
                self._send(proto.HEARTBEAT, ())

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
            self.on_sample(
                Sample(
                    t=msg.time_us * 1e-6,
                    position=x,
                    velocity=float(self.carriage_speed.update(x, msg.acceleration)),
                    acceleration=msg.acceleration,
                    drive_position=xd,
                    drive_velocity=(
                        msg.drive_velocity
                        if self.cfg.drive.mode == 'velocity'
                        else float(self.drive_speed.update(xd, 0.0))
                    ),
                    carriage_effort=msg.applied if on_carriage else 0.0,
                    drive_effort=0.0 if on_carriage else msg.applied,
                )
            )

    # --- commands -----------------------------------------------------------------------
    def write(self, effort: float, drive_velocity: float, enable: bool = True) -> None:
        self._send(proto.COMMAND, (float(effort), float(drive_velocity), int(enable)))

    def _send(self, kind: int, payload: tuple) -> None:
        """
        One frame to the board, numbered under the lock.

        A port that will not take it in time drops it.
        """
        failed = None
        with self.lock:
            port = self.port
            if port is None:
                return
            try:
                port.write(proto.Frame(kind, self.seq, payload).encode())
                self.seq = (self.seq + 1) & 0xFFFF
                self.last_write = time.monotonic()
            except self.serial.SerialTimeoutException:
                self.write_timeouts += 1   # a busy port, not a lost one: the next command follows
                self.last_timeout = time.monotonic()
            except Exception as e:
                failed = f'write failed: {type(e).__name__}: {e}'
        if failed:
            self._lose(failed, port)

    def faults(self) -> dict[str, tuple[int, str]]:
        s, now = self.params, time.monotonic()
        out = {}
        if self.port is None:
            out['link'] = (
                ERROR,
                f'link lost: serial port {s.port} ({self.lost_reason}): zero force, '
                f'reopening every {s.reconnect_period:g} s',
            )
        elif now - self.last_sample > s.timeout:
            out['stalled'] = (
                ERROR,
                f'board stalled: no valid sample for {now - self.last_sample:.3f} s '
                f'(> serial.timeout {s.timeout:g} s): zero force',
            )
        # a snapshot: the reader appends
        bad = sum(1 for t in tuple(self.bad_times) if now - t < 1.0)
        if bad > s.max_bad_frames:
            out['corrupt'] = (ERROR, f'{bad} corrupt frames in the last second '
                                     f'(> serial.max_bad_frames {s.max_bad_frames}): zero force')
        elif bad:
            out['corrupt'] = (WARN, f'{bad} corrupt frames in the last second (dropped)')
        if now - self.last_timeout < 1.0:
            out['write_timeout'] = (
                WARN,
                f'{self.write_timeouts} frames dropped so far: the port did not take '
                f'them within 10 ms (a busy machine)',
            )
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
        self._lose('closed')
