"""
controller_node: position and autovibration control of the rig, one step per ``joint_states``.

Subscribes ``joint_states`` (joint ``carriage``; ``drive`` for its speed) and
``acceleration`` with sensor-data QoS, ``reference`` (target carriage
position, m; the same target re-sent changes nothing) and ``joint_trajectory``
(trajectory_msgs/JointTrajectory for the joint ``carriage``: timed points,
followed as joint_trajectory_controller does, the last one held; refused whole,
with the reason on ``diagnostics``, when they do not fit). Publishes
``effort_command`` (N), ``reference_state`` (joint
``carriage``: desired position m, velocity m/s, and desired acceleration m/s^2
in the effort field, as JointState has no acceleration), ``tracking_error``
(m), ``friction_compensation`` (N) and ``diagnostics``. The law is
:class:`stickslip_ros.control.controller.Controller`; every gain and the mode are
parameters, changeable at runtime.

With ``enabled`` false it publishes no force at all (the identification
node owns the actuator then) and starts a new profile from where the
carriage is when enabled again.

A mode must fit the rig (:func:`~stickslip_ros.control.controller.plant_mismatch`):
the rig's ``actuator`` and ``drive.mode`` are read from ``rig_node`` and
followed on ``/parameter_events``; a ``mode`` set that does not fit them is
refused with the reason, and a rig changed under the running law, or a
starting mode that does not fit, makes the controller hold (zero force, ERROR)
until they fit again.

One commander per actuator: it has an ``effort_command`` publisher only while
it holds the actuator. Enabled, it takes the actuator when no other node
publishes ``effort_command`` (asked of the graph every ``LOOK_PERIOD``),
and until then stays silent with an ERROR naming the holder; disabled, it
gives its publisher up. Another process is seen only once the middleware has
discovered it, so a controller started beside another listens first: it takes
the actuator once its rig has been in the graph for ``claim_grace`` s with no
other publisher, and commands zero force until a look ``CONFIRM_AFTER``
later, with the rig's subscription matched, still finds none. Two that took it
in the same instant find each other standing still, and both give way and listen
again for a random share of the grace: the first to take it then holds it.

Safety: a non-finite position makes the force zero; a non-finite speed or
acceleration is replaced (position difference, zero) and reported; no
``joint_states`` for ``measurement_timeout`` (ROS time) publishes zero force
and an ERROR; when samples return, a new profile starts from where the
carriage is found to the last reference.

Clocks: beside a lockstep rig a node on wall time would find every sample decades old;
started without ``use_sim_time`` it follows the rig's ``/clock`` from its first sample and says
so (:class:`~.common.ClockFollower`).
"""

from __future__ import annotations

import math
import random
import sys
import threading
import time

import numpy as np

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rcl_interfaces.msg import ParameterEvent
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import qos_profile_parameter_events, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory

from ..control.commissioning import two_mass_concerns
from ..control.controller import Controller, ControllerConfig, plant_mismatch
from ..control.trajectory import Points
from ..model.measurement import Measurement
from ..model.safety import ERROR, OK, WARN
from .common import (
    RELIABLE, SAMPLES, Asked, ClockFollower, Diagnostics, desired_state, passed, publish_heard,
    publishers_of, ros_time, seconds
)
from .deadline_loop import lower_process_priority, raise_process_priority
from .parameters import ParameterBinding
from .runner import run
from .stick_slip_watch import StickSlipWatch

WATCHDOG_PERIOD = 0.02     # s (ROS time) between measurement-timeout checks
# s of wall time between two looks at who publishes effort_command: a graph query (tens of us),
# often enough that one started beside another names it soon after discovery has shown it
LOOK_PERIOD = 0.05
CONFIRM_AFTER = 0.2   # s of wall time after taking the actuator that a look must find it alone
# the laws that hold until the rig's parameters came: each fits one actuator only
FITTED_MODES = ('two_mass', 'active_damping')
HELD_ERROR = 0.4    # s of wall time after enabled is set that another node holding it is a WARN
RIG_LOOK = 0.01     # s of wall time between two looks for rig_node's parameter services
RIG_SILENT = 2.0    # s of wall time after which a rig that has not answered is said (WARN)
FROZEN_SAMPLES = 50   # samples without a new acceleration reading that make it gone, or frozen
# m: the span of position readings over those samples that says the carriage moved meanwhile (two
# counts of the 5 um transducer: a standing carriage's reading dithers by one at most)
FROZEN_MOTION = 1e-5


