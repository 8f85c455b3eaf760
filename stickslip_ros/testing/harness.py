"""
The launch-free harness: the nodes in one process, on one executor, in lockstep sim time.

    with Harness(rig={'friction.model': 'coulomb'}) as h:
        h.drive_velocity(0.002)
        h.run(3.0)                 # 3 s of simulated time, deterministic
        rec = h.record()           # what came through the topics, as numpy arrays

    with Harness(rig={'drive.mode': 'force'}, controller={'mode': 'smc'}) as h:
        h.reference(0.001)         # a 1 mm step
        h.run(1.0)
        h.set_parameters('controller', {'mode': 'pid_ff'})   # as ``ros2 param set`` would

The rig runs with ``lockstep: true`` and publishes ``/clock``; every other node gets
``use_sim_time``. A probe node subscribes to the rig's and the controller's topics and publishes
the user's inputs. It keeps the per-sample topics as the serialized bytes and decodes them all at
once in ``record()``: a message taken as bytes costs the loop a fraction of one built as a Python
object. Used by the tests, the demo and the benchmarks.
"""

from __future__ import annotations

import contextlib
import os
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterator

import numpy as np
import rclpy
from rclpy.serialization import deserialize_message
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ..ros.common import Asked
from ..ros.controller_node import ControllerNode
from ..ros.discovery import announce_often
from ..ros.rig_clocking import Lockstep
from ..ros.rig_node import RigNode
from ..ros.runner import make_executor

RUN_PIECE = 2.0   # s of rig time the harness runs between two deliveries of every message
PROBE_QOS = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)


@contextlib.contextmanager
def isolated() -> Iterator[None]:
    """
    Keep the ROS traffic of every context initialised inside to that context.

    A harness started inside (and a process started inside, which inherits the environment)
    discovers no other participant: its simulated rig cannot reach the user's ROS graph, and two
    harnesses in two processes cannot hear each other's ``/clock``. It sets
    ``ROS_AUTOMATIC_DISCOVERY_RANGE=OFF`` and unsets ``ROS_LOCALHOST_ONLY``, which Jazzy still
    honours over the range when it is 1. The environment is as it was afterwards.
    """
    saved = {k: os.environ.get(k) for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOCALHOST_ONLY')}
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'OFF'
    os.environ.pop('ROS_LOCALHOST_ONLY', None)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def overrides(params: dict[str, Any] | None) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in (params or {}).items()]


@dataclass
class Record:
    """Topic data received by the probe; times in s, SI units."""

    t: np.ndarray            # joint_states stamps
    position: np.ndarray     # carriage, m
    velocity: np.ndarray     # carriage, m/s
    effort: np.ndarray       # carriage effort, N
    drive_position: np.ndarray
    drive_velocity: np.ndarray
    drive_effort: np.ndarray
    acceleration: np.ndarray
    friction: np.ndarray
    diagnostics: list        # DiagnosticArray messages
    command: np.ndarray      # effort_command, N (one per answered sample)
    tracking_error: np.ndarray   # m
    desired: np.ndarray      # reference_state position, m
    friction_compensation: np.ndarray   # N


def float64s(raw: list[bytes]) -> np.ndarray:
    """Return the ``data`` of serialized std_msgs/Float64 messages (little-endian CDR)."""
    if raw and all(len(b) == 12 and b[1] == 1 for b in raw):
        buf = np.frombuffer(b''.join(raw), np.uint8).reshape(-1, 12)
        return buf[:, 4:].copy().view('<f8')[:, 0]
    return np.array([deserialize_message(b, Float64).data for b in raw])


def _joint_layout(b: bytes) -> tuple[list[tuple[int, int]], list[tuple[int, int]]]:
    """
    Return where the fields of one serialized JointState lie.

    ([(start, stop) of the bytes that fix the layout: frame_id, names, the array lengths],
    [(offset, count) of position, velocity, effort]), in bytes from the message start; CDR aligns
    each field to its size, counted from the end of the 4-byte encapsulation header.
    """
    def u32(o):
        return int.from_bytes(b[o:o + 4], 'little')

    def align(o, n):
        return o + (-(o - 4)) % n
    o = 12                                 # after the stamp
    o = align(o + 4 + u32(o), 4)           # frame_id
    names = u32(o)
    o += 4
    for _ in range(names):
        o = align(o + 4 + u32(o), 4)
    fixed, arrays = [(12, o)], []
    for _ in range(3):
        o = align(o, 4)
        count = u32(o)
        fixed.append((o, o + 4))
        o = align(o + 4, 8)
        arrays.append((o, count))
        o += 8 * count
    return fixed, arrays


