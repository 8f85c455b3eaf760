"""
rig_node: the rig driver, on the backend ``backend`` names (:mod:`stickslip_ros.backends`).

Publishes ``joint_states`` (joints ``carriage`` and ``drive``), ``acceleration``,
``friction_force`` (sim truth, ``sim`` only), ``diagnostics`` and ``stick_slip`` (the live
stick-slip monitor against the theory, :mod:`.stick_slip_watch`); takes
``effort_command`` (N) and ``drive_velocity`` (m/s), limited by the actuator
guard (saturation, travel limits, command timeout, emergency stop) before they
reach the actuator. One commander drives it: while more than one node publishes
``effort_command`` none of their forces reaches the actuator (zero force) and
``diagnostics`` says ERROR with the nodes' names, until one remains (in one
process the fed controller keeps the actuator and the others are refused and
named the same way). How the rig is sampled (lockstep, real time, a hardware
backend's clock) is :mod:`.rig_clocking`. A backend that cannot start
(library, device or port missing) ends the node with exit code 2 and the reason.
"""

from __future__ import annotations

import math
import sys

from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from ..backends import BackendError, backend_class, builtin_prefixes
from ..model import jit
from ..model.safety import ERROR
from ..rig.config import RigConfig
from ..rig.sample import Sample
from .common import (
    RELIABLE, SAMPLES, Diagnostics, imu, joint_states, publish_heard, publishers_of
)
from .deadline_loop import raise_process_priority
from .loop_timing import ANSWERING
from .parameters import ConfigError, ParameterBinding
from .rig_clocking import Hardware, Lockstep, RealTime
from .runner import run
from .stick_slip_watch import StickSlipWatch

OWNERSHIP_PERIOD = 0.1   # s of wall time between two looks at who publishes effort_command


