"""
identification_node: runs the identification experiments on the rig and hands the result on.

On ``identification/run`` (std_srvs/Trigger), or at start with ``autostart``,
it first reads the rig's own parameters (``rig_node``, through its parameter
services) and chooses the experiments for it (``experiment.set``,
:func:`~stickslip_ros.identification.rig_facts.choose_set`): with an actuator on
the carriage and the drive a speed source the carriage set
(:class:`~stickslip_ros.identification.experiments.ExperimentSuite`,
``effort_command`` N on the carriage and ``drive_velocity`` m/s); with the motor
on the drive as the only actuator, the paper's rig, the motor set
(:class:`~stickslip_ros.identification.motor_suite.MotorSuite`,
``effort_command`` the motor force), which identifies the two-mass model too. A rig
neither can serve is refused before any force, with the reason. It drives the rig
one command per ``joint_states`` sample, inside the ``experiment.*`` limits, with
the desired motion on ``reference_state``. Then the samples are fitted
(:func:`~stickslip_ros.identification.detection.identify`,
:func:`~stickslip_ros.identification.motor_detection.identify_motor`), the
result goes to ``output`` as a parameter file for the controller
(``controller_name``, loadable with ``--params-file``), and with
``target_node`` set into that running node through its parameter services.

It owns the actuator only while the experiments run: with ``target_node`` it
first sets that controller's ``enabled`` to false (and back to true at the
end) and takes the actuator once no other node publishes ``effort_command``
(within ``HANDOVER`` s); without it, it refuses to start while another node
publishes it, and names them. Progress, outcome and the identified values are on
``diagnostics``. A non-finite or missing sample aborts the experiments with
zero force.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from ..bag.reader import ScalarSeries
from ..identification.data import ExperimentRecorder, Knowns
from ..identification.detection import identify
from ..identification.experiments import Command, ExperimentParams, ExperimentSuite
from ..identification.motor_detection import identify_motor
from ..identification.motor_suite import MotorSuite, duration as motor_duration
from ..identification.result import Identification, MotorIdentification, parameter_file
from ..identification.rig_facts import RIG_PARAMETERS, RigFacts, choose_set
from ..model.plant import BeltParams
from ..model.safety import ERROR, OK, WARN
from ..model.sensors import COUNT
from ..params import NodeParameters, check, nested, param
from .common import (
    SAMPLES, Asked, ClockFollower, Diagnostics, desired_state, passed, publishers_of, ros_time,
    sample_of, seconds,
)
from .parameters import ParameterBinding
from .runner import run

WATCHDOG_PERIOD = 0.05    # s (steady) between checks for missing samples, a fit's end, ...
# s without joint_states, in ROS time and on the steady clock both: the rig is gone, the
# experiments abort. Both, because under sim time a reader that lags a fast rig gets /clock ahead
# of the samples still queued (a jump of more than 1 s, with the rig well alive), and a harness
# that pauses the sim stops ROS time while the steady clock runs on
RIG_SILENCE = 1.0
SAMPLE_GAP = 0.1          # s between the stamps of two samples that is a hole in the data: abort
LATE_ANSWER = 0.01        # s: an answer this old is late (the suite's tracking holds up to 20 ms)
RELEASE_DELAY = 0.2   # s of wall time the last zero force has before the actuator's topics go
LATE_SHARE = 0.01  # share of late answers at which a failure names the loop as its likely cause
RIG_REPLY = 2.0    # s (steady clock) the rig's parameter services have to answer (asked 4 times)
HANDOVER = 2.0     # s (steady clock) the target_node's publisher has to go once it handed over


@dataclass(frozen=True)
class IdentificationConfig(NodeParameters):
    """All parameters of the identification node."""

    rate_hz: float = param(
        1000.0,
        'Hz',
        'sample rate of the rig the experiments are timed for',
        1.0,
        20000.0,
        read_only=True,
    )
    autostart: bool = param(
        False, '', 'start the experiments as soon as joint_states arrive', read_only=True
    )
    exit_when_done: bool = param(
        False,
        '',
        'end the node after one run (exit code 0 on success, 1 on failure)',
        read_only=True,
    )
    output: str = param(
        'identified.yaml', '', 'parameter file written with the result; empty: none'
    )
    controller_name: str = param('controller', '', 'node name the parameter file is written for')
    target_node: str = param(
        '',
        '',
        'running controller to disable during the run and push the result into; ' 'empty: none',
    )
    rig_node: str = param(
        'rig', '',
        "the rig node whose parameters choose the experiments (experiment.set auto) and give "
        'its counts, noise, motor limit and travel limits; empty: none (the counts below)')
    stribeck_exponent: float = param(
        2.0, '', 'Stribeck exponent delta taken as known; 0 fits it', 0.0, 10.0
    )
    fit_transients: bool = param(
        True, '', "carriage set: fit vs on the simulated plant to the held break-aways (seconds "
        "of CPU after the run); false keeps the staircase's value or upper bound")
    position_resolution: float = param(
        COUNT, 'm', "transducer count (break-away detection), where the rig's parameters are "
        'not read', 1e-9, 1e-2
    )
    drive_resolution: float = param(
        COUNT, 'm', "motor set: the drive encoder's count, where the rig's parameters are not "
        'read', 1e-9, 1e-2
    )
    belt: BeltParams = nested(BeltParams)
    experiment: ExperimentParams = nested(ExperimentParams)

    def validate(self) -> 'IdentificationConfig':
        check(self)
        self.experiment.validate()
        return self

    def knowns(self) -> Knowns:
        return Knowns(
            self.belt.stiffness,
            self.belt.damping,
            self.position_resolution,
            self.stribeck_exponent,
            breakaway_distance=self.experiment.breakaway_distance,
            breakaway_window=self.experiment.breakaway_window,
            drive_resolution=self.drive_resolution,
            fit_transients=self.fit_transients,
        )

    def facts(self) -> RigFacts:
        """Return what this node's own parameters say of the rig (its parameters not read)."""
        return RigFacts(resolution=self.position_resolution,
                        drive_resolution=self.drive_resolution)