def joint_arrays(raw: list[bytes]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """
    Return stamps (s), positions, velocities and efforts of serialized JointState messages.

    The arrays are (messages, joints). Messages of one layout (the same names, as one publisher
    sends them) are decoded at once; any other mix one by one.
    """
    if not raw:
        return np.zeros(0), *(np.zeros((0, 0)) for _ in range(3))
    size, first = len(raw[0]), raw[0]
    fixed, arrays = _joint_layout(first)
    one_size = first[1] == 1 and all(len(b) == size for b in raw)   # little-endian, one size
    buf = np.frombuffer(b''.join(raw), np.uint8).reshape(-1, size) if one_size else None
    if one_size and all(np.all(buf[:, i:j] == buf[0, i:j]) for i, j in fixed):
        t = buf[:, 4:8].copy().view('<i4')[:, 0] + buf[:, 8:12].copy().view('<u4')[:, 0] * 1e-9
        return t, *(buf[:, o:o + 8 * n].copy().view('<f8') for o, n in arrays)
    msgs = [deserialize_message(b, JointState) for b in raw]
    t = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in msgs])
    fields = ('position', 'velocity', 'effort')
    return t, *(np.array([getattr(m, f) for m in msgs]) for f in fields)


def trajectory_message(points: list[tuple]) -> JointTrajectory:
    """
    Return a JointTrajectory for the joint ``carriage``, stamped 0 (start on receipt).

    ``points``: ``(time s, position m[, velocity m/s[, acceleration m/s^2]])`` each.
    """
    msg = JointTrajectory(joint_names=['carriage'])
    for t, *values in points:
        p = JointTrajectoryPoint(positions=[float(values[0])])
        p.time_from_start.sec, p.time_from_start.nanosec = divmod(int(round(t * 1e9)), 10**9)
        if len(values) > 1:
            p.velocities = [float(values[1])]
        if len(values) > 2:
            p.accelerations = [float(values[2])]
        msg.points.append(p)
    return msg


class Probe(Node):
    """
    Collects the rig's topics and publishes the user's inputs.

    The per-sample topics are kept serialized (``raw``, by topic); the low-rate ones as messages.
    """

    RAW = {'joint_states': JointState, 'acceleration': Float64, 'friction_force': Float64,
           'effort_command': Float64, 'tracking_error': Float64, 'reference_state': JointState,
           'friction_compensation': Float64}

    def __init__(self, context: Context):
        # on wall time: it reads no clock, and a /clock subscription cost the loop 5 %
        super().__init__('harness_probe', context=context)
        self.raw: dict[str, list[bytes]] = {topic: [] for topic in self.RAW}
        self.diagnostics: list[DiagnosticArray] = []
        self.stick_slip: list[Float64MultiArray] = []   # the rig's live stick-slip monitor
        self.commanding: Float64 | None = None   # the force the probe answers each sample with
        for topic, kind in self.RAW.items():
            take = self._on_sample if topic == 'joint_states' else self.raw[topic].append
            self.create_subscription(kind, topic, take, PROBE_QOS, raw=True)
        self.create_subscription(
            DiagnosticArray, 'diagnostics', self.diagnostics.append, PROBE_QOS
        )
        self.create_subscription(
            Float64MultiArray, 'stick_slip', self.stick_slip.append, PROBE_QOS
        )
        self.drive_pub = self.create_publisher(Float64, 'drive_velocity', PROBE_QOS)
        self.reference_pub = self.create_publisher(Float64, 'reference', PROBE_QOS)
        self.trajectory_pub = self.create_publisher(JointTrajectory, 'joint_trajectory', PROBE_QOS)
        self._effort_pub = None

    def _on_sample(self, data: bytes) -> None:
        self.raw['joint_states'].append(data)
        if self.commanding is not None:   # a commander answers every sample
            self._effort_pub.publish(self.commanding)

    def command(self, u: float | None) -> None:
        """
        Answer every sample from now on with the force ``u`` (N), as a commander does.

        ``None``: command nothing, and have no effort publisher (a lockstep rig waits on one).
        """
        if u is None:
            self.commanding = None
            if self._effort_pub is not None:
                self.destroy_publisher(self._effort_pub)
                self._effort_pub = None
            return
        if self._effort_pub is None:
            self._effort_pub = self.create_publisher(Float64, 'effort_command', PROBE_QOS)
        self.commanding = Float64(data=float(u))
        self._effort_pub.publish(self.commanding)


