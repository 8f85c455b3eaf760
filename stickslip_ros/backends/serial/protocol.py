"""
The serial rig link, protocol version 1: framed binary messages between rig_node and an I/O board.

Every frame, little-endian::

    0xA5 0x5A | version u8 | type u8 | seq u16 | length u8 | payload (length bytes) | crc u16

``crc`` is CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over version ..
payload. ``seq`` counts the sender's frames (wrapping at 65536), so the
receiver sees lost frames. A receiver resynchronises on the next start bytes
after a bad frame.

Types (board = the microcontroller that does the I/O, host = ``rig_node``):

========= ===== ========== =====================================================
type      code  direction  payload
========= ===== ========== =====================================================
HELLO     0x01  board      version u8, rate Hz u16, count size nm u32: at start
                           and once a second (the host checks the version)
SAMPLE    0x02  board      board time us u64, carriage counts i32, drive counts
                           i32, acceleration m/s^2 f32, applied force N f32,
                           drive speed m/s f32, status u8: one per sample period
COMMAND   0x03  host       force N f32, drive speed m/s f32, enable u8: the
                           answer to each sample; applied at the board's next one
HEARTBEAT 0x04  host       none: while the host has nothing to command
========= ===== ========== =====================================================

Status bits of SAMPLE: 1 enabled, 2 the board's command watchdog tripped (no
COMMAND or HEARTBEAT for its timeout: it holds zero force), 4 a board fault.
The board applies zero force whenever it is disabled, tripped or faulted.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

VERSION = 1
START = b'\xa5\x5a'
HELLO, SAMPLE, COMMAND, HEARTBEAT = 0x01, 0x02, 0x03, 0x04
ENABLED, WATCHDOG, FAULT = 1, 2, 4
HEAD = struct.Struct('<BBHB')          # version, type, seq, length
CRC = struct.Struct('<H')
PAYLOADS = {
    HELLO: struct.Struct('<BHI'),
    SAMPLE: struct.Struct('<QiifffB'),
    COMMAND: struct.Struct('<ffB'),
    HEARTBEAT: struct.Struct('<'),
}
MAX_FRAME = 2 + HEAD.size + 255 + CRC.size


def crc16(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE of ``data``."""
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


@dataclass(frozen=True)
class Frame:
    type: int
    seq: int
    values: tuple

    def encode(self) -> bytes:
        payload = PAYLOADS[self.type].pack(*self.values)
        body = HEAD.pack(VERSION, self.type, self.seq & 0xFFFF, len(payload)) + payload
        return START + body + CRC.pack(crc16(body))


@dataclass(frozen=True)
class Hello:
    version: int
    rate_hz: int
    count_nm: int


@dataclass(frozen=True)
class Sample:
    time_us: int
    carriage_counts: int
    drive_counts: int
    acceleration: float    # m/s^2
    applied: float         # N
    drive_velocity: float  # m/s
    status: int


@dataclass(frozen=True)
class Command:
    effort: float          # N
    drive_velocity: float  # m/s
    enable: bool


MESSAGES = {HELLO: Hello, SAMPLE: Sample, COMMAND: Command}


class Parser:
    """Bytes in, decoded messages out; counts bad frames and sequence gaps."""

    def __init__(self):
        self.buffer = bytearray()
        self.bad = 0          # frames with a wrong CRC, version, type or length
        self.lost = 0         # frames missing by their sequence numbers
        self.last_seq: dict[int, int] = {}

    def feed(self, data: bytes) -> list:
        """
        Return the complete messages in ``data`` and what was buffered before.

        A HEARTBEAT decodes as None.
        """
        self.buffer += data
        out = []
        while True:
            start = self.buffer.find(START)
            if start < 0:
                del self.buffer[:-1]   # keep a possible first start byte
                return out
            del self.buffer[:start]
            if len(self.buffer) < 2 + HEAD.size:
                return out
            version, kind, seq, length = HEAD.unpack_from(self.buffer, 2)
            end = 2 + HEAD.size + length + CRC.size
            if len(self.buffer) < end:
                return out
            body = bytes(self.buffer[2:end - CRC.size])
            (crc,) = CRC.unpack_from(self.buffer, end - CRC.size)
            spec = PAYLOADS.get(kind)
            if crc != crc16(body) or version != VERSION or spec is None or spec.size != length:
                self.bad += 1
                del self.buffer[:2]    # resynchronise on the next start bytes
                continue
            del self.buffer[:end]
            previous = self.last_seq.get(kind)
            if previous is not None:
                self.lost += (seq - previous - 1) & 0xFFFF
            self.last_seq[kind] = seq
            values = spec.unpack(body[HEAD.size:])
            if kind == COMMAND:
                out.append(Command(values[0], values[1], bool(values[2])))
            else:
                out.append(MESSAGES[kind](*values) if kind in MESSAGES else None)