class IdentificationNode(Node):
    """The identification node ``identification``."""

    def __init__(self, **kwargs):
        super().__init__('identification', **kwargs)
        self.params = ParameterBinding(self, IdentificationConfig(), lambda cfg: None)
        # the actuator's topics exist only while a run holds it (:meth:`_take_actuator`)
        self.effort_pub: Publisher | None = None
        self.drive_pub: Publisher | None = None
        self.release_at: float | None = None   # monotonic s at which they go after a run
        self.clock = ClockFollower(self)
        self.state_pub = self.create_publisher(JointState, 'reference_state', SAMPLES)
        self.state_msg = JointState(name=['carriage'])   # filled again for every command
        self.diagnostics = Diagnostics(self, 'identification')
        # reliable and deep: every sample and reading is data (the rig publishes both reliably)
        self.create_subscription(Float64, 'acceleration', self._on_acceleration, SAMPLES)
        self.create_subscription(Imu, 'imu', self._on_imu, SAMPLES)
        self.create_subscription(JointState, 'joint_states', self._on_joint_states, SAMPLES)
        self.create_service(Trigger, 'identification/run', self._on_run)
        # on the steady clock: a lockstep rig's time stands while it waits on this node's fit
        self.create_timer(WATCHDOG_PERIOD, self._watchdog,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.acceleration = 0.0
        self.suite: ExperimentSuite | MotorSuite | None = None
        self.which = ''                       # the experiment set of the run: carriage, motor
        self.facts = RigFacts()               # what the rig's parameters said
        self.rig_client: AsyncParameterClient | None = None
        self.reading: Asked | None = None     # the rig's parameters on their way
        self.recorder = ExperimentRecorder()
        self.received: list[float] = []               # receive time of each sample, s (monotonic)
        self.accel_log: list[tuple[float, float]] = []  # (receive time s, acceleration m/s^2)
        # imu stamp (sec, nanosec) -> acceleration m/s^2
        self.imu_log: dict[tuple[int, int], float] = {}
        self.stamps: list[tuple[int, int]] = []          # each sample's stamp
        # per experiment: age of each sample when answered, s
        self.ages: dict[str, list[float]] = {}
        self.late = 0                                 # answers older than LATE_ANSWER
        # idle, reading (the rig's parameters), waiting (for the controller to yield), running,
        # fitting, pushing, done, failed
        self.state = 'idle'
        self.message = 'idle: call identification/run'
        self.level = OK
        self.result: Identification | MotorIdentification | None = None
        self.exit_code: int | None = None
        self.last_seen: float | None = None    # ROS time of the last joint_states, s
        self.last_seen_steady = 0.0            # and the steady clock's (time.monotonic), s
        self.last_stamp: float | None = None   # its stamp, s
        self.fit_thread: threading.Thread | None = None
        self.client: AsyncParameterClient | None = None
        self.pending = None          # parameter-service future in flight
        self.handed_over: float | None = None   # steady s the target_node said it handed over
        self.next_rig_look = 0.0   # steady s from which autostart may look for the rig again
        self.get_logger().info('identification ready: call identification/run'
                               + (' (autostart)' if self.params.config.autostart else ''))

    # --- starting -----------------------------------------------------------------------
    def _on_run(self, request, response):
        response.success, response.message = self.start()
        return response

    def start(self) -> tuple[bool, str]:
        """
        Begin a run; (False, reason) when one is in progress or the actuator is taken.

        First the rig's parameters are read (:meth:`_chosen` takes it from there): the run
        refused on what they say is a failed run with the reason, before any force.
        """
        if self.state in ('reading', 'waiting', 'running', 'fitting', 'pushing'):
            return False, f'a run is in progress ({self.state})'
        cfg = self.params.config
        if cfg.target_node:
            self.client = AsyncParameterClient(self, cfg.target_node)
            if not self.client.services_are_ready():
                if not self.client.wait_for_services(timeout_sec=0.0):
                    return (
                        False,
                        f'target_node {cfg.target_node!r} has no parameter services (is it '
                        'running?)',
                    )
        else:
            others = self.commanders()
            if others:
                return False, (
                    f'the actuator is held by {", ".join(others)} (effort_command): stop it, or '
                    f'set target_node so it is disabled during the run'
                )
        if cfg.rig_node:
            self.rig_client = self.rig_client or AsyncParameterClient(self, cfg.rig_node)
            if self.rig_client.services_are_ready() or self.rig_client.wait_for_services(0.0):
                client = self.rig_client
                self.reading = Asked(
                    lambda: client.get_parameters(list(RIG_PARAMETERS.values())),
                    retry=RIG_REPLY / 4, attempts=4,
                )
                self._set('reading', OK, f'reading the parameters of {cfg.rig_node}')
                return True, 'identification started: reading the rig\'s parameters'
        if cfg.experiment.set == 'auto':
            return False, (f'experiment.set auto chooses the experiments from the rig\'s '
                           f'parameters, and rig_node {cfg.rig_node!r} has no parameter services: '
                           f'start the rig, name it in rig_node, or set experiment.set')
        self._chosen(cfg.facts())
        return True, 'identification started'

    def _chosen(self, facts: RigFacts) -> None:
        """Choose the experiments for the rig of ``facts``, then take the actuator."""
        cfg = self.params.config
        try:
            self.which = choose_set(cfg.experiment.set, facts)
        except ValueError as e:
            return self._finish(False, f'refused: {e}')
        self.facts = facts
        if cfg.target_node:
            client = self.client
            handover = [Parameter('enabled', value=False)]
            self.pending = Asked(lambda: client.set_parameters(handover))
            self._set('waiting', OK, f'asking {cfg.target_node} to hand over the actuator')
        else:
            self._begin()

    def _read_rig(self) -> None:
        """Take the rig's parameters once they came (or its own, after ``RIG_REPLY``)."""
        if self.reading is None or not self.reading.done():
            return
        reply, self.reading = self.reading.answer(), None
        if reply is not None:
            values = {name: parameter_value_to_python(v)
                      for name, v in zip(RIG_PARAMETERS.values(), reply.values)}
            return self._chosen(RigFacts.from_parameters(values))
        cfg = self.params.config
        if cfg.experiment.set == 'auto':
            return self._finish(False, f'refused: rig_node {cfg.rig_node!r} did not answer '
                                f'for its parameters within {RIG_REPLY:g} s')
        self._chosen(cfg.facts())

    def _begin(self) -> None:
        cfg = self.params.config
        knowns = self.facts.knowns(cfg.knowns())
        try:
            self.suite = (
                MotorSuite(cfg.experiment, cfg.dt, knowns, self.facts.effort_limit,
                           (self.facts.position_min, self.facts.position_max))
                if self.which == 'motor' else ExperimentSuite(cfg.experiment, cfg.dt, knowns))
        except ValueError as e:
            return self._finish(False, f'refused: {e}')
        self.recorder, self.received, self.accel_log, self.ages, self.late = (
            ExperimentRecorder(),
            [],
            [],
            {},
            0,
        )
        self.imu_log, self.stamps = {}, []
        self.result = None
        self._take_actuator()
        self._fits_waited()
        self._set('running', OK, 'experiments running')

    def _fits_waited(self) -> None:
        """Let the motor set wait for its fits in lockstep; in real time it answers throughout."""
        if isinstance(self.suite, MotorSuite):
            self.suite.wait_for_fits = self.get_clock().ros_time_is_active

    def _take_actuator(self) -> None:
        """
        Create the actuator's publishers for a run (none while no run holds the actuator).

        One message per sample each, a second of history: a recorder that lags loses none. A
        lockstep rig waits on a commander that is there; between runs this node is none.
        """
        self.release_at = None
        if self.effort_pub is None:
            self.effort_pub = self.create_publisher(Float64, 'effort_command', SAMPLES)
            self.drive_pub = self.create_publisher(Float64, 'drive_velocity', SAMPLES)

    def _release_actuator(self) -> None:
        """Destroy the actuator's publishers, once the last zero has had ``RELEASE_DELAY``."""
        if self.effort_pub is not None:
            self.destroy_publisher(self.effort_pub)
            self.destroy_publisher(self.drive_pub)
            self.effort_pub = self.drive_pub = None
        self.release_at = None

    def _set(self, state: str, level: int, message: str) -> None:
        self.state, self.level, self.message = state, level, message
        log = self.get_logger()   # one call site per severity: rclpy insists
        if level == ERROR:
            log.error(message)
        elif level == WARN:
            log.warning(message)
        else:
            log.info(message)
        self._publish_diagnostics(force=True)

    # --- the experiments ----------------------------------------------------------------
    def _on_acceleration(self, msg: Float64) -> None:
        self.acceleration = msg.data
        if self.state == 'running':
            self.accel_log.append((time.monotonic(), msg.data))

    def _on_imu(self, msg: Imu) -> None:
        if self.state == 'running':
            self.imu_log[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = (
                msg.linear_acceleration.x
            )

    def _on_joint_states(self, msg: JointState) -> None:
        now = ros_time(self)
        if self.clock.follow(seconds(msg.header.stamp), now):   # a lockstep rig's sample
            now = ros_time(self)
            self._fits_waited()
        self.last_seen, self.last_seen_steady = now, time.monotonic()
        if seconds(msg.header.stamp) == self.last_stamp:   # a lockstep rig's resend: handled
            return
        stamp, self.last_stamp = self.last_stamp, seconds(msg.header.stamp)
        if self.state == 'idle' and self.params.config.autostart:
            ok, why = self.start()
            if not ok:
                self._finish(False, why)
        if self.state == 'reading':
            self._read_rig()
        if self.state == 'waiting':
            self._poll_handover()
        if self.state != 'running':
            return
        try:
            s = sample_of(msg, self.acceleration)
        except (ValueError, IndexError):
            return self._abort(
                'joint_states lacks the carriage or drive position, speed or effort'
            )
        if not all(
            math.isfinite(q)
            for q in (
                s.position,
                s.velocity,
                s.carriage_effort,
                s.drive_position,
                s.drive_velocity,
                s.acceleration,
            )
        ):
            return self._abort('non-finite sample from the rig')
        if stamp is not None and self.last_stamp - stamp > SAMPLE_GAP:
            return self._abort(
                f'a hole of {self.last_stamp - stamp:.3g} s in the samples from the rig '
                f'(in experiment "{self.suite.phase}")'
            )
        if self.which == 'motor':
            cmd = self.suite.step(s.measurement(), s.drive_effort)
        else:
            cmd = self.suite.step(s.measurement())
        age = ros_time(self) - self.last_stamp
        self.ages.setdefault(cmd.phase, []).append(age)
        self.late += age > LATE_ANSWER
        self.recorder.add(s, cmd.desired.acceleration, cmd.desired.velocity)
        self.received.append(time.monotonic())
        self.stamps.append((msg.header.stamp.sec, msg.header.stamp.nanosec))
        if not passed(self, self.last_stamp, self.params.config.dt):   # see common.passed
            self._command(cmd, msg.header.stamp)
        if self.suite.done:
            if self.suite.aborted:
                self._finish(False, f'experiments aborted: {self.suite.aborted}')
            else:
                self._fit()
        else:
            self._publish_diagnostics()

    def _command(self, cmd: Command, stamp) -> None:
        if self.effort_pub is None:   # no run holds the actuator
            return
        self.effort_pub.publish(Float64(data=cmd.effort))
        self.drive_pub.publish(Float64(data=cmd.drive_velocity))
        self.state_pub.publish(desired_state(cmd.desired, stamp, self.state_msg))

    def _abort(self, reason: str) -> None:
        self._command(Command(), self.get_clock().now().to_msg())
        self._finish(False, f'experiments aborted: {reason}: zero force')

    # --- fitting and handing on ---------------------------------------------------------
    def _fit(self) -> None:
        self._command(Command(), self.get_clock().now().to_msg())
        self._set('fitting', OK, f'experiments done ({len(self.recorder)} samples): fitting')
        if self.suite.describe_sizing():
            self.get_logger().info(f'experiments sized to the rig: {self.suite.describe_sizing()}')
        # each sample's accelerometer reading: the imu message with its stamp; from a rig without
        # imu, the acceleration reading paired by order, as stickslip-identify pairs an old bag's
        # (the latest reading at a joint_states callback is now and then the one before)
        data = self.recorder.data()
        if self.imu_log:
            paired = np.array([self.imu_log.get(k, np.nan) for k in self.stamps])
            data.acceleration = np.where(np.isfinite(paired), paired, data.acceleration)
        elif self.accel_log:
            t_acc, values = (np.array(c) for c in zip(*self.accel_log))
            paired = ScalarSeries(t_acc, values).paired(np.array(self.received))
            data.acceleration = np.where(np.isfinite(paired), paired, data.acceleration)

        knowns, facts = self.facts.knowns(self.params.config.knowns()), self.facts

        def work():
            try:
                self.result = (identify_motor(data, knowns, facts.effort_limit)
                               if self.which == 'motor' else identify(data, knowns))
            except ValueError as e:
                self.fit_error = str(e)
            except Exception as e:   # a defect, not the data: reported, not lost in the thread
                self.fit_error = f'{type(e).__name__}: {e}'
        self.fit_error = None
        self.fit_thread = threading.Thread(target=work, daemon=True)
        self.fit_thread.start()

    def _after_fit(self) -> None:
        self.fit_thread = None
        if self.result is None:
            return self._finish(False, f'identification failed: {self.fit_error}')
        cfg = self.params.config
        values = self.result.parameters()
        if cfg.output:
            try:
                Path(cfg.output).write_text(
                    parameter_file(self.result, cfg.controller_name, 'identification_node')
                )
            except OSError as e:
                return self._finish(False, f'cannot write {cfg.output}: {e}')
        if self.client is not None:
            client = self.client
            pushed = ([Parameter(k, value=v) for k, v in values.items()]
                      + [Parameter('enabled', value=True)])
            self.pending = Asked(lambda: client.set_parameters(pushed))
            self._set('pushing', OK, f'pushing the result into {cfg.target_node}')
        else:
            self._done()

    def _done(self) -> None:
        p, caveats = self.result.parameters(), self.result.caveats()
        self._finish(
            True,
            'identified: '
            + ', '.join(
                f'{k.removeprefix("friction.")} {v:.4g}'
                + (f' ({caveats[k]})' if k in caveats else '')
                for k, v in p.items()
                if isinstance(v, float)
            )
            + (f'; written to {self.params.config.output}' if self.params.config.output else ''),
        )

    def late_answers(self) -> str:
        """
        Return the experiments whose commands often came late, as a clause, or ''.

        In real time, on a busy machine.

        Each answer's age is the node's clock at the answer less the sample's
        stamp: the command reaches the rig that much after the sample (0 in lockstep).
        """
        late = []
        for phase, ages in self.ages.items():
            a = np.array(ages)
            share = float(np.mean(a > LATE_ANSWER)) if a.size else 0.0
            if share >= LATE_SHARE:
                late.append(f'"{phase}" {share:.0%} of {a.size} over {LATE_ANSWER * 1e3:g} ms, '
                            f'worst {a.max() * 1e3:.0f} ms')
        return (
            (
                '; the commands came late (the machine is too busy for the loop through the '
                'topics): ' + ', '.join(late)
            )
            if late
            else ''
        )

    def _finish(self, ok: bool, message: str) -> None:
        if not ok:
            message += self.late_answers()
        if not ok and self.client is not None and self.state in ('running', 'fitting', 'waiting'):
            # give the actuator back
            self.client.set_parameters([Parameter('enabled', value=True)])
        self.suite = None
        if self.effort_pub is not None:
            self.release_at = time.monotonic() + RELEASE_DELAY
        self._set('done' if ok else 'failed', OK if ok else ERROR, message)
        if self.params.config.exit_when_done:
            self.exit_code = 0 if ok else 1

    def _poll_handover(self) -> None:
        """Go on once ``target_node`` answered the handover (waiting) or the result (pushing)."""
        if self.pending is None or not self.pending.done():
            return
        reply, waited = self.pending.answer(), self.pending.waited()
        self.pending = None
        results = reply.results if reply is not None else []
        refused = [r.reason for r in results if not r.successful]
        target = self.params.config.target_node
        if self.state == 'waiting':
            if refused or not results:
                return self._finish(
                    False,
                    f'{target} refused to hand over the actuator: '
                    f'{"; ".join(refused) or f"no answer ({waited})"}',
                )
            self.handed_over = time.monotonic()
            self._set('waiting', OK, f'{target} handed over the '
                      'actuator: waiting until no other node publishes effort_command')
        elif self.state == 'pushing':
            if refused or not results:
                output = self.params.config.output
                kept = f' (it is in {output})' if output else ''
                return self._finish(False, f'{target} refused the result{kept}: '
                                    f'{"; ".join(refused) or f"no answer ({waited})"}')
            self._done()

    def _rig_there(self) -> bool:
        """Whether ``rig_node``'s parameter services are there (asked at most every 0.1 s)."""
        name = self.params.config.rig_node
        if not name or time.monotonic() < self.next_rig_look:
            return False
        self.next_rig_look = time.monotonic() + 0.1
        if self.rig_client is None:
            self.rig_client = AsyncParameterClient(self, name)
        return self.rig_client.services_are_ready()

    def commanders(self) -> list[str]:
        """Return the other nodes that publish effort_command, by name."""
        return publishers_of(self, 'effort_command', but=(self.get_name(), self.get_namespace()))

    def _after_handover(self) -> None:
        """Begin once the controller's publisher has gone; fail after ``HANDOVER`` s."""
        others = self.commanders()
        if not others:
            self.handed_over = None
            return self._begin()
        if time.monotonic() - self.handed_over > HANDOVER:
            self.handed_over = None
            self._finish(False, f'the actuator is still held by {", ".join(others)} '
                         f'(effort_command) {HANDOVER:g} s after the handover')

    def _watchdog(self) -> None:
        # autostart without a sample: a lockstep rig that holds at t = 0 for its first commander
        # sends none until this node has taken the actuator (or the rig's services are there)
        if self.state == 'idle' and self.params.config.autostart and self._rig_there():
            ok, why = self.start()
            if not ok:
                self._finish(False, why)
        if self.release_at is not None and time.monotonic() >= self.release_at:
            self._release_actuator()
        if (
            self.state == 'fitting'
            and self.fit_thread is not None
            and not self.fit_thread.is_alive()
        ):
            self._after_fit()
        if self.state == 'reading':
            self._read_rig()
        if self.state in ('waiting', 'pushing'):
            self._poll_handover()
        if self.state == 'waiting' and self.handed_over is not None:
            self._after_handover()
        if (
            self.state == 'running'
            and self.last_seen is not None
            and ros_time(self) - self.last_seen > RIG_SILENCE
            and time.monotonic() - self.last_seen_steady > RIG_SILENCE
        ):
            self._abort(
                f'no joint_states for {RIG_SILENCE:g} s (in experiment "{self.suite.phase}")'
            )
        self._publish_diagnostics()

    def _publish_diagnostics(self, force: bool = False) -> None:
        t = ros_time(self)
        if not force and not self.diagnostics.due(t, {}):
            return
        values = {'state': self.state, 'experiments': self.which or 'none chosen'}
        if self.suite is not None:
            cfg = self.params.config
            total = (motor_duration(cfg.experiment, cfg.dt) if self.which == 'motor'
                     else cfg.experiment.duration(cfg.dt))
            values.update(
                phase=self.suite.phase,
                samples=str(len(self.recorder)),
                late_answers=str(self.late),
                progress=f'{min(1.0, len(self.recorder) * self.params.config.dt / total):.0%}',
            )
        if self.result is not None:
            err = self.result.uncertainties()
            for k, v in self.result.parameters().items():
                values[k] = (
                    f'{v:.6g}'
                    + (f' +- {err[k]:.2g}' if k in err and math.isfinite(err[k]) else '')
                    if isinstance(v, float)
                    else str(v)
                )
        self.diagnostics.publish(
            t, self.get_clock().now().to_msg(), {}, values, self.message, self.level
        )


def main(args=None) -> int:
    return run(IdentificationNode, 'identification_node', args)


if __name__ == '__main__':
    sys.exit(main())
