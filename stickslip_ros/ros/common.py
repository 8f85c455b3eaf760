"""
What the nodes share: QoS profiles, time and stamps, diagnostics, and the messages of a sample.

Every publisher is reliable. Those of one message per sample (the rig's
readings, the commands, the desired state) keep a second of history
(:data:`SAMPLES`), so that a reader that lags loses none; the others use
:data:`RELIABLE`. Consumers that only need the newest sample subscribe with
sensor-data QoS, those that record every sample with :data:`SAMPLES`.
"""

from __future__ import annotations

import math
import time
from typing import Callable

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, JointState

from ..model.safety import OK
from ..rig.sample import Sample

RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
SAMPLES = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)   # every sample is data
DIAGNOSTICS_PERIOD = 0.5   # s between diagnostics while nothing changes


def stamp(t: float) -> TimeMsg:
    """ROS time of t seconds, rounded to the nanosecond."""
    return stamp_ns(int(round(t * 1e9)))


def stamp_ns(ns: int) -> TimeMsg:
    """ROS time of ``ns`` nanoseconds."""
    return TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def seconds(t: TimeMsg) -> float:
    """Return a ROS time in s."""
    return t.sec + t.nanosec * 1e-9


def ros_time(node: Node) -> float:
    """Return the node's ROS time in s (sim time under ``use_sim_time``)."""
    return node.get_clock().now().nanoseconds * 1e-9


def passed(node: Node, t: float, period: float, now: float | None = None) -> bool:
    """
    Whether a lockstep rig has gone on past the sample stamped ``t`` (s).

    ``period``: the sample period, s; ``now``: the node's ROS time (s), if the caller has it
    already. Under sim time the newest ``/clock`` is the
    rig's newest sample, so a sample more than half a period behind it is one
    the rig ran past without waiting for its answer. A commander answers only
    the sample the rig waits on: each answer steps the rig, so answering the
    older ones would keep the commander that far behind for good (measured: a
    commander 98 ms behind, every answer to a sample 98 samples old).
    """
    if not node.get_clock().ros_time_is_active:
        return False
    return (ros_time(node) if now is None else now) - t > 0.5 * period


def publishers_of(node: Node, topic: str, but: tuple[str, str] | None = None) -> list[str]:
    """
    Return the full names of the nodes that publish ``topic``, one per publisher, sorted.

    ``but``: (name, namespace) of a node to leave out. A participant discovered before its node
    names shows as 'a node not yet named'; two nodes of one name show twice.
    """
    names = []
    for i in node.get_publishers_info_by_topic(node.resolve_topic_name(topic)):
        if (i.node_name, i.node_namespace) == but:
            continue
        names.append('a node not yet named' if i.node_name.startswith('_NODE_NAME_UNKNOWN')
                     else f'{i.node_namespace.rstrip("/")}/{i.node_name}')
    return sorted(names)


WALL_TIME_GAP = 3600.0   # s: a sample stamped this far behind a wall clock was not stamped on one


class ClockFollower:
    """
    Makes a node on wall time that is fed a lockstep rig's samples follow the rig's ``/clock``.

    A lockstep rig stamps its samples with its simulated time, which starts at 0: on a node's
    wall clock they are decades old, and a node that judged them by age would answer none while
    the rig waited for it. A stamp more than ``WALL_TIME_GAP`` behind the wall clock is no
    wall-clock stamp; with a ``/clock`` publisher in the graph the node sets its own
    ``use_sim_time`` (as ``-p use_sim_time:=true`` would have) and says so in one line. The graph
    is asked at most every ``LOOK_PERIOD`` of wall time, and never while the node is on sim time
    or its samples are fresh.
    """

    LOOK_PERIOD = 0.5   # s of wall time between two looks for a /clock publisher

    def __init__(self, node: Node, topic: str = 'joint_states'):
        self.node, self.topic = node, topic
        self.next_look = 0.0   # monotonic s

    def follow(self, stamp_s: float, now_s: float) -> bool:
        """Whether the node, handed a sample stamped ``stamp_s`` at ``now_s`` (s), switched now."""
        if now_s - stamp_s < WALL_TIME_GAP or time.monotonic() < self.next_look:
            return False   # the fast path of every sample: one subtraction
        self.next_look = time.monotonic() + self.LOOK_PERIOD
        if self.node.get_clock().ros_time_is_active:
            return False
        clocks = publishers_of(self.node, '/clock')
        if not clocks:
            return False
        self.node.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])
        self.node.get_logger().warning(
            f'{self.topic} is stamped in the sim time on /clock ({stamp_s:.3f} s, from '
            f'{", ".join(clocks)}) '
            f'and this node was on wall time: it follows /clock from now on '
            f'(start it with --ros-args -p use_sim_time:=true to say so)'
        )
        return True


class Asked:
    """
    A parameter-service request, sent again until it is answered.

    An answer can be lost for good: Fast DDS drops a response when the server has not yet matched
    the client's response reader within 100 ms ("client will not receive response"), which a
    busy machine does right after discovery (a CI run's ``set_parameters`` waited 30 s for an
    answer that never came). Getting and setting parameters are idempotent, so ``send`` (which
    makes a request and returns its future, e.g. ``lambda: client.set_parameters(...)``) is
    called again every ``retry`` s of steady time until an answer comes, ``attempts`` times in
    all. Polled (:meth:`done`) from the caller's timer or spin loop, as a future is.
    """

    def __init__(self, send: Callable[[], object], retry: float = 1.0, attempts: int = 10):
        self.send, self.retry, self.attempts = send, retry, attempts
        self.futures = [send()]
        self.sent = time.monotonic()

    def answer(self):
        """Return the first answer that came (a response message), or None."""
        for f in self.futures:
            if f.done() and f.result() is not None:
                return f.result()
        return None

    def done(self) -> bool:
        """Whether it was answered or every attempt is spent; sends the next one when due."""
        if self.answer() is not None:
            return True
        if time.monotonic() - self.sent < self.retry:
            return False
        if len(self.futures) >= self.attempts:
            return True
        self.futures.append(self.send())
        self.sent = time.monotonic()
        return False

    def waited(self) -> str:
        """How long it has been asked, for the message of a request nobody answered."""
        return f'{len(self.futures)} requests over {self.retry * len(self.futures):g} s'