class PausingLockstep(Lockstep):
    """
    Lockstep that starts when the harness says and pauses once the rig time reaches ``run_until``.

    No rests while free-running: the harness's nodes share one process and one participant, with no
    discovery to keep up with. (With rests the EventsExecutor had grown slower with every second
    of run, 1 s of rig time taking 13 s after 20 s of runs: the timer bug in rig_clocking's
    Lockstep. Since its fix, 24 s of rig time take 6.6 s with rests and 6.0 s without.)
    """

    AUTOSTART = None
    REST = None

    def __init__(self, node, cfg):
        super().__init__(node, cfg)
        self.run_until = float('inf')   # s of rig time
        self.paused = Future()          # done once the rig time has reached run_until

    def start(self) -> None:
        self.paused = Future()
        super().start()

    def may_step(self) -> bool:
        if self.sim.time >= self.run_until - 0.5 * self.sim.cfg.dt and not self.paused.done():
            self.paused.set_result(True)
        return not self.paused.done()


class Harness:
    """Rig (lockstep) plus optional nodes on one executor; ``run()`` advances sim time."""

    def __init__(self, rig: dict[str, Any] | None = None,
                 nodes: list[Callable[..., Node]] | None = None,
                 executor: str = 'events', timeout: float = 60.0,
                 controller: dict[str, Any] | None = None):
        """
        ``rig``: rig_node parameters; ``controller``.

        Start a controller_node with these parameters (``{}`` for its defaults); ``nodes``: further
        node factories, called with ``context`` and ``parameter_overrides``.
        """
        self.context = Context()
        announce_often()   # as the executables: processes started beside it learn it at once
        rclpy.init(
            context=self.context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO
        )
        self.timeout = timeout
        # running free while no node commands: a harness may have none (the stick-slip runs)
        self.rig = RigNode(lockstep=PausingLockstep, context=self.context,
                           parameter_overrides=overrides(
                               {'lockstep_start': 'free', **(rig or {}), 'lockstep': True}))
        self.lockstep: PausingLockstep = self.rig.clocking
        self.probe = Probe(self.context)
        self.nodes: list[Node] = []
        self.controller: ControllerNode | None = None
        if controller is not None:
            # one process, one participant: no discovery to wait for before taking the actuator
            self.controller = ControllerNode(context=self.context, parameter_overrides=overrides(
                {**controller, 'claim_grace': 0.0, 'use_sim_time': True}))
            self.nodes.append(self.controller)
        for make in nodes or []:
            self.nodes.append(make(context=self.context,
                                   parameter_overrides=[Parameter('use_sim_time', value=True)]))
        self.executor_kind = executor
        self.executor = make_executor(executor, self.context)
        for n in (self.rig, self.probe, *self.nodes):
            self.executor.add_node(n)
        self.started = False

    # --- inputs ---------------------------------------------------------------------------
    def drive_velocity(self, v: float) -> None:
        """Set the drive speed (m/s); takes effect at the rig's next sample."""
        self.probe.drive_pub.publish(Float64(data=float(v)))
        self.spin_until(lambda: self.rig.drive_speed == float(v) or np.isnan(v))

    def effort(self, u: float | None) -> None:
        """
        Command the force ``u`` (N) from the probe, at once and in answer to every sample.

        ``None`` stops: the probe's effort publisher goes, and a lockstep rig runs free.
        """
        self.probe.command(u)

    def reference(self, x: float) -> None:
        """
        Publish a target position (m) on ``reference``.

        With a controller, wait until it has it.
        """
        self.probe.reference_pub.publish(Float64(data=float(x)))
        if self.controller is not None:
            if not self.started:
                self._wait_for_graph()
                self.started = True
            self.spin_until(lambda: self.controller.reference == float(x) or not np.isfinite(x))

    def joint_trajectory(self, msg: JointTrajectory | list[tuple]) -> str:
        """
        Publish a ``joint_trajectory`` and wait until the controller has handled it.

        ``msg``: the message, or points ``(time s, position m[, velocity m/s[, acceleration
        m/s^2]])`` for the joint ``carriage``. Returns why the controller refused it ('' when it
        follows it).
        """
        if not isinstance(msg, JointTrajectory):
            msg = trajectory_message(msg)
        if not self.started:
            self._wait_for_graph()
            self.started = True
        handled = self.controller.trajectories
        self.probe.trajectory_pub.publish(msg)
        self.spin_until(lambda: self.controller.trajectories > handled)
        return self.controller.refused

    def set_parameters(self, node: str, values: dict[str, Any]) -> list:
        """
        Set parameters of ``node`` through its parameter services, as ``ros2 param set`` does.

        Returns the SetParametersResult of each (``successful``, ``reason``).
        """
        client = AsyncParameterClient(self.probe, node)
        self.spin_until(lambda: client.services_are_ready())
        wanted = [Parameter(k, value=v) for k, v in values.items()]
        asked = Asked(lambda: client.set_parameters(wanted))
        self.spin_until(asked.done)
        if asked.answer() is None:
            raise TimeoutError(f'harness: {node} did not answer ({asked.waited()})')
        return list(asked.answer().results)

    # --- running --------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Rig (simulated) time in s."""
        return self.lockstep.now()

    def run(self, seconds: float) -> None:
        """
        Advance the closed loop by ``seconds`` of simulated time and deliver every message.

        Long runs go in pieces of at most ``RUN_PIECE`` with every message delivered in between: in
        one piece, 16 s of rig time took 45 s (against 3.5 s in pieces), the executor slowing as it
        went.
        """
        end = self.time + seconds
        while self.time < end - 0.5 * self.lockstep.sim.cfg.dt:
            self._run_until(min(end, self.time + RUN_PIECE))

    def _run_until(self, t_end: float) -> None:
        if not self.started:
            self._wait_for_graph()
            self.started = True
        seconds = t_end - self.time
        self.lockstep.run_until = t_end
        self.lockstep.start()
        self.executor.spin_until_future_complete(
            self.lockstep.paused, timeout_sec=self.timeout + seconds * 100
        )
        if not self.lockstep.paused.done():
            raise TimeoutError(f'harness: sim time stuck at {self.time:.4f} s')
        if self.lockstep.clock_fault:   # another lockstep rig or a bag player on this graph
            raise RuntimeError(
                'harness: ' + self.lockstep.clock_fault['clock'][1]
                + ' (or start the harness inside testing.harness.isolated())'
            )
        n, friction = self.rig.samples, self.rig.friction_sent
        c = self.controller
        aux, commands = (c.aux_sent, c.commands_sent) if c is not None else (0, 0)
        raw = self.probe.raw
        self.spin_until(
            lambda: len(raw['joint_states']) >= n
            and len(raw['acceleration']) >= n
            and len(raw['friction_force']) >= friction
            and len(raw['tracking_error']) >= aux
            and len(raw['effort_command']) >= commands
        )

    def spin_until(self, done: Callable[[], bool]) -> None:
        """
        Spin the executor (no sim time passes) until ``done()``.

        TimeoutError after ``timeout`` s.
        """
        deadline = time.monotonic() + self.timeout
        while not done():
            self.executor.spin_once(timeout_sec=0.01)
            if time.monotonic() > deadline:
                raise TimeoutError('harness: messages did not arrive')

    def _wait_for_graph(self) -> None:
        pubs = [self.rig.joint_pub]
        self.spin_until(
            lambda: all(p.get_subscription_count() > 0 for p in pubs)
            and self.probe.drive_pub.get_subscription_count() > 0
        )
        for n in self.nodes:   # every node's subscriptions matched with the rig's publishers
            for sub in n.subscriptions:
                topic = sub.topic_name
                self.spin_until(
                    lambda t=topic: self.rig.count_publishers(t) + self.probe.count_publishers(t)
                    == 0
                    or n.count_publishers(t) > 0
                )
            for (
                pub
            ) in n.publishers:  # and the rig's subscriptions matched with the node's commands
                if self.rig.count_subscribers(pub.topic_name) > 0:
                    self.spin_until(lambda p=pub: p.get_subscription_count() > 0)

    # --- results --------------------------------------------------------------------------
    def record(self) -> Record:
        raw = self.probe.raw
        t, position, velocity, effort = joint_arrays(raw['joint_states'])
        desired = joint_arrays(raw['reference_state'])[1]

        def joint(a, j):   # column j (0 carriage, 1 drive); empty when nothing came
            return a[:, j] if a.shape[0] else np.zeros(0)
        return Record(
            t,
            joint(position, 0),
            joint(velocity, 0),
            joint(effort, 0),
            joint(position, 1),
            joint(velocity, 1),
            joint(effort, 1),
            float64s(raw['acceleration']),
            float64s(raw['friction_force']),
            list(self.probe.diagnostics),
            float64s(raw['effort_command']),
            float64s(raw['tracking_error']),
            joint(desired, 0),
            float64s(raw['friction_compensation']),
        )

    def add(self, node: Node) -> None:
        """Start one more node beside the others (a process started later); closed with them."""
        self.executor.add_node(node)
        self.nodes.append(node)

    def stop(self, node: Node) -> None:
        """
        Destroy one of the nodes while the others go on (its process ending).

        The others move to a fresh executor: the old one may still hold the node's callbacks made
        ready in its last wait, and would run them on the destroyed node.
        """
        self.nodes.remove(node)
        if node is self.controller:
            self.controller = None
        old, self.executor = self.executor, make_executor(self.executor_kind, self.context)
        for n in (self.rig, self.probe, *self.nodes):
            old.remove_node(n)
            self.executor.add_node(n)
        old.remove_node(node)
        old.shutdown()
        node.destroy_node()

    def close(self) -> None:
        self.executor.shutdown()
        for n in (self.rig, self.probe, *self.nodes):
            n.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> 'Harness':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
