"""
A rosbag2 being written: raw CDR messages by topic, with the Jazzy definitions and type hashes.

The bag is rosbag2 version 9 (what Jazzy's ``ros2 bag`` writes), mcap or
sqlite3. Messages go in as the bytes they arrived as, so nothing is decoded
and re-encoded on the way. A bag is never overwritten. ``flush()`` puts what
was written so far on disk (an mcap chunk, an sqlite3 commit), so a killed
recorder leaves a file that :func:`stickslip_ros.bag.reader.read_bag` reads up
to that point.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections import Counter
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.typesys import Stores, get_typestore

CHUNK_CRC_OFFSET = 9 + 24   # opcode and length, then start time, end time, uncompressed size
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


class BagError(RuntimeError):
    """A bag that cannot be written or read; the message says which and why."""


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
        self.bytes = 0

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Declare a topic (absolute name) of a ROS type such as ``sensor_msgs/msg/JointState``."""
        if topic not in self.connections:
            self.connections[topic] = self.writer.add_connection(
                topic, msgtype, typestore=TYPESTORE
            )

    def write(self, topic: str, stamp_ns: int, data: bytes) -> None:
        """Append one message: receive time in ns, the CDR bytes as received."""
        self.writer.write(self.connections[topic], stamp_ns, data)
        self.counts[topic] += 1
        self.bytes += len(data)

    def flush(self) -> None:
        """
        Put everything written so far on disk.

        mcap: close the pending chunk; sqlite3: commit.
        """
        storage = getattr(self.writer, 'storage', None)
        conn = getattr(storage, 'conn', None)
        if conn is not None:   # sqlite3: one transaction per flush, durable at its commit
            conn.commit()
            return
        chunk = getattr(storage, 'chunk', None)
        if chunk is not None and chunk.bio.tell():
            storage.close_chunk()
        bio = getattr(storage, 'bio', None)
        if bio is not None:
            bio.flush()
            os.fsync(bio.fileno())

    def close(self) -> None:
        """Finish the bag: indexes, summary and metadata.yaml."""
        self.writer.close()
