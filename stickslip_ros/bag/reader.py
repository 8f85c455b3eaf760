"""
Reading bags into numpy: per-topic time series, fast CDR decoding, recovery of unfinished bags.

:func:`read_bag` takes one or more rosbag2 folders (mcap or sqlite3, from
``bag_recorder`` or ``ros2 bag record``; a split recording's folder stands for its parts) and
returns :class:`BagData`:
``JointState`` topics as one :class:`JointSeries` per joint, ``Float64``
topics as :class:`ScalarSeries`, times in s. The two message types of this
package's hot topics are decoded straight from their CDR bytes (little-endian
XCDR1, as rclpy writes them), several times faster than a generic
deserialiser; other types are counted and skipped.

A bag whose recorder was killed has no ``metadata.yaml`` and an mcap file
without its summary: it is read record by record up to the last complete
chunk, and :attr:`BagData.note` says how much was recovered. Anything that is
not a readable bag raises :class:`~stickslip_ros.bag.writer.BagError` with the
reason, never a traceback from inside the storage layer.
"""

from __future__ import annotations

import shutil
import sqlite3
import struct
import tempfile
import zlib
from array import array
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Iterator

import numpy as np
import yaml
from rosbags.rosbag2 import Reader, ReaderError

from .writer import BagError

JOINT_STATE = 'sensor_msgs/msg/JointState'
FLOAT64 = 'std_msgs/msg/Float64'
IMU = 'sensor_msgs/msg/Imu'
MCAP_MAGIC = b'\x89MCAP0\r\n'


@dataclass
class JointSeries:
    """One joint of a JointState topic: receive time t and header stamp in s, SI values."""

    t: np.ndarray
    stamp: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


@dataclass
class StampedSeries:
    """
    A stamped scalar (``imu``'s linear_acceleration.x).

    Receive time t and header stamp in s, values.
    """

    t: np.ndarray
    stamp: np.ndarray
    value: np.ndarray

    def at_stamps(self, stamps) -> np.ndarray:
        """
        Return the value stamped with each of ``stamps`` (s, within 0.1 us).

        NaN where none is.
        """
        stamps = np.asarray(stamps, float)
        if not self.stamp.size:
            return np.full(stamps.size, np.nan)
        order = np.argsort(self.stamp, kind='stable')
        sorted_stamps, values = self.stamp[order], self.value[order]
        k = np.clip(np.searchsorted(sorted_stamps, stamps), 0, sorted_stamps.size - 1)
        near = np.clip(k - 1, 0, None)   # the neighbour below may be the closer one
        k = np.where(
            np.abs(sorted_stamps[near] - stamps) < np.abs(sorted_stamps[k] - stamps), near, k
        )
        hit = np.abs(sorted_stamps[k] - stamps) < 1e-7
        return np.where(hit, values[k], np.nan)


@dataclass
class ScalarSeries:
    """A Float64 topic: receive time t in s and the values."""

    t: np.ndarray
    value: np.ndarray

    def at(self, times) -> np.ndarray:
        """
        Return the value held at each of ``times`` (s).

        The last one received before (nan before the first).
        """
        i = np.searchsorted(self.t, np.asarray(times), side='right') - 1
        out = np.where(i >= 0, self.value[np.maximum(i, 0)], np.nan)
        return out

    def paired(self, times, window: int = 101) -> np.ndarray:
        """
        Values of a once-per-sample topic matched by order to the samples received at ``times``.

        ``times`` in s.

        A publisher that sends one of these with each sample makes the k-th of
        each belong together, up to a shift: a subscriber may have joined one
        topic a few messages before the other, or lost one. The shift is the
        running median (over ``window`` samples) of index minus the index of
        the value received nearest in time, so a busy subscriber that takes
        messages in bursts (receive times out of step by a sample or two) does
        not pair them wrongly, and a lost message moves the shift within half a
        window. NaN where no value pairs.
        """
        from scipy.ndimage import median_filter
        times = np.asarray(times, float)
        n, m = times.size, self.t.size
        if not m or not n:
            return np.full(n, np.nan)
        j = np.clip(np.searchsorted(self.t, times), 1, max(1, m - 1))
        near = np.where(
            np.abs(times - self.t[j - 1]) <= np.abs(self.t[np.minimum(j, m - 1)] - times),
            j - 1,
            np.minimum(j, m - 1),
        )
        k = np.arange(n)
        shift = median_filter(k - near, size=min(window, n), mode='nearest')
        pair = k - shift
        out = np.full(n, np.nan)
        ok = (pair >= 0) & (pair < m)
        out[ok] = self.value[pair[ok]]
        return out


