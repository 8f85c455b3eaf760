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
the user's inputs. Used by the tests, the demo and the benchmarks.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray

from ..ros.controller_node import ControllerNode
from ..ros.rig_clocking import Lockstep
from ..ros.rig_node import RigNode
from ..ros.runner import make_executor

RUN_PIECE = 2.0   # s of rig time the harness runs between two deliveries of every message
PROBE_QOS = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)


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


class Probe(Node):
    """Collects the rig's topics and publishes the user's inputs."""

    def __init__(self, context: Context):
        super().__init__('harness_probe', context=context,
                         parameter_overrides=[Parameter('use_sim_time', value=True)])
        self.joints: list[JointState] = []
        self.accel: list[float] = []
        self.friction: list[float] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.commands: list[float] = []
        self.errors: list[float] = []
        self.desired: list[float] = []
        self.compensation: list[float] = []
        self.stick_slip: list[Float64MultiArray] = []   # the rig's live stick-slip monitor
        self.create_subscription(JointState, 'joint_states', self.joints.append, PROBE_QOS)
        self.create_subscription(
            Float64, 'acceleration', lambda m: self.accel.append(m.data), PROBE_QOS
        )
        self.create_subscription(
            Float64, 'friction_force', lambda m: self.friction.append(m.data), PROBE_QOS
        )
        self.create_subscription(
            DiagnosticArray, 'diagnostics', self.diagnostics.append, PROBE_QOS
        )
        self.create_subscription(
            Float64, 'effort_command', lambda m: self.commands.append(m.data), PROBE_QOS
        )
        self.create_subscription(
            Float64, 'tracking_error', lambda m: self.errors.append(m.data), PROBE_QOS
        )
        self.create_subscription(
            JointState, 'reference_state', lambda m: self.desired.append(m.position[0]), PROBE_QOS
        )
        self.create_subscription(
            Float64, 'friction_compensation', lambda m: self.compensation.append(m.data), PROBE_QOS
        )
        self.create_subscription(
            Float64MultiArray, 'stick_slip', self.stick_slip.append, PROBE_QOS
        )
        self.drive_pub = self.create_publisher(Float64, 'drive_velocity', PROBE_QOS)
        self.reference_pub = self.create_publisher(Float64, 'reference', PROBE_QOS)
        self._effort_pub = None

    def effort_pub(self):
        # created on demand: an effort publisher makes the lockstep rig wait for commands
        if self._effort_pub is None:
            self._effort_pub = self.create_publisher(Float64, 'effort_command', PROBE_QOS)
        return self._effort_pub


class PausingLockstep(Lockstep):
    """
    Lockstep that starts when the harness says and pauses once the rig time reaches ``run_until``.

    No rests while free-running: the harness's nodes share one process and one participant, with no
    discovery to keep up with (and with rests, the EventsExecutor here grew slower with every
    second of run: 1 s of rig time took 13 s after 20 s of runs, against 0.5 s without them).
    """

    AUTOSTART = None
    REST = None

    def __init__(self, node, cfg):
        super().__init__(node, cfg)
        self.run_until = float('inf')   # s of rig time
        self.paused = False

    def start(self) -> None:
        self.paused = False
        super().start()

    def may_step(self) -> bool:
        if self.sim.time >= self.run_until - 0.5 * self.sim.cfg.dt:
            self.paused = True
        return not self.paused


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
        rclpy.init(
            context=self.context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO
        )
        self.timeout = timeout
        self.rig = RigNode(lockstep=PausingLockstep, context=self.context,
                           parameter_overrides=overrides({**(rig or {}), 'lockstep': True}))
        self.lockstep: PausingLockstep = self.rig.clocking
        self.probe = Probe(self.context)
        self.nodes: list[Node] = []
        self.controller: ControllerNode | None = None
        if controller is not None:
            self.controller = ControllerNode(context=self.context, parameter_overrides=overrides(
                {**controller, 'use_sim_time': True}))
            self.nodes.append(self.controller)
        for make in nodes or []:
            self.nodes.append(make(context=self.context,
                                   parameter_overrides=[Parameter('use_sim_time', value=True)]))
        self.executor = make_executor(executor, self.context)
        for n in (self.rig, self.probe, *self.nodes):
            self.executor.add_node(n)
        self.started = False

    # --- inputs ---------------------------------------------------------------------------
    def drive_velocity(self, v: float) -> None:
        """Set the drive speed (m/s); takes effect at the rig's next sample."""
        self.probe.drive_pub.publish(Float64(data=float(v)))
        self.spin_until(lambda: self.rig.drive_speed == float(v) or np.isnan(v))

    def effort(self, u: float) -> None:
        """Publish one effort_command (N) from the probe."""
        self.probe.effort_pub().publish(Float64(data=float(u)))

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

    def set_parameters(self, node: str, values: dict[str, Any]) -> list:
        """
        Set parameters of ``node`` through its parameter services, as ``ros2 param set`` does.

        Returns the SetParametersResult of each (``successful``, ``reason``).
        """
        client = AsyncParameterClient(self.probe, node)
        self.spin_until(lambda: client.services_are_ready())
        future = client.set_parameters([Parameter(k, value=v) for k, v in values.items()])
        self.spin_until(future.done)
        return list(future.result().results)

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
        deadline = time.monotonic() + self.timeout + seconds * 100
        while not self.lockstep.paused:
            self.executor.spin_once(timeout_sec=0.1)
            if time.monotonic() > deadline:
                raise TimeoutError(f'harness: sim time stuck at {self.time:.4f} s')
        n, friction = self.rig.samples, self.rig.friction_sent
        aux = self.controller.aux_sent if self.controller is not None else 0
        self.spin_until(
            lambda: len(self.probe.joints) >= n
            and len(self.probe.accel) >= n
            and len(self.probe.friction) >= friction
            and len(self.probe.errors) >= aux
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
        js = self.probe.joints
        n = len(js)
        arr = np.empty((n, 6))
        t = np.empty(n)
        for i, m in enumerate(js):
            t[i] = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
            arr[i, :2] = m.position
            arr[i, 2:4] = m.velocity
            arr[i, 4:6] = m.effort
        return Record(
            t,
            arr[:, 0],
            arr[:, 2],
            arr[:, 4],
            arr[:, 1],
            arr[:, 3],
            arr[:, 5],
            np.array(self.probe.accel),
            np.array(self.probe.friction),
            list(self.probe.diagnostics),
            np.array(self.probe.commands),
            np.array(self.probe.errors),
            np.array(self.probe.desired),
            np.array(self.probe.compensation),
        )

    def close(self) -> None:
        self.executor.shutdown()
        for n in (self.rig, self.probe, *self.nodes):
            n.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> 'Harness':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