class ControllerNode(Node):
    """The controller node ``controller``."""

    def __init__(self, **kwargs):
        super().__init__('controller', **kwargs)
        # the control step runs on the rig's sampling thread when fed in one process
        # (take_samples_from), the parameters and the other inputs on the executor's
        self.lock = threading.RLock()
        self.answer = None   # fed: hands each sample's force to the rig, N
        self.feeder = None   # fed: the rig that feeds it
        # the rig's (actuator, drive.mode) once read from rig_node, and why the mode does not fit
        self.rig_plant: tuple[str, str] | None = None
        self.mismatch = ''
        self.rig_client: tuple[str, AsyncParameterClient] | None = None   # (its node, client)
        self.rig_reading: Asked | None = None   # the parameter-service request in flight
        self.next_rig_look = 0.0  # monotonic s from which the rig's services may be looked for
        self.born = time.monotonic()
        self.params = ParameterBinding(self, ControllerConfig(), self._apply, refuse=self._refuse)
        cfg = self.params.config
        self.controller = Controller(cfg)
        # one message per sample each, a second of history: a recorder that lags loses none; the
        # actuator's publisher only while this node holds it (_claim)
        self.effort_pub = None
        # monotonic s from which it may take the actuator (None: the rig not found yet)
        self.listen_until: float | None = None
        self.taken_at = -math.inf   # monotonic s the publisher was made
        self.confirmed = False      # a look after taking it found no other: forces may go out
        self.enabled = cfg.enabled
        self.enabled_at = -math.inf   # monotonic s enabled by a parameter (a handover back)
        self.effort_msg = Float64()
        self.state_pub = self.create_publisher(JointState, 'reference_state', SAMPLES)
        self.state_msg = JointState(name=['carriage'])   # filled again at each step, under lock
        self.error_pub = self.create_publisher(Float64, 'tracking_error', SAMPLES)
        self.comp_pub = self.create_publisher(Float64, 'friction_compensation', SAMPLES)
        self.diagnostics = Diagnostics(self, 'controller')
        # the rig publishes stick_slip
        self.stick_slip = StickSlipWatch(self, 'controller', topic=False)
        self.drive_speed = 0.0       # m/s, the last drive_velocity command
        self.auto_from: str | None = None   # the mode active_damping.auto switched away from
        self.sample_subscriptions = [
            self.create_subscription(
                Float64, 'acceleration', self._on_acceleration, qos_profile_sensor_data
            ),
            self.create_subscription(
                JointState, 'joint_states', self._on_joint_states, qos_profile_sensor_data
            ),
        ]
        # joint_trajectory before reference: the graph announces endpoints in the order they are
        # made, so that one who sees reference sees both (the contract check stops at reference)
        self.create_subscription(
            JointTrajectory, 'joint_trajectory', self._on_joint_trajectory, RELIABLE
        )
        self.create_subscription(Float64, 'reference', self._on_reference, RELIABLE)
        self.create_subscription(Float64, 'drive_velocity', self._on_drive_velocity, RELIABLE)
        self.create_timer(WATCHDOG_PERIOD, self._watchdog)
        self.create_timer(
            LOOK_PERIOD, self._look, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        self.create_subscription(ParameterEvent, '/parameter_events', self._on_parameter_event,
                                 qos_profile_parameter_events)
        self.acceleration = 0.0
        self.acceleration_came = False       # an acceleration reading came since the last sample
        self.acceleration_new = False        # one that differs from the reading before
        self.acceleration_missing = 0        # samples in a row with no reading
        # samples in a row with the same reading, and the span of positions (m) over them
        self.acceleration_same = 0
        self.same_span = (math.inf, -math.inf)
        self.clock = ClockFollower(self)
        self.last_position: float | None = None
        self.last_stamp: float | None = None
        self.last_seen: float | None = None   # ROS time of the last joint_states, s
        self.waiting_since: float | None = None   # ROS time it began to wait for the first one
        self.sample_stamp: float | None = None   # its stamp, s
        self.holding = True  # the next valid sample starts the trajectory where it is
        self.timed_out = False
        self.reference: float | None = None   # the target followed, m (a trajectory's last point)
        self.trajectories = 0   # joint_trajectory messages handled (followed or refused)
        self.refused = ''       # why the last one was refused ('' when it is followed)
        self.references = 0     # reference messages handled (followed, re-sent or refused)
        self.steps = 0
        self.aux_sent = 0   # tracking_error messages published (one per decimation, if heard)
        self.commands_sent = 0   # effort_command published
        self.effort = 0.0
        self.error = 0.0
        self.conditions: dict[str, tuple[int, str]] = {}
        self.scheduling = 'normal (a node in the process of another program)'
        self.get_logger().info(f'controller ready: mode {cfg.mode}, {cfg.rate_hz:g} Hz, '
                               f'effort limit {cfg.effort_limit:g} N')
        self._check_commissioning(cfg)
        self._claim()

    def _look(self) -> None:
        """Who holds the actuator, and what the rig is, at a low rate on the steady clock."""
        self._claim()
        self._read_rig()

    def _rig_name(self) -> str:
        """Return the fully qualified name of ``rig_node``."""
        name = self.params.config.rig_node
        return name if name.startswith('/') else f'{self.get_namespace().rstrip("/")}/{name}'

    def _read_rig(self) -> None:
        """Ask ``rig_node`` for its actuator and drive.mode once its services are there."""
        cfg = self.params.config
        if not cfg.rig_node or self.rig_plant is not None:
            return
        if (cfg.mode in FITTED_MODES and 'plant' not in self.conditions
                and time.monotonic() - self.born > RIG_SILENT):
            why = (f'{self._rig_name()} has not said its actuator and drive.mode: {cfg.mode} '
                   "holds until it does (name the rig in rig_node, or '' not to check)")
            self._flag('plant', WARN, why)
            self.get_logger().warning(why)
        if self.rig_reading is None:
            if time.monotonic() < self.next_rig_look:   # a graph query: not on every sample
                return
            self.next_rig_look = time.monotonic() + RIG_LOOK
            name = self._rig_name()
            if self.rig_client is None or self.rig_client[0] != name:
                self.rig_client = (name, AsyncParameterClient(self, name))
            client = self.rig_client[1]
            if client.services_are_ready():
                self.rig_reading = Asked(lambda: client.get_parameters(['actuator', 'drive.mode']))
        elif self.rig_reading.done():   # answered, or asked again at the next look
            reply, self.rig_reading = self.rig_reading.answer(), None
            values = [parameter_value_to_python(v) for v in reply.values] if reply else []
            if len(values) == 2 and all(isinstance(v, str) for v in values):
                self._rig_is(*values)

    def _on_parameter_event(self, msg: ParameterEvent) -> None:
        """Follow the rig's actuator and drive.mode as they change."""
        if self.rig_plant is None or msg.node != self._rig_name():
            return
        plant = dict(zip(('actuator', 'drive.mode'), self.rig_plant))
        for p in (*msg.new_parameters, *msg.changed_parameters):
            if p.name in plant:
                plant[p.name] = parameter_value_to_python(p.value)
        if tuple(plant.values()) != self.rig_plant:
            self._rig_is(*plant.values())

    def _rig_is(self, actuator: str, drive_mode: str) -> None:
        with self.lock:
            self.rig_plant = (actuator, drive_mode)
            self._check_plant()

    def _refuse(self, old: ControllerConfig, new: ControllerConfig) -> str:
        """Refuse a new mode that does not fit the rig, once the rig is known."""
        if self.rig_plant is None or new.mode == old.mode:
            return ''
        return plant_mismatch(new.mode, *self.rig_plant)

    def _check_plant(self) -> None:
        """Hold (ERROR) while the mode does not fit the rig, and say when it fits again."""
        cfg = self.params.config
        why = plant_mismatch(cfg.mode, *self.rig_plant) if self.rig_plant else ''
        if why == self.mismatch and (why or self.conditions.get('plant', (OK,))[0] != WARN):
            return
        self.mismatch = why
        if why:
            self._flag('plant', ERROR, f'{why}: holding, zero force')
            self.get_logger().error(f'{why}: holding, zero force')
        else:
            self.conditions.pop('plant', None)
            self.get_logger().info(f'mode {cfg.mode} fits the rig '
                                   f'(actuator {self.rig_plant[0]}, drive.mode '
                                   f'{self.rig_plant[1]})')
        self._publish_diagnostics(force=True)

    def _claim(self) -> None:
        """
        Take the actuator when enabled and nobody else publishes effort_command; give it up.

        Disabled: the publisher goes (the identification node's handover). Enabled without it: the
        graph is asked who publishes the topic; anyone else holds the actuator, and this node
        stays silent, with an ERROR naming them (a WARN for the first ``HELD_ERROR`` after
        ``enabled`` was set: a handover coming back, the other's publisher still going). Enabled
        with it: another publisher that appeared meanwhile is an ERROR, the rig applies zero force
        until one remains.
        """
        with self.lock:
            if not self.params.config.enabled:
                if self.effort_pub is not None:
                    self.destroy_publisher(self.effort_pub)
                    self.effort_pub = None
                self.conditions.pop('actuator', None)
                return
            mine = self.effort_pub is not None
            me = (self.get_name(), self.get_namespace())
            others = publishers_of(self, 'effort_command', but=me if mine else None)
            if not others:
                if self.conditions.pop('actuator', None) is not None:
                    self.get_logger().info('the only publisher on effort_command now')
                    self._publish_diagnostics(force=True)
                if not mine and (self.answer is not None or self._listened()):
                    self._take()
                elif mine and not self.confirmed:
                    self._confirm(time.monotonic() - self.taken_at >= CONFIRM_AFTER
                                  and self.effort_pub.get_subscription_count() > 0)
                return
            name = self.get_fully_qualified_name()
            if self.answer is not None:   # fed by the rig in this process: its actuator is ours
                if not mine:
                    self._take()
                level, why = ERROR, (f'{", ".join(others)} also publish effort_command: the rig '
                                     f'in this process takes only the forces of {name}')
            elif mine and not self.confirmed:   # taken in the same instant as another's
                self._give_way()
                level, why = ERROR, (f'{", ".join(others)} also publish effort_command: {name} '
                                     'took it in the same instant, gives way and listens again')
            elif mine:
                level, why = ERROR, (f'{", ".join(others)} also publish effort_command beside '
                                     f'{name}: the rig applies zero force until one stops')
            else:
                level = ERROR if time.monotonic() - self.enabled_at >= HELD_ERROR else WARN
                why = (f'the actuator is held by {", ".join(others)} (effort_command): {name} '
                       'publishes no force until it is free')
            if self.conditions.get('actuator') != (level, why):
                self._flag('actuator', level, why)
                if level == ERROR:   # one call site per severity: rclpy insists
                    self.get_logger().error(why)
                else:
                    self.get_logger().warning(why)
                self._publish_diagnostics(force=True)

    def _listened(self) -> bool:
        """Whether the rig has been in the graph for ``claim_grace``: another would show by now."""
        grace = self.params.config.claim_grace
        if grace == 0.0:
            return True
        if self.listen_until is None:
            if not self.count_publishers(self.resolve_topic_name('joint_states')):
                return False
            self.listen_until = time.monotonic() + grace
        return time.monotonic() >= self.listen_until

    def _give_way(self) -> None:
        """
        Give the publisher up before any force went out; listen again, a random share of the grace.

        Two controllers that took the actuator in the same instant both give way; the one whose
        wait ends first takes it, and the other, whose graph has the first by then, finds it held.
        """
        self.destroy_publisher(self.effort_pub)
        self.effort_pub = None
        self.listen_until = time.monotonic() + random.uniform(0.0, self.params.config.claim_grace)

    def _take(self) -> None:
        """
        Create the actuator's publisher; the next sample starts from where the carriage is.

        In one process (fed, or no grace) its forces go out at once; otherwise zero until a look
        confirms it is the only one (:meth:`_claim`).
        """
        # said first: the line's stamp is before anyone can see the publisher
        self.get_logger().info('took the actuator: an effort_command publisher')
        self.effort_pub = self.create_publisher(Float64, 'effort_command', SAMPLES)
        self.taken_at = time.monotonic()
        self.confirmed = False
        self._confirm(self.answer is not None or self.params.config.claim_grace == 0.0)
        self.holding = True

    @property
    def commanding(self) -> bool:
        """Whether its forces go out: it holds the actuator, and a look found it alone."""
        return self.effort_pub is not None and self.confirmed

    def _confirm(self, alone: bool) -> None:
        """Let forces go out once the actuator is known to be this node's alone; say so."""
        if alone and not self.confirmed:
            self.confirmed = True
            self.get_logger().info('commanding the actuator: no other effort_command publisher')
            self._publish_diagnostics(force=True)

    def take_samples_from(self, rig) -> None:
        """
        Step on the samples ``rig`` (a :class:`~.rig_node.RigNode` in this process) hands over.

        On its sampling thread, the force handed straight back: no topic between sample and
        command (ros2_control's read, update, write). The samples and commands still go out on
        their topics; the node no longer subscribes to ``joint_states`` and ``acceleration``.
        """
        for sub in self.sample_subscriptions:
            self.destroy_subscription(sub)
        self.sample_subscriptions = []
        self.answer, self.feeder = rig.take_effort, rig
        rig.feed_to(self.on_sample)
        self._claim()   # the rig's own controller holds its actuator, whoever else publishes

    def raise_priority(self) -> None:
        """
        Ask for ``loop_priority`` for the whole process, in real time (its executable does).

        A sample waits for the middleware's threads as much as for the executor's. Under
        use_sim_time (lockstep) the outcome does not depend on timing, and a process that runs
        flat out there at a real-time priority would only take the CPU from the others.
        """
        if self.get_parameter('use_sim_time').value:
            self.scheduling = 'normal (use_sim_time)'
        else:
            self.scheduling = raise_process_priority(self.params.config.loop_priority)
        self.get_logger().info(f'scheduling: {self.scheduling}')

    def destroy_node(self):
        if self.feeder is not None:   # no sample may come to a node torn down
            self.feeder.stop_feeding(self.on_sample)
            self.feeder = None
        return super().destroy_node()

    def on_sample(self, msg: JointState, acceleration: float) -> None:
        """Step on one sample handed over in this process and hand the force back."""
        with self.lock:
            self._take_acceleration(acceleration)
            self._step(msg, self.answer)

    # --- parameters and inputs ----------------------------------------------------------
    def _apply(self, cfg: ControllerConfig) -> None:
        with self.lock:
            self.controller.configure(cfg)
            if cfg.enabled != self.enabled:
                self.enabled = cfg.enabled
                if cfg.enabled:
                    self.enabled_at = time.monotonic()
                self._claim()
            self._check_plant()
            self._watch(cfg)
            self._check_commissioning(cfg)
            # the user chose a mode meanwhile
            if self.auto_from is not None and cfg.mode != 'active_damping':
                self.auto_from = None

    def _check_commissioning(self, cfg: ControllerConfig) -> None:
        """
        Say (WARN, once per change) where two_mass's settings cannot serve its model's machine.

        :func:`~stickslip_ros.control.commissioning.two_mass_concerns`; other modes: nothing.
        """
        said = self.conditions.get('commissioning', (OK, ''))[1]
        concerns = '; '.join(two_mass_concerns(
            cfg.mass, cfg.two_mass.drive_mass, cfg.belt.stiffness, cfg.friction.static,
            cfg.two_mass.wind_max, cfg.two_mass.inner_bandwidth, cfg.effort_limit, cfg.dt)
        ) if cfg.mode == 'two_mass' else ''
        if not concerns:
            self.conditions.pop('commissioning', None)
        elif concerns != said:
            self._flag('commissioning', WARN, f'two_mass: {concerns}')
            self.get_logger().warning(f'two_mass: {concerns}')

    def _watch(self, cfg: ControllerConfig) -> None:
        """
        Return the stick-slip monitor on the controller's model.

        drive_velocity means a velocity source.
        """
        self.stick_slip.configure(cfg.friction, cfg.belt, cfg.mass, True, self.drive_speed)

    def _on_drive_velocity(self, msg: Float64) -> None:
        with self.lock:
            self.drive_speed = msg.data
            self._watch(self.params.config)
            if self.auto_from is not None and msg.data == 0.0:
                self._switch(self.auto_from, 'the drive stopped')
                self.auto_from = None

    def _auto(self, t: float) -> None:
        """
        Apply ``active_damping.auto``: the optimum damping while the rig stick-slips.

        The actuator is on the carriage.
        """
        cfg = self.params.config
        if (
            cfg.active_damping.auto
            and self.auto_from is None
            and cfg.mode != 'active_damping'
            and cfg.belt_compensation
            and self.drive_speed != 0.0
            and self.stick_slip.stick_slipping(t)
        ):
            m = self.stick_slip.monitor
            mode = cfg.mode
            self._switch(
                'active_damping',
                f'stick-slip at {self.drive_speed * 1e3:.3f} mm/s (jump '
                f'{m.jump * 1e3:.3f} mm every {m.period * 1e3:.0f} ms)',
            )
            self.auto_from = mode

    def _switch(self, mode: str, why: str) -> None:
        """
        Change ``mode`` through the parameter, so that ``ros2 param get`` sees it.

        The switch is bumpless.
        """
        old = self.params.config.mode
        result = self.set_parameters([Parameter('mode', Parameter.Type.STRING, mode)])[0]
        if result.successful:
            self.get_logger().info(f'active_damping.auto: {why}: mode {old} -> {mode}')
            self._publish_diagnostics(force=True)   # a switch is news at once
        else:
            self.get_logger().error(
                f'active_damping.auto: {why}: mode {mode} refused: {result.reason}'
            )

    def _on_acceleration(self, msg: Float64) -> None:
        with self.lock:
            self._take_acceleration(msg.data)

    def _take_acceleration(self, a: float) -> None:
        """Keep the newest accelerometer reading (m/s^2), noting whether it changed."""
        self.acceleration_came = True
        self.acceleration_new = self.acceleration_new or a != self.acceleration
        self.acceleration = a

    def _on_reference(self, msg: Float64) -> None:
        self.references += 1
        why = self.params.config.trajectory.refuses(msg.data)
        if why:
            with self.lock:
                self._flag('reference', WARN, f'{why}: ignored, the target stays')
            self.get_logger().warning(
                f'{why}: ignored, the target stays', throttle_duration_sec=1.0
            )
            return
        with self.lock:
            self.conditions.pop('reference', None)
            self.reference = msg.data
            self.controller.set_reference(msg.data)

    def _on_joint_trajectory(self, msg: JointTrajectory) -> None:
        """Follow the trajectory's points for the carriage, or refuse it whole with the reason."""
        with self.lock:
            why = self.refused = self._follow(msg)
            self.trajectories += 1
            if why:
                self._flag('reference', WARN, f'joint_trajectory refused: {why}; the target stays')
                self.get_logger().warning(
                    f'joint_trajectory refused: {why}; the target stays',
                    throttle_duration_sec=1.0,
                )
                self._publish_diagnostics(force=True)   # a refusal is news at once
            else:
                self.conditions.pop('reference', None)
                self.reference = self.controller.trajectory.target

    def _follow(self, msg: JointTrajectory) -> str:
        """Hand the controller the points of ``msg``; '' or why they are refused."""
        names = list(msg.joint_names)
        if names != ['carriage']:
            return (f'joints {names}: the controller moves the joint carriage, and it alone '
                    '(joint_names [carriage])')
        if not self.params.config.enabled:
            return 'the controller is disabled (another node owns the actuator)'
        if not self.commanding:
            return ('the controller does not command the actuator yet (another node holds it, '
                    'or it still listens for one: claim_grace)')
        if self.holding:
            return 'no carriage position yet (no joint_states since the controller started)'
        limit = self.params.config.trajectory.max_points
        if len(msg.points) > limit:   # refused before the points are read
            return f'{len(msg.points)} points, more than trajectory.max_points = {limit}'
        try:
            times = np.array([seconds(p.time_from_start) for p in msg.points], float)
            fields = [np.array([v for p in msg.points for v in getattr(p, f)], float)
                      for f in ('positions', 'velocities', 'accelerations')]
        except (TypeError, ValueError) as e:
            return f'unreadable points: {e}'
        if (msg.header.stamp.sec, msg.header.stamp.nanosec) != (0, 0):   # 0: start at once
            times = times + seconds(msg.header.stamp) - ros_time(self)
        if fields[0].size != times.size:
            return f'{fields[0].size} positions for {times.size} points (one joint)'
        return self.controller.follow(Points(
            times, fields[0], *(f if f.size else None for f in fields[1:])))

    def _flag(self, key: str, level: int, message: str) -> None:
        self.conditions[key] = (level, message)

    # --- the control step ---------------------------------------------------------------
    def _measurement(self, msg: JointState) -> Measurement | None:
        """
        Return the carriage sample, with non-finite parts replaced.

        None when the position is unusable.
        """
        try:
            i = msg.name.index('carriage')
            x = msg.position[i]
        except (ValueError, IndexError):
            self._flag('measurement', ERROR, 'joint_states has no carriage position')
            return None
        if not math.isfinite(x):
            self._flag('measurement', ERROR, f'non-finite carriage position {x}: zero force')
            return None
        t = seconds(msg.header.stamp)
        v = msg.velocity[i] if i < len(msg.velocity) else math.nan
        problems = []
        if not math.isfinite(v):
            dt = t - self.last_stamp if self.last_stamp is not None else 0.0
            v = (x - self.last_position) / dt if dt > 0 else 0.0
            problems.append('carriage speed from position differences')
        a = self.acceleration
        self.acceleration_missing = 0 if self.acceleration_came else self.acceleration_missing + 1
        if self.acceleration_new:
            self.acceleration_same, self.same_span = 0, (x, x)
        else:
            self.acceleration_same += 1
            self.same_span = (min(self.same_span[0], x), max(self.same_span[1], x))
        self.acceleration_came = self.acceleration_new = False
        if not math.isfinite(a):
            a = 0.0
            problems.append('acceleration taken as zero')
        elif self.acceleration_missing >= FROZEN_SAMPLES:
            problems.append(f'no acceleration reading for {self.acceleration_missing} samples')
        # a standing carriage may read the same acceleration for ever (an ideal accelerometer of a
        # benchmark rig reads 0); a moving one that reads the same value is a stuck sensor
        elif (self.acceleration_same >= FROZEN_SAMPLES
              and self.same_span[1] - self.same_span[0] > FROZEN_MOTION):
            problems.append(
                f'acceleration frozen at {a:g} m/s^2 for {self.acceleration_same} samples while '
                f'the carriage moved {(self.same_span[1] - self.same_span[0]) * 1e6:.0f} um'
            )
        vd, xd = 0.0, x   # without a drive joint: no belt pull
        if 'drive' in msg.name:
            j = msg.name.index('drive')
            vd = (
                msg.velocity[j]
                if j < len(msg.velocity) and math.isfinite(msg.velocity[j])
                else 0.0
            )
            xd = (
                msg.position[j]
                if j < len(msg.position) and math.isfinite(msg.position[j])
                else math.nan
            )
            if not math.isfinite(xd):
                xd = x
                problems.append('drive position missing')
        if problems:
            self._flag('measurement', WARN, 'non-finite input: ' + ', '.join(problems))
        else:
            self.conditions.pop('measurement', None)
        self.last_position, self.last_stamp = x, t
        return Measurement(x, v, a, vd, xd, complete=not problems)

    def _on_joint_states(self, msg: JointState) -> None:
        with self.lock:
            self._step(msg)

    def _step(self, msg: JointState, answer=None) -> None:
        """
        Run the control step on one sample, publish its outputs.

        ``answer(force N)``, if given, gets the force as soon as it is decided (before the
        auxiliary topics and diagnostics).
        """
        now = ros_time(self)
        if self.clock.follow(seconds(msg.header.stamp), now):   # a lockstep rig's sample
            self.scheduling = f'{lower_process_priority()} (use_sim_time)'
            self.diagnostics.next = -math.inf   # due on the new clock
            now = ros_time(self)
        if self.last_seen is None:   # the first sample
            self.conditions.pop('waiting', None)
        self.last_seen = now
        if seconds(msg.header.stamp) == self.sample_stamp:   # a lockstep rig's resend: answered
            return
        # another node owns the actuator: silent, ready to restart
        if not self.params.config.enabled or self.effort_pub is None:
            self.holding = True
            if not self.params.config.enabled:
                self._flag('disabled', OK, 'disabled: publishing no effort_command')
            self._publish_diagnostics(now=now)
            return
        self.conditions.pop('disabled', None)
        if not self.confirmed:   # just taken: zero force until a look finds no other commander
            self._publish_effort(0.0, answer)
            self.holding = True
            self._publish_diagnostics(now=now)
            return
        stale = self._stale(msg, now)
        if stale:   # history: never a force from it; the next fresh sample starts a new profile
            self._flag('stale', *stale)
            self.holding = True
            self.controller.suspend()
            self._publish_diagnostics(now=now)
            return
        self.conditions.pop('stale', None)
        if self.rig_plant is None and self.params.config.rig_node:
            self._read_rig()
        if self.mismatch or (   # the law does not fit the rig (or may not): hold
                self.rig_plant is None and self.params.config.rig_node
                and self.params.config.mode in FITTED_MODES):
            self._publish_effort(0.0, answer)
            self.controller.suspend()
            self.holding = True
            self._publish_diagnostics(now=now)
            return
        if self.timed_out:
            self.timed_out = False
            self.conditions.pop('timeout', None)
            self.get_logger().info('joint_states back: a new profile from where the carriage is')
        meas = self._measurement(msg)
        if meas is None:
            self._publish_effort(0.0, answer)
            self.controller.suspend()
            self.holding = True
            self._publish_diagnostics(now=now)
            return
        if self.holding:   # (re)start: a new profile from where the carriage is to the last target
            self.controller.hold(meas.position)
            self.holding = False
            if self.reference is not None:
                self.controller.set_reference(self.reference)
        t = seconds(msg.header.stamp)
        self.stick_slip.update(t, meas.position, meas.velocity)
        self.stick_slip.publish(t, msg.header.stamp)
        self._auto(t)
        out = self.controller.step(meas)
        effort = float(out.effort)
        if not math.isfinite(effort):   # cannot happen with validated gains; never let it through
            self._flag('output', ERROR, 'non-finite force computed: zero force')
            effort = 0.0
            self.controller.suspend()
        self._publish_effort(effort, answer)
        self.steps += 1
        self.error = float(out.error)
        if (self.steps - 1) % self.params.config.publish_decimation == 0:
            stamp, state = msg.header.stamp, self.state_msg
            publish_heard(self.state_pub, lambda: desired_state(out.desired, stamp, state))
            self.aux_sent += publish_heard(self.error_pub, lambda: Float64(data=self.error))
            publish_heard(
                self.comp_pub, lambda: Float64(data=float(out.friction_compensation))
            )
        limit = self.params.config.effort_limit
        if abs(effort) >= limit:
            self._flag('saturation', WARN, f'force at its limit {limit:g} N')
        else:
            self.conditions.pop('saturation', None)
        self._publish_diagnostics(now=now)

    def _stale(self, msg: JointState, now: float) -> tuple[int, str] | None:
        """
        Why the sample is too old to act on, with a level (None when it is not).

        ``now``: the node's ROS time, s. Notes a hole before it.

        Old: its stamp is more than ``measurement_timeout`` behind the node's
        clock (ERROR: the controller stalled, the link lags, or the machines'
        clocks differ), or, under a lockstep rig's sim time, the rig has gone
        on past it (WARN: the controller lags its queue; it answers the
        newest sample). A hole of more than ``measurement_timeout`` between
        two samples' stamps (the rig stalled) restarts the profile from where
        the carriage is.
        """
        stamp = seconds(msg.header.stamp)
        previous, self.sample_stamp = self.sample_stamp, stamp
        timeout = self.params.config.measurement_timeout
        age = now - stamp
        if age > timeout:
            return ERROR, (
                f'joint_states {age * 1e3:.0f} ms old (the controller stalled, the link lags or '
                'the clocks differ): ignored, a new profile from where the carriage is'
            )
        if passed(self, stamp, 1.0 / self.params.config.rate_hz, now):
            return WARN, (
                f'joint_states {age * 1e3:.0f} ms behind the lockstep rig: skipped up to its '
                'newest sample, a new profile from where the carriage is'
            )
        if previous is not None and stamp - previous > timeout:
            self.holding = True
        return None

    def _publish_effort(self, effort: float, answer=None) -> None:
        self.effort = effort
        if self.params.config.enabled and self.effort_pub is not None:
            if answer is not None:
                answer(effort)
            self.effort_msg.data = effort   # filled again: the publisher serializes it at once
            self.effort_pub.publish(self.effort_msg)
            self.commands_sent += 1

    def _watchdog(self) -> None:
        with self.lock:   # fed, its zero goes by the topic: the rig takes it once none came fed
            self._check_timeout()

    def _check_timeout(self) -> None:
        now = ros_time(self)
        timeout = self.params.config.measurement_timeout
        if self.last_seen is None:
            # no force commanded yet, so none to take back: waiting for a rig is no fault (a
            # controller started first, or still discovering the rig), but it is said once
            if self.waiting_since is None:
                self.waiting_since = now
            elif now - self.waiting_since > 1.0 and 'waiting' not in self.conditions:
                self._flag('waiting', WARN, 'no joint_states yet: zero force until they come')
                self.get_logger().warning(
                    f'no {self.resolve_topic_name("joint_states")} yet: zero force until they come'
                )
                self._publish_diagnostics(force=True)
            return
        if not self.timed_out and now - self.last_seen > timeout and self.params.config.enabled:
            self.timed_out = True
            self.holding = True
            self.controller.suspend()
            self._publish_effort(0.0)
            self._flag('timeout', ERROR, f'no joint_states for {timeout:g} s: zero force')
            self.get_logger().error(f'no joint_states for {timeout:g} s: zero force')
            self._publish_diagnostics(force=True)
        elif self.timed_out:
            self._publish_diagnostics()

    def _publish_diagnostics(self, force: bool = False, now: float | None = None) -> None:
        """Publish the status when due; ``now``: the node's ROS time (s), if the caller has it."""
        t = ros_time(self) if now is None else now
        if not force and not self.diagnostics.due(t, self.conditions):
            return
        cfg = self.params.config
        values = {
            'mode': cfg.mode,
            'effort_N': f'{self.effort:.6g}',
            'tracking_error_m': f'{self.error:.3e}',
            'reference_m': 'none' if self.reference is None else f'{self.reference:.9g}',
            'steps': str(self.steps),
            'scheduling': self.scheduling,
            'actuator': ('disabled' if not cfg.enabled
                         else 'not taken' if self.effort_pub is None
                         else 'commanding' if self.commanding
                         else 'taken, zero force until a look'),
        }
        if cfg.mode == 'active_damping':
            values['added_damping_Ns_per_m'] = f'{float(self.controller.damping.gain):.6g}'
        self.diagnostics.publish(t, self.get_clock().now().to_msg(), self.conditions, values)


def main(args=None) -> int:
    return run(ControllerNode, 'controller_node', args)


if __name__ == '__main__':
    sys.exit(main())