@dataclass
class BagData:
    """The numeric topics of a bag."""

    # topic -> joint -> series
    joints: dict[str, dict[str, JointSeries]] = field(default_factory=dict)
    scalars: dict[str, ScalarSeries] = field(default_factory=dict)            # topic -> series
    stamped: dict[str, StampedSeries] = field(default_factory=dict)  # Imu topic -> acceleration x
    counts: dict[str, int] = field(default_factory=dict)                      # messages per topic
    types: dict[str, str] = field(default_factory=dict)                       # topic -> ROS type
    recovered: bool = False      # read from an unfinished bag (no metadata.yaml)
    note: str = ''               # what recovery found

    def joint(self, name: str, topic: str = '/joint_states') -> JointSeries:
        try:
            return self.joints[topic][name]
        except KeyError:
            raise BagError(f'no joint {name!r} on topic {topic} in the bag '
                           f'(topics: {", ".join(sorted(self.counts)) or "none"})') from None


# --- CDR decoding of the hot types ---------------------------------------------------------
_U32 = struct.Struct('<I')
_I32U32 = struct.Struct('<iI')


def _align(o: int, n: int) -> int:
    return (o + n - 1) // n * n


def decode_float64(data: bytes) -> float:
    """std_msgs/Float64 from CDR: the double right after the 4-byte encapsulation header."""
    return struct.unpack_from('<d', data, 4)[0]


def decode_imu_x(data: bytes) -> tuple[float, float]:
    """sensor_msgs/Imu from CDR: (stamp s, linear_acceleration.x m/s^2)."""
    if data[1] != 1:
        raise ValueError('not little-endian CDR')
    b = 4
    sec, nsec = _I32U32.unpack_from(data, b)
    o = _align(12 + _U32.unpack_from(data, b + 8)[0], 8)   # past the frame_id, to the doubles
    # orientation (4), its covariance (9), angular velocity (3), its covariance (9), then x
    return sec + nsec * 1e-9, struct.unpack_from('<d', data, b + o + 8 * 25)[0]


def decode_joint_state(data: bytes) -> tuple[float, list[str], tuple, tuple, tuple]:
    """sensor_msgs/JointState from CDR: (stamp s, names, positions, velocities, efforts)."""
    if data[1] != 1:
        raise ValueError('not little-endian CDR')
    b = 4                                       # alignment counts from the end of the header
    sec, nsec = _I32U32.unpack_from(data, b)
    o = 8
    o += 4 + _U32.unpack_from(data, b + o)[0]   # frame_id
    o = _align(o, 4)
    n = _U32.unpack_from(data, b + o)[0]
    o += 4
    names = []
    for _ in range(n):
        ln = _U32.unpack_from(data, b + o)[0]
        names.append(data[b + o + 4:b + o + 3 + ln].decode())
        o = _align(o + 4 + ln, 4)
    arrays = []
    for _ in range(3):
        o = _align(o, 4)
        k = _U32.unpack_from(data, b + o)[0]
        o = _align(o + 4, 8) if k else o + 4
        arrays.append(struct.unpack_from(f'<{k}d', data, b + o))
        o += 8 * k
    return sec + nsec * 1e-9, names, arrays[0], arrays[1], arrays[2]


# --- message sources -----------------------------------------------------------------------
def _finished(path: Path) -> Iterator[tuple[str, str, int, bytes]]:
    """(topic, type, receive time ns, CDR) of a bag with metadata.yaml, through rosbags."""
    try:
        with Reader(path) as reader:
            for conn, t, data in reader.messages():
                yield conn.topic, conn.msgtype, t, data
    except (
        ReaderError,
        sqlite3.Error,
        OSError,
        KeyError,
        ValueError,
        struct.error,
        EOFError,
    ) as e:
        raise BagError(f'{path}: corrupt or truncated bag ({type(e).__name__}: {e})') from None


