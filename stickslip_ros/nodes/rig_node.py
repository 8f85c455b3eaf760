"""rig_node: the rig driver, on the backend ``backend`` names (:mod:`stickslip_ros.backends`).

Publishes ``joint_states`` (joints ``carriage`` and ``drive``), ``acceleration``,
``friction_force`` (sim truth, ``sim`` only) and ``diagnostics``; takes
``effort_command`` (N) and ``drive_velocity`` (m/s), limited by the actuator
guard (saturation, travel limits, command timeout, emergency stop) before they
reach the actuator.

``sim``, real time: a steady wall-clock timer samples at ``rate_hz`` and
applies the latest command at the next sample. ``sim``, lockstep: the rig
publishes ``/clock`` and the sample, waits for the ``effort_command`` that
answers it, then advances one period (free-running while nobody publishes
commands). Hardware (``serial``, ``nidaqmx``, third-party): the device samples
on its own clock and the backend's thread hands each sample over; every sample
and every command is answered with the guarded force, and zero force while the
backend reports an ERROR (link lost, stalled, corrupt frames, device error).
A backend that cannot start (library, device or port missing) ends the node
with exit code 2 and the reason.
"""
from __future__ import annotations

import sys
import time

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from ..backends import BackendError, open_backend
from ..core.rig import RigConfig, Sample
from ..core.safety import ERROR, OK, ActuatorGuard
from .loop_timing import LoopTiming
from .parameters import ConfigError, ParameterBinding
from .runner import run

RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
LOCKSTEP_WAIT = 0.5        # s of wall time a lockstep sample waits for its command
DIAGNOSTICS_PERIOD = 0.5   # s between diagnostics
HEALTH_PERIOD = 0.01       # s between checks of a hardware backend's faults


