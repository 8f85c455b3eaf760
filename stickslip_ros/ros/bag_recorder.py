"""bag_recorder: record topics into a rosbag2 (mcap or sqlite3) through ``rosbags``.

Subscribes raw (the CDR bytes as they arrive) to every topic of ``topics``
that has a publisher, checking for new ones every ``discovery_period``, and
writes them with the Jazzy message definitions and type hashes, stamped with
the receive time. What was received reaches the disk at least every
``flush_period``. On Ctrl-C, SIGTERM or node shutdown it takes in what is
still queued, then closes the bag with its metadata. It never overwrites a
bag; with ``split_duration`` or ``split_size`` the output folder holds
consecutive complete bags ``part_000``, ``part_001``, ...
"""
from __future__ import annotations

import importlib
import sys
import time
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from ..bag.writer import STORAGES, BagError, BagWriter
from ..params import NodeParameters, check, param
from .parameters import ConfigError, ParameterBinding
from .runner import run

# everything the rig, the controller and the identification publish
DEFAULT_TOPICS = ('joint_states', 'acceleration', 'friction_force', 'effort_command', 'drive_velocity', 'reference',
                  'reference_state', 'tracking_error', 'friction_compensation', 'diagnostics')
DRAIN_QUIET = 0.2   # s without a message that ends the drain at shutdown
DRAIN_MAX = 5.0     # s the drain may take at most


@dataclass(frozen=True)
class RecorderConfig(NodeParameters):
    """Parameters of the recorder; all fixed once it runs."""

    output: str = param('', '', 'bag folder; empty: bag_<date>_<time> in the working directory', read_only=True)
    storage: str = param('mcap', '', 'rosbag2 storage', choices=tuple(STORAGES), read_only=True)
    topics: tuple = param(DEFAULT_TOPICS, '', 'topics to record (relative names resolve in the namespace)',
                          read_only=True)
    flush_period: float = param(1.0, 's', 'received messages reach the disk at least this often', 0.01, 3600.0,
                                read_only=True)
    discovery_period: float = param(0.5, 's', 'how often topics that appeared are picked up', 0.01, 60.0,
                                    read_only=True)
    split_duration: float = param(0.0, 's', 'start a new bag after this long; 0: never', 0.0, 1e7, read_only=True)
    split_size: float = param(0.0, 'MB', 'start a new bag after this much message data; 0: never', 0.0, 1e7,
                              read_only=True)

    def validate(self) -> 'RecorderConfig':
        check(self)
        if not self.topics:
            raise ValueError('topics is empty: nothing to record')
        return self


class BagRecorder(Node):
    """The recorder node ``bag_recorder``."""

    def __init__(self, **kwargs):
        super().__init__('bag_recorder', **kwargs)
        self.params = ParameterBinding(self, RecorderConfig(), lambda cfg: None)
        cfg = self.params.config
        self.base = Path(cfg.output or datetime.now().strftime('bag_%Y%m%d_%H%M%S'))
        if self.base.exists():
            raise ConfigError(f'{self.base} exists already: a bag is never overwritten')
        self.split = cfg.split_duration > 0 or cfg.split_size > 0
        self.parts: list[Path] = []
        self.wanted = [self.resolve_topic_name(t) for t in cfg.topics]
        self.types: dict[str, str] = {}
        self.received = 0
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        try:
            self.writer = self._open()
        except BagError as e:
            raise ConfigError(str(e)) from None
        self.create_timer(cfg.discovery_period, self._discover, clock=self.steady)
        self.create_timer(cfg.flush_period, self._flush, clock=self.steady)
        self._discover()
        self.get_logger().info(f'recording {len(self.wanted)} topics into {self.base} ({cfg.storage})')

    def _open(self) -> BagWriter:
        path = self.base / f'part_{len(self.parts):03d}' if self.split else self.base
        writer = BagWriter(path, self.params.config.storage)
        for topic, msgtype in self.types.items():
            writer.add_topic(topic, msgtype)
        self.parts.append(path)
        self.opened = time.monotonic()
        return writer

    def _discover(self) -> None:
        known = dict(self.get_topic_names_and_types())
        for topic in self.wanted:
            if topic in self.types or topic not in known:
                continue
            msgtype = known[topic][0]
            pkg, _, name = msgtype.split('/')
            cls = getattr(importlib.import_module(f'{pkg}.msg'), name)
            infos = self.get_publishers_info_by_topic(topic)
            reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
            qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE if reliable
                             else ReliabilityPolicy.BEST_EFFORT)
            self.types[topic] = msgtype
            self.writer.add_topic(topic, msgtype)
            self.create_subscription(cls, topic, lambda data, t=topic: self._on_message(t, data), qos, raw=True)
            self.get_logger().info(f'recording {topic} ({msgtype})')

    def _on_message(self, topic: str, data: bytes) -> None:
        self.writer.write(topic, self.get_clock().now().nanoseconds, data)
        self.received += 1

    def _flush(self) -> None:
        cfg = self.params.config
        self.writer.flush()
        if (cfg.split_duration > 0 and time.monotonic() - self.opened >= cfg.split_duration) or \
                (cfg.split_size > 0 and self.writer.bytes >= cfg.split_size * 1e6):
            self.writer.close()
            self.writer = self._open()

    def _drain(self) -> None:
        """Take in what is still queued for the subscriptions before the bag closes."""
        ex = SingleThreadedExecutor(context=self.context)
        ex.add_node(self)
        start = last = time.monotonic()
        seen = self.received
        while time.monotonic() - last < DRAIN_QUIET and time.monotonic() - start < DRAIN_MAX:
            ex.spin_once(timeout_sec=0.02)
            if self.received != seen:
                seen, last = self.received, time.monotonic()
        ex.remove_node(self)

    def destroy_node(self):
        if getattr(self, 'writer', None) is not None:
            if self.context.ok():
                self._drain()
            self.writer.close()
            counts = ', '.join(f'{t} {n}' for t, n in sorted(self.writer.counts.items()))
            self.get_logger().info(f'closed {self.parts[-1]}: {self.received} messages ({counts})')
            self.writer = None
        return super().destroy_node()


def main(args=None) -> int:
    return run(BagRecorder, 'bag_recorder', args)


if __name__ == '__main__':
    sys.exit(main())