def publish_heard(pub, make: Callable[[], object]) -> bool:
    """
    Publish ``make()`` on ``pub`` if anyone subscribes now; whether it did.

    For the topics a loop does not need: built and published to nobody, a message cost 8-19 us
    a sample for nothing (the subscriber count, 2 us). A subscriber that comes later (a recorder,
    ``ros2 topic echo``) gets the messages from then on, as it would anyway.
    """
    if pub.get_subscription_count() == 0:
        return False
    pub.publish(make())
    return True


def joint_states(s: Sample, t: TimeMsg, msg: JointState | None = None) -> JointState:
    """
    Return the ``joint_states`` message of a rig sample: joints ``carriage`` and ``drive``.

    ``msg``: a message to fill again rather than build (8 us against 2 us), where nobody keeps
    it past its publication.
    """
    js = JointState(name=['carriage', 'drive']) if msg is None else msg
    js.position = [s.position, s.drive_position]
    js.velocity = [s.velocity, s.drive_velocity]
    js.effort = [s.carriage_effort, s.drive_effort]
    js.header.stamp = t
    return js


def imu(s: Sample, t: TimeMsg, noise: float, msg: Imu | None = None) -> Imu:
    """
    Return the accelerometer reading as ``imu``.

    ``linear_acceleration.x`` m/s^2 (along the travel), stamped ``t``.

    Frame ``carriage``; no orientation or rate (covariance -1, as REP-145
    has it for a quantity not measured); ``noise`` (m/s^2, one sigma) gives the
    x variance. ``msg``: a message to fill again rather than build (a new Imu with its three
    covariance arrays costs about 19 us; a publisher serializes it at once).
    """
    msg = Imu() if msg is None else msg
    msg.header.stamp, msg.header.frame_id = t, 'carriage'
    msg.orientation_covariance[0] = msg.angular_velocity_covariance[0] = -1.0
    msg.linear_acceleration.x = float(s.acceleration)
    msg.linear_acceleration_covariance[0] = noise ** 2
    return msg


def sample_of(msg: JointState, acceleration: float) -> Sample:
    """
    Return the rig sample a ``joint_states`` message carries.

    With the accelerometer reading that came with it.

    ValueError or IndexError when the carriage or drive joint is not complete.
    """
    i, j = msg.name.index('carriage'), msg.name.index('drive')
    return Sample(
        t=seconds(msg.header.stamp),
        position=msg.position[i],
        velocity=msg.velocity[i],
        acceleration=acceleration,
        drive_position=msg.position[j],
        drive_velocity=msg.velocity[j],
        carriage_effort=msg.effort[i],
        drive_effort=msg.effort[j],
    )


def desired_state(desired, t: TimeMsg, msg: JointState | None = None) -> JointState:
    """
    Return the ``reference_state`` message of a desired state.

    Desired position m, velocity m/s, and acceleration m/s^2 in the effort field. ``msg``: a
    message to fill again, as for :func:`joint_states`.
    """
    js = JointState(name=['carriage']) if msg is None else msg
    js.position = [float(desired.position)]
    js.velocity = [float(desired.velocity)]
    js.effort = [float(desired.acceleration)]
    js.header.stamp = t
    return js


class Diagnostics:
    """
    One node's ``diagnostics`` status.

    Published when a condition comes, goes or changes its level, and every period otherwise.

    ``conditions`` maps a key to (level, message); the status's level is the
    worst of them and its message joins theirs. A message whose text alone
    changes (a count in it) waits for the period: a fault that lasts costs one
    comparison per sample, not a message.
    """

    def __init__(
        self, node: Node, name: str, period: float = DIAGNOSTICS_PERIOD, hardware_id: str = ''
    ):
        self.pub = node.create_publisher(DiagnosticArray, 'diagnostics', RELIABLE)
        self.name, self.period, self.hardware_id = name, period, hardware_id
        self.next = -math.inf
        self.published: dict | None = None   # key -> level of the last status

    def due(self, t: float, conditions: dict) -> bool:
        """Whether a status is due at time ``t`` (s) with these conditions."""
        return (
            t >= self.next
            or self.published is None
            or len(conditions) != len(self.published)
            or bool(conditions)
            and any(self.published.get(k, -1) != level for k, (level, _) in conditions.items())
        )

    def publish(self, t: float, header: TimeMsg, conditions: dict, values: dict[str, str],
                message: str | None = None, level: int | None = None) -> None:
        """
        Publish the status now.

        ``message`` and ``level`` override the ones the conditions give.
        """
        self.next = t + self.period
        self.published = {k: level for k, (level, _) in conditions.items()}
        if level is None:
            level = max((lv for lv, _ in conditions.values()), default=OK)
        if message is None:
            message = '; '.join(m for _, m in conditions.values()) or 'ok'
        status = DiagnosticStatus(level=bytes([level]), name=self.name, message=message,
                                  hardware_id=self.hardware_id)
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = header
        self.pub.publish(arr)