def stamp(t: float) -> TimeMsg:
    """ROS time of t seconds, rounded to the nanosecond."""
    ns = int(round(t * 1e9))
    return TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class RigNode(Node):
    """The rig driver node ``rig``; ``autostart=False`` lets a harness start lockstep itself."""

    def __init__(self, autostart: bool = True, **kwargs):
        super().__init__('rig', **kwargs)
        self.params = ParameterBinding(self, RigConfig(), self._apply)
        cfg = self.params.config
        try:
            self.rig = open_backend(cfg)
        except BackendError as e:
            raise ConfigError(str(e)) from None
        self.hardware = not self.rig.simulated
        self.guard = ActuatorGuard(cfg.limits, cfg.command_timeout) if self.hardware else self.rig.guard
        self.applied = 0.0
        self.last: Sample | None = None   # the newest hardware sample
        self.lockstep = cfg.lockstep
        if self.lockstep:   # the rig is the clock: its own time is the simulated one
            self.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])
        self.drive_speed = 0.0
        self.joint_pub = self.create_publisher(JointState, 'joint_states', RELIABLE)
        self.accel_pub = self.create_publisher(Float64, 'acceleration', RELIABLE)
        self.friction_pub = self.create_publisher(Float64, 'friction_force', RELIABLE)
        self.diag_pub = self.create_publisher(DiagnosticArray, 'diagnostics', RELIABLE)
        self.clock_pub = self.create_publisher(ClockMsg, '/clock', RELIABLE) if self.lockstep else None
        self.create_subscription(Float64, 'effort_command', self._on_effort, RELIABLE)
        self.create_subscription(Float64, 'drive_velocity', self._on_drive_velocity, RELIABLE)
        self.create_service(Trigger, '~/emergency_stop', self._on_estop)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.samples = 0
        self.next_diag = 0.0
        self.last_conditions: dict = {}
        self.awaiting = False
        self.waited_since = 0.0
        self.free_run = False
        self.run_until = float('inf')   # lockstep pauses once the rig time reaches this (harness)
        self.paused = False
        self.timing: LoopTiming | None = None   # real time only
        self.last_faults: dict = {}
        self.faults: dict = {}   # the hardware backend's conditions at its last check (sim: none)
        if self.lockstep:
            # free-running steps come from a short steady timer (EventsExecutor has no guard conditions)
            self.kick = self.create_timer(1e-5, self._free_step, clock=self.steady, autostart=False)
            self.create_timer(0.1, self._lockstep_watchdog, clock=self.steady)
            if autostart:   # give discovery a moment before the first sample
                self.start_timer = self.create_timer(1.0, self._autostart, clock=self.steady)
        elif self.hardware:
            self.timing = LoopTiming(cfg.dt)
            self.create_timer(HEALTH_PERIOD, self._health, clock=self.steady)
            self.rig.start(self._on_hardware_sample)
        else:
            self.timing = LoopTiming(cfg.dt)
            self.create_timer(cfg.dt, self._realtime_step, clock=self.steady)
        self.get_logger().info(f'rig ready: backend {cfg.backend}, {cfg.rate_hz:g} Hz, '
                               f'{"lockstep" if self.lockstep else "real time"}, actuator on {cfg.actuator}, '
                               f'drive {cfg.drive.mode}')

    # --- parameters, commands, services -------------------------------------------------
    def _apply(self, cfg: RigConfig) -> None:
        self.rig.configure(cfg)
        if self.hardware:
            self.guard.configure(cfg.limits, cfg.command_timeout)

    def now(self) -> float:
        """Rig time in s: simulated in lockstep, ROS time otherwise."""
        if self.lockstep:
            return self.rig.time
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_effort(self, msg: Float64) -> None:
        if self.timing is not None:
            self.timing.command()
        if not self.guard.accept(msg.data, self.now()):
            self.get_logger().error(f'non-finite effort_command {msg.data} refused; holding zero force',
                                    throttle_duration_sec=1.0)
        if self.hardware:
            self._command_hardware()
        elif self.awaiting:
            self.awaiting = False
            self._lockstep_step()
        elif self.free_run:
            self.free_run = False

    def _on_drive_velocity(self, msg: Float64) -> None:
        self.drive_speed = msg.data
        if self.hardware:
            self._command_hardware()

    def _on_estop(self, request, response):
        self.guard.emergency_stop()
        if self.hardware:
            self._command_hardware()
        response.success, response.message = True, 'emergency stop latched: zero force, drive stopped'
        self.get_logger().warn(response.message)
        self._publish_diagnostics(force=True)
        return response

    def _on_reset(self, request, response):
        self.drive_speed = 0.0
        if self.hardware:
            self.guard.reset()
            response.success, response.message = True, 'latch cleared'
        else:
            self.rig.reset()
            response.success, response.message = True, 'latch cleared, simulated rig reset to rest'
        self.get_logger().info(response.message)
        return response

    # --- stepping -----------------------------------------------------------------------
    def _step(self) -> Sample:
        """Decide the force for the coming period, advance the rig, read the new sample."""
        self.rig.decide(self.drive_speed, self.now())
        self.rig.advance()
        self.samples += 1
        return self.rig.read()

    def _realtime_step(self) -> None:
        self.timing.tick()
        sample = self._step()
        self._publish(sample, self.get_clock().now().to_msg())
        self.timing.published()

    def start(self) -> None:
        """Begin or resume lockstep stepping (the harness calls this once the graph is connected)."""
        self.paused = False
        self.kick.reset()

    def _autostart(self) -> None:
        self.start_timer.cancel()
        self.start()

    def _free_step(self) -> None:
        self.kick.cancel()
        self._lockstep_step()

    # --- hardware backends --------------------------------------------------------------
    def _on_hardware_sample(self, s: Sample) -> None:
        """A new sample from the device (the backend's thread): publish it, answer it."""
        self.timing.tick()
        self.last = s
        self.samples += 1
        self._command_hardware()
        self._publish(s, self.get_clock().now().to_msg())
        self.timing.published()

    def _command_hardware(self, faults: dict | None = None) -> None:
        """Write the guarded force and drive speed; zero while the backend reports an ERROR."""
        self.faults = self.rig.faults() if faults is None else faults   # diagnostics report these
        x = self.last.position if self.last is not None else 0.0
        now = self.now()
        u, vd = self.guard.effort(x, now), self.guard.drive_velocity(self.drive_speed, x)
        if any(level >= ERROR for level, _ in self.faults.values()):
            u = vd = 0.0
        self.applied = u
        self.rig.write(u, vd, enable=not self.guard.estop)

    def _health(self) -> None:
        """Zero force and a prompt ERROR when the link fails between samples."""
        faults = self.faults = self.rig.faults()
        if any(level >= ERROR for level, _ in faults.values()):
            self._command_hardware(faults)
        if faults != self.last_faults:
            self.last_faults = faults
            for level, message in faults.values():
                if level >= ERROR:
                    self.get_logger().error(message, throttle_duration_sec=1.0)
            self._publish_diagnostics(force=True)
        else:
            self._publish_diagnostics()

    def destroy_node(self):
        self.rig.close()
        return super().destroy_node()

    def _lockstep_step(self) -> None:
        if self.rig.time >= self.run_until - 0.5 * self.rig.cfg.dt:
            self.paused = True
            return
        sample = self._step()
        t = stamp(sample.t)
        self.clock_pub.publish(ClockMsg(clock=t))
        self._publish(sample, t)
        if self.count_publishers('effort_command') > 0 and not self.free_run:
            self.awaiting = True
            self.waited_since = time.monotonic()
        else:
            self.kick.reset()

    def _lockstep_watchdog(self) -> None:
        if self.awaiting and time.monotonic() - self.waited_since > LOCKSTEP_WAIT:
            self.get_logger().warn(f'no effort_command answered sample {self.samples} within '
                                   f'{LOCKSTEP_WAIT} s: running on without waiting until one arrives')
            self.awaiting = False
            self.free_run = True
            self.kick.reset()

    # --- output -------------------------------------------------------------------------
    def _publish(self, s: Sample, t: TimeMsg) -> None:
        # acceleration first: a controller stepping on joint_states then has this sample's reading
        self.accel_pub.publish(Float64(data=s.acceleration))
        js = JointState()
        js.header.stamp = t
        js.name = ['carriage', 'drive']
        js.position = [s.position, s.drive_position]
        js.velocity = [s.velocity, s.drive_velocity]
        js.effort = [s.carriage_effort, s.drive_effort]
        self.joint_pub.publish(js)
        if not self.hardware:
            self.friction_pub.publish(Float64(data=s.friction))
        self._publish_diagnostics()

    def _publish_diagnostics(self, force: bool = False) -> None:
        t = self.now()
        cond = {**self.guard.conditions, **self.faults}
        if not force and t < self.next_diag and cond == self.last_conditions:
            return
        self.next_diag = t + DIAGNOSTICS_PERIOD
        level = max((lv for lv, _ in cond.values()), default=OK)
        msg = '; '.join(m for _, m in cond.values()) or 'ok'
        position = self.rig.position if not self.hardware else (self.last.position if self.last else float('nan'))
        status = DiagnosticStatus(level=bytes([level]), name='rig: actuator', message=msg,
                                  hardware_id=self.params.config.backend)
        status.values = [KeyValue(key='applied_effort_N',
                                  value=f'{self.applied if self.hardware else self.rig.applied:.6g}'),
                         KeyValue(key='position_m', value=f'{position:.9f}'),
                         KeyValue(key='samples', value=str(self.samples)),
                         KeyValue(key='rejected_commands', value=str(self.guard.rejected))]
        if self.timing is not None:
            status.values += [KeyValue(key=k, value=v) for k, v in self.timing.summary().items()]
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = stamp(t) if self.lockstep else self.get_clock().now().to_msg()
        self.diag_pub.publish(arr)
        self.last_conditions = dict(cond)


def main(args=None) -> int:
    return run(RigNode, 'rig_node', args)


if __name__ == '__main__':
    sys.exit(main())