def _mcap_records(buf: bytes, pos: int, end: int, stats: dict) -> Iterator[tuple[int, bytes]]:
    """(opcode, content) of the records in buf[pos:end]; stops at the first incomplete one."""
    while pos + 9 <= end:
        op = buf[pos]
        ln = struct.unpack_from('<Q', buf, pos + 1)[0]
        if pos + 9 + ln > end:
            stats['truncated'] = True
            return
        yield op, buf[pos + 9:pos + 9 + ln]
        pos += 9 + ln


def _string(rec: bytes, o: int) -> tuple[str, int]:
    ln = _U32.unpack_from(rec, o)[0]
    return rec[o + 4:o + 4 + ln].decode(), o + 4 + ln


def _recovered(path: Path, stats: dict) -> Iterator[tuple[str, str, int, bytes]]:
    """Messages of an mcap file without its summary, record by record, complete chunks only."""
    buf = path.read_bytes()
    if not buf.startswith(MCAP_MAGIC):
        raise BagError(f'{path}: not an mcap file')
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}

    def handle(op: int, rec: bytes):
        if op == 0x03:    # schema: id, name
            schemas[struct.unpack_from('<H', rec, 0)[0]] = _string(rec, 2)[0]
        elif op == 0x04:  # channel: id, schema id, topic
            cid, sid = struct.unpack_from('<HH', rec, 0)
            channels[cid] = (_string(rec, 4)[0], schemas.get(sid, ''))
        elif op == 0x05:  # message: channel, sequence, log time, publish time, data
            cid, _, t = struct.unpack_from('<HIQ', rec, 0)
            topic, msgtype = channels[cid]
            return topic, msgtype, t, rec[22:]
        return None

    for op, rec in _mcap_records(buf, len(MCAP_MAGIC), len(buf), stats):
        if op == 0x06:    # chunk: times, size, crc, compression, records
            comp, o = _string(rec, 28)
            if comp:
                raise BagError(f'{path}: compressed ({comp}) chunks cannot be recovered here')
            size = struct.unpack_from('<Q', rec, o)[0]
            crc = _U32.unpack_from(rec, 24)[0]
            if crc and zlib.crc32(rec[o + 8:o + 8 + size]) != crc:
                raise BagError(
                    f'{path}: chunk {stats["chunks"] + 1} fails its CRC: corrupt message data'
                )
            stats['chunks'] += 1
            for iop, irec in _mcap_records(rec, o + 8, o + 8 + size, stats):
                msg = handle(iop, irec)
                if msg is not None:
                    yield msg
        elif op in (0x02, 0x0F):   # data end, or the summary starts
            return
        else:
            msg = handle(op, rec)
            if msg is not None:
                yield msg


def _parts(path: Path) -> list[Path]:
    """Return the bags of a split recording (``part_000``, ...) in order, or the path itself."""
    if path.is_dir() and not (path / 'metadata.yaml').exists():
        parts = sorted(p for p in path.glob('part_*') if p.is_dir())
        if parts:
            return parts
    return [path]


def _sources(path: Path, stats: dict) -> Iterable[tuple[str, str, int, bytes]]:
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    if path.is_dir() and (path / 'metadata.yaml').exists():
        return _finished(path)
    mcaps = (
        sorted(path.glob('*.mcap'))
        if path.is_dir()
        else ([path] if path.suffix == '.mcap' else [])
    )
    dbs = (
        sorted(path.glob('*.db3')) if path.is_dir() else ([path] if path.suffix == '.db3' else [])
    )
    if not mcaps and not dbs:
        raise BagError(f'{path}: not a rosbag2 bag (no metadata.yaml, no .mcap or .db3 file)')
    stats['recovered'] = True
    return (m for f in mcaps + dbs for m in (_recovered(f, stats) if f.suffix == '.mcap' else
                                             _recovered_db3(f, stats)))


def _recovered_db3(path: Path, stats: dict) -> Iterator[tuple[str, str, int, bytes]]:
    """
    Messages of an sqlite3 bag without metadata, up to its last committed flush.

    Read from a copy, so SQLite's rollback of the killed writer's open
    transaction (its ``-journal``) leaves the original as it was found.
    """
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / path.name
        for suffix in ('', '-journal', '-wal'):
            if Path(f'{path}{suffix}').exists():
                shutil.copyfile(f'{path}{suffix}', f'{copy}{suffix}')
        try:
            con = sqlite3.connect(copy)
            try:
                topics = {
                    i: (name, msgtype)
                    for i, name, msgtype in con.execute('SELECT id, name, type FROM topics')
                }
                rows = con.execute('SELECT topic_id, timestamp, data FROM messages ORDER BY id')
                for topic_id, t, data in rows:
                    yield (*topics[topic_id], t, bytes(data))
            finally:
                con.close()
        except sqlite3.Error as e:
            raise BagError(f'{path}: corrupt sqlite3 bag ({e})') from None


