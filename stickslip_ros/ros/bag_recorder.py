"""
bag_recorder: record topics into a rosbag2 (mcap or sqlite3) through ``rosbags``.

Subscribes raw (the CDR bytes as they arrive) to every topic of ``topics``:
the package's own topics at once (their types are known), any other as soon
as a publisher shows its type (checked every ``discovery_period``). Writes
them with the Jazzy message definitions and type hashes, stamped with the
receive time. What was received reaches the disk at least every
``flush_period``. On Ctrl-C, SIGTERM or node shutdown it stops subscribing at
once, so the bag holds exactly what came in up to the signal, and closes it
with its metadata. It never overwrites a bag; with ``split_duration`` or
``split_size`` the output folder holds consecutive complete bags
``part_000``, ``part_001``, ...

A bag that cannot be written (disk full, quota, a file size limit) stops the
recording: the bag is left as it stood at its last flush, which the reader
recovers (:meth:`~stickslip_ros.bag.writer.BagWriter.abandon`), and the node
says in one ERROR line how many messages that holds and exits with code
``DISK_FULL``.

The receive times are the node's clock: wall time, or with ``use_sim_time`` the
``/clock`` of a lockstep rig. On wall time beside a ``/clock`` publisher it says
once that the bag's times will not be the rig's (the message stamps are).
"""

from __future__ import annotations

import importlib
import signal
import sys
import time
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from ..bag.writer import STORAGES, BagError, BagWriter
from ..params import NodeParameters, check, param
from .parameters import ConfigError, ParameterBinding
from .runner import run

# everything the rig, the controller and the identification publish (all reliably), with its type
TOPIC_TYPES = {
    'joint_states': 'sensor_msgs/msg/JointState',
    'acceleration': 'std_msgs/msg/Float64',
    'imu': 'sensor_msgs/msg/Imu',
    'friction_force': 'std_msgs/msg/Float64',
    'effort_command': 'std_msgs/msg/Float64',
    'drive_velocity': 'std_msgs/msg/Float64',
    'reference': 'std_msgs/msg/Float64',
    'joint_trajectory': 'trajectory_msgs/msg/JointTrajectory',
    'reference_state': 'sensor_msgs/msg/JointState',
    'tracking_error': 'std_msgs/msg/Float64',
    'friction_compensation': 'std_msgs/msg/Float64',
    'diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    'stick_slip': 'std_msgs/msg/Float64MultiArray',
}
DEFAULT_TOPICS = tuple(TOPIC_TYPES)
DISK_FULL = 3   # exit code of a recording the disk (or a quota, a file size limit) stopped