class RigNode(Node):
    """
    The rig driver node ``rig``.

    ``lockstep`` is the class that clocks it when the ``lockstep`` parameter is set.
    """

    def __init__(self, lockstep: type[Lockstep] = Lockstep, **kwargs):
        super().__init__('rig', **kwargs)
        self.params = ParameterBinding(self, RigConfig(), self._apply)
        cfg = self.params.config
        self.backend_params = None
        try:
            cls = backend_class(cfg.backend)
            if cls is not None and cls.PARAMS is not None:
                self.backend_params = ParameterBinding(
                    self, cls.PARAMS(), self._apply_backend, cls.PREFIX
                )
            backend = None
            if cls is not None:
                backend = cls(cfg, self.backend_params.config) if self.backend_params else cls(cfg)
                backend.open()
        except BackendError as e:
            raise ConfigError(str(e)) from None
        self.hardware = cls is not None
        self.drive_speed = 0.0
        self.samples = 0
        self.friction_sent = 0   # friction_force messages published (one per decimation, if heard)
        # in one process (stickslip_bringup, real time): each sample handed to the controller in
        # the sampling thread, its force handed back, as ros2_control updates between read and
        # write; rig time (s) of the last force handed back
        self.consumers: list = []
        self.unfed: list = []
        self.fed_answer = -math.inf
        # a history of a second of samples: a late timer tick publishes the periods it caught up in
        # one burst (up to RealTime.MAX_CATCH_UP), and a reliable reader that lags must not lose
        # them
        self.joint_pub = self.create_publisher(JointState, 'joint_states', SAMPLES)
        self.accel_pub = self.create_publisher(Float64, 'acceleration', SAMPLES)
        self.imu_pub = self.create_publisher(Imu, 'imu', SAMPLES)
        self.imu_msg, self.joint_msg = Imu(), JointState(name=['carriage', 'drive'])  # refilled
        self.accel_msg = Float64()
        self.friction_pub = self.create_publisher(Float64, 'friction_force', SAMPLES)
        self.diagnostics = Diagnostics(self, 'rig: actuator', hardware_id=cfg.backend)
        self.stick_slip = StickSlipWatch(self, 'rig')
        self._watch(cfg, self.drive_speed)
        if cfg.lockstep:   # the rig is the clock: its own time is the simulated one
            self.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])
            self.clocking = lockstep(self, cfg)
        elif self.hardware:
            self.clocking = Hardware(self, cfg, backend)
        else:
            self.clocking = RealTime(self, cfg)
        # a publisher matched or gone: who publishes is looked at once (and every
        # OWNERSHIP_PERIOD, for the names the graph learns later)
        self.effort_sub = self.create_subscription(
            Float64, 'effort_command', self._on_effort, RELIABLE,
            event_callbacks=SubscriptionEventCallbacks(matched=self._on_matched))
        self.create_subscription(Float64, 'drive_velocity', self._on_drive_velocity, RELIABLE)
        # another publisher on effort_command: what the graph says of it (ERROR), {} while one
        self.ownership: dict = {}
        self.create_timer(
            OWNERSHIP_PERIOD, self._check_ownership, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        self.create_service(Trigger, '~/emergency_stop', self._on_estop)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.scheduling = 'normal'   # the process's other threads (raise_priority)
        self.clocking.begin()   # last: a sampling thread calls back into the whole node
        timing = (
            'lockstep'
            if cfg.lockstep
            else 'real time' if self.hardware else f'real time ({cfg.loop} loop)'
        )
        self.get_logger().info(
            f'rig ready: backend {cfg.backend}, {cfg.rate_hz:g} Hz, {timing}, actuator on '
            f'{cfg.actuator}, drive {cfg.drive.mode}'
            + (f'; plant: {jit.STATUS}' if cfg.backend == 'sim' else '')
        )

    def _watch(self, cfg: RigConfig, drive_speed: float) -> None:
        """
        Set the stick-slip monitor's prediction for the rig's parameters.

        And for the drive speed (m/s).
        """
        self.stick_slip.configure(
            cfg.friction, cfg.belt, cfg.carriage.mass, cfg.drive.mode == 'velocity', drive_speed
        )

    # --- parameters, commands, services -------------------------------------------------
    # each holds the clocking's lock: a sampling thread sees a change before a sample or after it
    def _apply(self, cfg: RigConfig) -> None:
        with self.clocking.lock:
            self.clocking.configure(cfg)
            self._watch(cfg, self.drive_speed)

    def _apply_backend(self, params) -> None:
        with self.clocking.lock:
            self.clocking.configure(self.params.config, params)

    def _on_effort(self, msg: Float64) -> None:
        with self.clocking.lock:
            # a controller in this process answers the samples: this is its echo (or a rival's)
            if self.feeding():
                return
        # two commanders: neither's force reaches the actuator (the matched count costs 1 us a
        # command; the names come from the graph at a low rate, _check_ownership)
        self.take_effort(msg.data if self.commanders() <= 1 else 0.0, fed=False)

    def _on_matched(self, _status) -> None:
        """Tell the clocking an effort_command publisher came or went; look who is there."""
        with self.clocking.lock:
            self.clocking.commanders_changed()
        self._check_ownership()

    def feeding(self) -> bool:
        """Whether a controller in this process answered within the last ``ANSWERING`` periods."""
        return self.clocking.now() - self.fed_answer < ANSWERING * self.params.config.dt

    def _check_ownership(self) -> None:
        """
        Say (ERROR, with their names) when more than one node publishes effort_command.

        And when one remains. Every ``OWNERSHIP_PERIOD``: a graph query is too dear for every
        sample, and the force is zeroed per command meanwhile (:meth:`_on_effort`).
        """
        n = self.commanders()
        if n > 1:
            names = publishers_of(self, 'effort_command')
            consequence = (
                'the topic is refused, the controller in this process keeps the actuator'
                if self.feeding() else 'zero force until one remains'
            )
            why = f'{n} publishers on effort_command ({", ".join(names)}): {consequence}'
            if self.ownership.get('ownership', (ERROR, ''))[1] != why:
                self.ownership = {'ownership': (ERROR, why)}
                self.get_logger().error(why)
                self.publish_diagnostics(force=True)
        elif self.ownership:
            self.ownership = {}
            self.get_logger().info(
                'one publisher on effort_command now: its commands reach the actuator again'
                if n else 'no publisher on effort_command now')
            self.publish_diagnostics(force=True)

    def take_effort(self, effort: float, fed: bool = True) -> None:
        """
        Hand the actuator a force (N), through the guard; from the sampling thread when ``fed``.

        While forces come fed (within the last ``ANSWERING`` periods), ``effort_command`` from
        the topic is not taken: the in-process controller owns the actuator. When it stops
        answering (disabled, so that the identification commands), the topic is taken again.
        """
        with self.clocking.lock:
            now = self.clocking.now()
            accepted = self.clocking.guard.accept(effort, now)
            self.clocking.command()
            if fed:
                self.fed_answer = now
        if not accepted:
            self.get_logger().error(
                f'non-finite effort_command {effort} refused; holding zero force',
                throttle_duration_sec=1.0,
            )

    def feed_to(self, consumer) -> None:
        """
        Hand every sample to ``consumer(joint_states, acceleration)`` on the sampling thread.

        Once the tick's samples are out; it answers through :meth:`take_effort`. The sample
        still goes out on the topics. Not in lockstep, where the step waits for the topic.
        """
        if self.params.config.lockstep:
            raise ValueError('a lockstep rig is stepped by effort_command on the topic')
        self.consumers.append(consumer)

    def stop_feeding(self, consumer) -> None:
        """Hand ``consumer`` no more samples (from between two ticks on)."""
        with self.clocking.lock:
            if consumer in self.consumers:
                self.consumers.remove(consumer)

    def feed(self) -> None:
        """Hand the samples published since the last call to the consumers, oldest first."""
        if not self.unfed:   # nobody fed (two processes, hardware): nothing to do at each tick
            return
        unfed, self.unfed = self.unfed, []
        for msg, acceleration in unfed:
            for consumer in self.consumers:
                consumer(msg, acceleration)

    def _on_drive_velocity(self, msg: Float64) -> None:
        with self.clocking.lock:
            self.drive_speed = msg.data
            self.clocking.drive_changed()
            self._watch(self.params.config, msg.data)

    def _on_estop(self, request, response):
        with self.clocking.lock:
            self.clocking.guard.emergency_stop()
            self.clocking.estop()
        response.success, response.message = (
            True,
            'emergency stop latched: zero force, drive stopped',
        )
        self.get_logger().warn(response.message)
        self.publish_diagnostics(force=True)
        return response

    def _on_reset(self, request, response):
        with self.clocking.lock:
            self.drive_speed = 0.0
            response.success, response.message = True, self.clocking.reset()
            self._watch(self.params.config, 0.0)
        self.get_logger().info(response.message)
        return response

    def raise_priority(self) -> None:
        """
        Ask for one below ``loop_priority`` for the process's other threads, in real time.

        Its executable does, with the sampling thread (``loop: thread``, the highest) or a
        hardware backend. The executor's thread and the middleware's take the commands, and they
        share the interpreter lock with the sampling thread: preempted by a controller at a
        real-time priority while they held it, they held up the sampling thread (8 % of the
        cycles missed, 0.5 % with them raised). In lockstep the rig runs flat out and keeps
        normal priority.
        """
        cfg = self.params.config
        if self.hardware or (not cfg.lockstep and cfg.loop == 'thread'):
            self.scheduling = raise_process_priority(max(cfg.loop_priority - 1, 0))
            self.get_logger().info(f'scheduling: {self.scheduling}')

    def destroy_node(self):
        self.clocking.close()
        # the samples still on their way reach every reader before the writers go (a recorder
        # beside the rig had lacked the last one the rig sent, heard by another subscriber)
        for pub in (self.joint_pub, self.accel_pub, self.imu_pub):
            pub.wait_for_all_acked(Duration(seconds=0.2))
        return super().destroy_node()

    # --- output -------------------------------------------------------------------------
    def idle_parameter(self, name: str) -> bool:
        """
        Return a parameter of a built-in backend other than the one in use.

        The shipped rig.yaml has them all.
        """
        return name.split('.')[0] in builtin_prefixes()

    def commanders(self) -> int:
        """
        Return how many ``effort_command`` publishers reach the rig.

        Those its subscription has matched: a commander whose QoS it cannot take sends nothing
        (and counting them in the graph, name expansion and all, cost 3 % of a lockstep step).
        """
        return self.effort_sub.get_publisher_count()

    def listening(self) -> bool:
        """
        Whether every commander's node subscribes joint_states, every such subscriber matched.

        A lockstep rig waits on a commander only once it will hear the sample (graph queries:
        asked while a commander comes into the loop, not per sample).
        """
        def nodes(infos):
            return {(i.node_name, i.node_namespace) for i in infos}
        subscribers = self.get_subscriptions_info_by_topic(self.joint_pub.topic_name)
        return (nodes(self.get_publishers_info_by_topic(self.effort_sub.topic_name))
                <= nodes(subscribers)
                and self.joint_pub.get_subscription_count() >= len(subscribers))

    def republish(self) -> None:
        """Send the last sample again, as it was (lockstep: one a new commander may have lost)."""
        self.accel_pub.publish(self.accel_msg)
        self.joint_pub.publish(self.joint_msg)

    def publish_sample(self, s: Sample, t) -> None:
        """Publish one sample stamped ``t``; diagnostics when due."""
        # acceleration first: a controller stepping on joint_states then has this sample's reading
        self.accel_msg.data = s.acceleration
        self.accel_pub.publish(self.accel_msg)
        publish_heard(self.imu_pub, lambda: imu(
            s, t, self.params.config.sensor.acceleration_noise, self.imu_msg))
        # a fed consumer keeps the message until the tick's samples are out: a new one each then
        msg = joint_states(s, t, None if self.consumers else self.joint_msg)
        self.joint_pub.publish(msg)
        if self.consumers:
            self.unfed.append((msg, s.acceleration))
        if (
            not self.hardware
            and (self.samples - 1) % self.params.config.publish_decimation == 0
            and publish_heard(self.friction_pub, lambda: Float64(data=s.friction))
        ):
            self.friction_sent += 1
        now = self.clocking.now()
        self.stick_slip.update(now, s.position, s.velocity)
        self.stick_slip.publish(now, t)
        self.publish_diagnostics()

    def publish_diagnostics(self, force: bool = False) -> None:
        c = self.clocking
        with c.lock:
            t = c.now()
            cond = {**c.guard.conditions, **c.faults(), **self.ownership}
            if not force and not self.diagnostics.due(t, cond):
                return
            values = {'applied_effort_N': f'{c.applied:.6g}', 'position_m': f'{c.position:.9f}',
                      'samples': str(self.samples), 'rejected_commands': str(c.guard.rejected)}
            if c.timing is not None:
                values.update(c.timing.summary(), sampling=c.scheduling(),
                              scheduling=self.scheduling)
            self.diagnostics.publish(t, c.header(), cond, values)


def main(args=None) -> int:
    return run(RigNode, 'rig_node', args)


if __name__ == '__main__':
    sys.exit(main())