def message_total(paths: Iterable[Path]) -> int | None:
    """Messages in the bags by their metadata.yaml (None when a bag has none: unfinished)."""
    total = 0
    for path in paths:
        try:
            info = yaml.safe_load((path / 'metadata.yaml').read_text())[
                'rosbag2_bagfile_information'
            ]
            total += int(info['message_count'])
        except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError):
            return None
    return total


def read_bag(paths: str | Path | Iterable[str | Path], topics: Iterable[str] | None = None,
             progress: Callable[[int, int | None], None] | None = None) -> BagData:
    """
    Read the JointState, Float64 and Imu topics of one or more bags into numpy series.

    ``progress(done, total)`` is called every 50000 messages and at the end
    (total None for an unfinished bag).
    """
    paths = [Path(paths)] if isinstance(paths, (str, Path)) else [Path(p) for p in paths]
    paths = [q for p in paths for q in _parts(p)]
    total = message_total(paths) if progress is not None else None
    seen = 0
    wanted = set(topics) if topics is not None else None
    # compact typed buffers (8 bytes a value), not lists of Python floats
    joints: dict = defaultdict(
        lambda: defaultdict(lambda: (array('q'), array('d'), array('d'), array('d'), array('d')))
    )
    scalars: dict = defaultdict(lambda: (array('q'), array('d')))
    stamped: dict = defaultdict(lambda: (array('q'), array('d'), array('d')))
    counts: dict[str, int] = defaultdict(int)
    types: dict[str, str] = {}
    stats = {'recovered': False, 'truncated': False, 'chunks': 0}
    for path in paths:
        try:
            for topic, msgtype, t, data in _sources(path, stats):
                seen += 1
                if progress is not None and seen % 50000 == 0:
                    progress(seen, total)
                if wanted is not None and topic not in wanted:
                    continue
                counts[topic] += 1
                types[topic] = msgtype
                if msgtype == FLOAT64:
                    col = scalars[topic]
                    col[0].append(t)
                    col[1].append(decode_float64(data))
                elif msgtype == IMU:
                    stamp, x = decode_imu_x(data)
                    col = stamped[topic]
                    col[0].append(t)
                    col[1].append(stamp)
                    col[2].append(x)
                elif msgtype == JOINT_STATE:
                    stamp, names, pos, vel, eff = decode_joint_state(data)
                    per = joints[topic]
                    for i, name in enumerate(names):
                        col = per[name]
                        col[0].append(t)
                        col[1].append(stamp)
                        col[2].append(pos[i] if i < len(pos) else np.nan)
                        col[3].append(vel[i] if i < len(vel) else np.nan)
                        col[4].append(eff[i] if i < len(eff) else np.nan)
        except (struct.error, IndexError, UnicodeDecodeError, ValueError, KeyError) as e:
            raise BagError(f'{path}: corrupt message data ({type(e).__name__}: {e})') from None
    if progress is not None:
        progress(seen, total)
    out = BagData(counts=dict(counts), types=types, recovered=stats['recovered'])
    for topic, (t, v) in scalars.items():
        out.scalars[topic] = ScalarSeries(
            np.frombuffer(t, np.int64) * 1e-9, np.frombuffer(v).copy()
        )
    for topic, (t, st, v) in stamped.items():
        out.stamped[topic] = StampedSeries(
            np.frombuffer(t, np.int64) * 1e-9, np.frombuffer(st).copy(), np.frombuffer(v).copy()
        )
    for topic, per in joints.items():
        out.joints[topic] = {
            name: JointSeries(
                np.frombuffer(c[0], np.int64) * 1e-9, *(np.frombuffer(a).copy() for a in c[1:])
            )
            for name, c in per.items()
        }
    if out.recovered:
        out.note = (
            f'unfinished bag (no metadata.yaml): recovered {sum(counts.values())} messages'
            + (
                f' from {stats["chunks"]} complete chunks'
                if stats['chunks']
                else ' (to the last flush)'
            )
            + ('; the rest of the file was cut off' if stats['truncated'] else '')
        )
    return out