@dataclass(frozen=True)
class RecorderConfig(NodeParameters):
    """Parameters of the recorder; all fixed once it runs."""

    output: str = param(
        '', '', 'bag folder; empty: bag_<date>_<time> in the working directory', read_only=True
    )
    storage: str = param('mcap', '', 'rosbag2 storage', choices=tuple(STORAGES), read_only=True)
    topics: tuple = param(
        DEFAULT_TOPICS,
        '',
        'topics to record (relative names resolve in the namespace)',
        read_only=True,
    )
    flush_period: float = param(
        1.0,
        's',
        'received messages reach the disk at least this often',
        0.01,
        3600.0,
        read_only=True,
    )
    discovery_period: float = param(
        0.5, 's', 'how often topics that appeared are picked up', 0.01, 60.0, read_only=True
    )
    split_duration: float = param(
        0.0, 's', 'start a new bag after this long; 0: never', 0.0, 1e7, read_only=True
    )
    split_size: float = param(
        0.0,
        'MB',
        'start a new bag after this much message data; 0: never',
        0.0,
        1e7,
        read_only=True,
    )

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
        self.recording_subs: list = []   # (topic, subscription)
        self.received = 0
        self.done = 0   # messages in the parts closed before the current one
        self.exit_code: int | None = None
        self.heard: set[str] = set()   # topics with a message recorded: each is logged once
        self.clock_told = False   # whether it said that it records on wall time beside a /clock
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        # a file size limit makes a write fail with EFBIG, not kill the process (SIGXFSZ)
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        self.writer = None
        try:
            self.writer = self._open()
        except BagError as e:
            raise ConfigError(str(e)) from None
        self.create_timer(cfg.discovery_period, self._discover, clock=self.steady)
        self.create_timer(cfg.flush_period, self._flush, clock=self.steady)
        known = dict(self.get_topic_names_and_types())
        for topic in self.wanted:   # the package's topics need no publisher to be subscribed
            msgtype = TOPIC_TYPES.get(topic.rsplit('/', 1)[-1])
            if msgtype is not None and known.get(topic, [msgtype])[0] == msgtype:
                self._subscribe(topic, msgtype, reliable=True)
        self._discover()
        waiting = [t for t in self.wanted if t not in self.types]
        self.get_logger().info(
            f'recording {len(self.types)} topics into {self.base} ({cfg.storage})'
            + (f'; waiting for a publisher of {", ".join(waiting)}' if waiting else '')
        )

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
        if '/clock' in known and not self.clock_told and not self.get_clock().ros_time_is_active:
            self.clock_told = True
            self.get_logger().warning(
                'a node publishes /clock (a lockstep rig?) and this recorder is on wall time: '
                'the bag\'s receive times are wall time, its messages\' stamps sim time '
                '(record with --ros-args -p use_sim_time:=true for one clock)'
            )
        for topic in self.wanted:
            if topic in self.types or topic not in known:
                continue
            infos = self.get_publishers_info_by_topic(topic)
            self._subscribe(
                topic,
                known[topic][0],
                reliable=all(
                    i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos
                ),
            )
            self.get_logger().info(f'recording {topic} ({known[topic][0]})')

    def _subscribe(self, topic: str, msgtype: str, reliable: bool) -> None:
        pkg, _, name = msgtype.split('/')
        cls = getattr(importlib.import_module(f'{pkg}.msg'), name)
        qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE if reliable
                         else ReliabilityPolicy.BEST_EFFORT)
        self.types[topic] = msgtype
        self.writer.add_topic(topic, msgtype)
        self.recording_subs.append((topic, self.create_subscription(
            cls, topic, lambda data, t=topic: self._on_message(t, data), qos, raw=True)))

    def _on_message(self, topic: str, data: bytes) -> None:
        if self.writer is None:   # stopped by a failed write: the queue's rest is not recorded
            return
        try:
            self.writer.write(topic, self.get_clock().now().nanoseconds, data)
        except BagError as e:
            return self._failed(e)
        self.received += 1
        if topic not in self.heard:   # a subscription in the graph is not yet data coming in
            self.heard.add(topic)
            self.get_logger().info(f'first message on {topic}')

    def _flush(self) -> None:
        cfg = self.params.config
        if self.writer is None:
            return
        try:
            self.writer.flush()
            if (cfg.split_duration > 0 and time.monotonic() - self.opened >= cfg.split_duration) \
                    or (cfg.split_size > 0 and self.writer.bytes >= cfg.split_size * 1e6):
                self.writer.close()
                self.done += sum(self.writer.counts.values())
                self.writer = None
                self.writer = self._open()
        except (BagError, OSError) as e:
            self._failed(e)

    def _failed(self, e: Exception) -> None:
        """
        Stop recording after a failed write: the bag as at its last flush, one ERROR, exit code.

        ``exit_code`` ends the node through its runner, with ``DISK_FULL``.
        """
        for _, sub in self.recording_subs:
            self.destroy_subscription(sub)
        self.recording_subs = []
        kept, counts, closed = 0, '', 'closed there'
        if self.writer is not None:
            try:
                self.writer.abandon()
            except BagError as why:   # no room even for metadata.yaml
                closed = str(why)
            kept = sum(self.writer.counts.values())
            counts = ', '.join(f'{t} {n}' for t, n in sorted(self.writer.counts.items()))
        self.writer = None
        self.get_logger().error(
            f'{e}: recording stopped; {self.done + kept} messages written, {kept} of them in '
            f'{self.parts[-1]} up to its last flush ({counts or "none"}), {closed}')
        self.exit_code = DISK_FULL

    def _take_queued(self, until: int) -> None:
        """
        Write what the middleware had received by ``until`` but not yet handed over.

        ``until`` in ns of system time.

        Straight from each subscription's queue, without spinning: it ends at the
        first message received later, or when the queue is empty.
        """
        # on sim time the bag's times are /clock's: the last one stands for the queue's
        sim = self.get_clock().now().nanoseconds if self.get_clock().ros_time_is_active else None
        for topic, sub in self.recording_subs:
            while True:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, sub.raw)
                if taken is None or taken[1]['received_timestamp'] > until:
                    break
                self.writer.write(
                    topic, taken[1]['received_timestamp'] if sim is None else sim, taken[0])
                self.received += 1

    def destroy_node(self):
        if getattr(self, 'writer', None) is not None:
            try:
                self._take_queued(time.time_ns())
                self.writer.flush()
            except BagError as e:
                self._failed(e)
        if getattr(self, 'writer', None) is not None:
            for (
                _,
                sub,
            ) in self.recording_subs:  # stop means stop: nothing after the signal comes in
                self.destroy_subscription(sub)
            self.recording_subs = []
            try:
                self.writer.close()
            except BagError as e:   # the summary or metadata.yaml found the disk full
                self._failed(e)
            else:
                counts = ', '.join(f'{t} {n}' for t, n in sorted(self.writer.counts.items()))
                self.get_logger().info(
                    f'closed {self.parts[-1]}: {self.received} messages ({counts})')
                self.writer = None
        return super().destroy_node()


def main(args=None) -> int:
    return run(BagRecorder, 'bag_recorder', args)


if __name__ == '__main__':
    sys.exit(main())
