"""
A rosbag2 being written: raw CDR messages by topic, with the Jazzy definitions and type hashes.

The bag is rosbag2 version 9 (what Jazzy's ``ros2 bag`` writes), mcap or
sqlite3. Messages go in as the bytes they arrived as, so nothing is decoded
and re-encoded on the way. A bag is never overwritten. ``flush()`` puts what
was written so far on disk (an mcap chunk, an sqlite3 commit), so a killed
recorder leaves a file that :func:`stickslip_ros.bag.reader.read_bag` reads up
to that point. A write that fails (disk full, quota, file size limit) is a
:class:`BagError`; :meth:`BagWriter.abandon` then closes the bag as it stood at
its last flush.
"""

from __future__ import annotations

import os
import sqlite3
import struct
import zlib
from collections import Counter
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.typesys import Stores, get_typestore

CHUNK_CRC_OFFSET = 9 + 24   # opcode and length, then start time, end time, uncompressed size
# an mcap's end without a summary: data end (no CRC), footer (no summary), the closing magic
MCAP_TAIL = (b'\x0f' + struct.pack('<QI', 4, 0) + b'\x02' + struct.pack('<QQQI', 20, 0, 0, 0)
             + b'\x89MCAP0\r\n')
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


class BagError(RuntimeError):
    """A bag that cannot be written or read; the message says which and why."""


# what a storage raises when it cannot write: the file system's errors (ENOSPC, EDQUOT, EFBIG)
# through mcap's file or sqlite3's pager, and rosbags' own
WRITE_ERRORS = (OSError, sqlite3.Error, WriterError)


def _checksum_chunks(storage) -> None:
    """
    Make an mcap storage write each chunk's CRC-32 of its records (rosbags writes 0, "none").

    Readers (rosbags, and the recovery of an unfinished bag here) check it,
    so a flipped byte in message data is reported, not returned as data.
    """
    close_chunk = storage.close_chunk

    def with_crc() -> None:
        crc = zlib.crc32(storage.chunk.bio.getvalue())
        start = storage.bio.tell()
        close_chunk()
        end = storage.bio.tell()
        storage.bio.seek(start + CHUNK_CRC_OFFSET)
        storage.bio.write(struct.pack('<I', crc))
        storage.bio.seek(end)
    storage.close_chunk = with_crc


class BagWriter:
    """
    One bag folder being written.

    ``write()`` raw CDR bytes, ``close()`` writes metadata.yaml.
    """

    def __init__(self, path: str | Path, storage: str = 'mcap'):
        self.path = Path(path)
        if storage not in STORAGES:
            raise BagError(f'storage {storage!r} is not one of: {", ".join(STORAGES)}')
        if self.path.exists():
            raise BagError(f'{self.path} exists already: a bag is never overwritten')
        self.writer = Writer(self.path, version=9, storage_plugin=STORAGES[storage])
        try:
            self.writer.open()
        except (WriterError, OSError) as e:
            raise BagError(f'cannot create bag {self.path}: {e}') from None
        if storage == 'mcap':
            _checksum_chunks(self.writer.storage)
        self.connections: dict[str, object] = {}
        self.counts: Counter[str] = Counter()
        # on disk at the last flush: the counts by topic and (for rosbags) by connection, and
        # the receive times' span
        self.flushed: Counter[str] = Counter()
        self.flushed_ids: Counter[int] = Counter()
        self.flushed_times = (self.writer.min_timestamp, self.writer.max_timestamp)
        self.bytes = 0
        self.good = 0   # bytes of the mcap file at the last flush, before its tail
        self.flush()

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Declare a topic (absolute name) of a ROS type such as ``sensor_msgs/msg/JointState``."""
        if topic not in self.connections:
            self.connections[topic] = self.writer.add_connection(
                topic, msgtype, typestore=TYPESTORE
            )

    def write(self, topic: str, stamp_ns: int, data: bytes) -> None:
        """Append one message: receive time in ns, the CDR bytes as received."""
        try:
            self.writer.write(self.connections[topic], stamp_ns, data)
        except WRITE_ERRORS as e:   # a full chunk goes to the file as it fills
            raise BagError(f'cannot write {self.path}: {_reason(e)}') from None
        self.counts[topic] += 1
        self.bytes += len(data)

    def flush(self) -> None:
        """
        Put everything written so far on disk.

        mcap: close the pending chunk; sqlite3: commit.
        """
        storage = getattr(self.writer, 'storage', None)
        conn = getattr(storage, 'conn', None)
        try:
            if conn is not None:   # sqlite3: one transaction per flush, durable at its commit
                conn.commit()
            else:
                chunk = getattr(storage, 'chunk', None)
                if chunk is not None and chunk.bio.tell():
                    storage.close_chunk()
                bio = getattr(storage, 'bio', None)
                if bio is not None:
                    # the tail that ends the file here, overwritten by the next chunk: the room
                    # to close the bag at this flush is taken now (abandon)
                    good = bio.tell()
                    bio.write(MCAP_TAIL)
                    bio.flush()
                    os.fsync(bio.fileno())
                    bio.seek(good)
                    self.good = good
        except WRITE_ERRORS as e:
            raise BagError(f'cannot write {self.path}: {_reason(e)}') from None
        self.flushed = Counter(self.counts)
        self.flushed_ids = Counter(self.writer.counts)
        self.flushed_times = (self.writer.min_timestamp, self.writer.max_timestamp)

    def abandon(self) -> None:
        """
        Close the bag as it stood at its last flush, after a write failed.

        The mcap file is cut back to its last complete chunk and ended there with the tail each
        flush wrote after it (data end and footer, no summary: the room was taken then, so it fits
        under a file size limit); the sqlite3 transaction since the last commit is rolled back.
        Then rosbags writes metadata.yaml for the ``flushed`` messages. If even that fails (a disk
        with no block left), there is no metadata.yaml and the reader recovers the bag as an
        unfinished one, the same messages; ``BagError`` says so.
        """
        rosbag = self.writer
        storage = rosbag.storage
        conn = getattr(storage, 'conn', None)
        bio = getattr(storage, 'bio', None)

        def finish(version: int, metadata: str) -> None:   # in place of the storage's close
            if conn is not None:
                conn.rollback()
                conn.close()
            elif bio is not None:
                # the file itself, not its buffer: flushing what failed would write past the cut
                os.pwrite(bio.raw.fileno(), MCAP_TAIL, self.good)
                os.ftruncate(bio.raw.fileno(), self.good + len(MCAP_TAIL))
                bio.raw.close()
        storage.close = finish
        rosbag.counts.clear()
        rosbag.counts.update(self.flushed_ids)
        rosbag.min_timestamp, rosbag.max_timestamp = self.flushed_times
        self.counts = Counter(self.flushed)
        try:
            rosbag.close()
        except WRITE_ERRORS as e:
            (self.path / 'metadata.yaml').unlink(missing_ok=True)
            raise BagError(f'{self.path}: metadata.yaml cannot be written ({_reason(e)}): the bag '
                           'reads back as an unfinished one') from None

    def close(self) -> None:
        """Finish the bag: indexes, summary and metadata.yaml."""
        try:
            self.writer.close()
        except WRITE_ERRORS as e:
            raise BagError(f'cannot finish {self.path}: {_reason(e)}') from None


def _reason(e: Exception) -> str:
    """Return a write error in one line: its OS message (No space left on device, ...)."""
    return e.strerror if isinstance(e, OSError) and e.strerror else str(e).splitlines()[0]
