"""controller_node through its topics and parameter services, closing the loop with rig_node."""
import contextlib
import math
import time

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from stickslip_ros.control.closed_loop import simulate
from stickslip_ros.control.controller import ControllerConfig
from stickslip_ros.rig.config import RigConfig
from stickslip_ros.ros.common import ros_time, stamp
from stickslip_ros.ros.controller_node import ControllerNode
from stickslip_ros.testing.harness import Harness, make_executor
from stickslip_ros.tools import control_study as study

FREE = {'drive.mode': 'force'}


@pytest.mark.parametrize('mode', ['smc', 'pid_ff'])
def test_moves_end_within_one_count_and_stay(mode):
    res = study.point_to_point({'mode': mode}, 'carriage', study.moves(4))
    assert all(r.ok for r in res), res  # |reading - target| <= 1 count over the last 1 s
    assert all(r.settle < 1.0 for r in res)


def test_two_mass_positions_through_the_belt_within_one_count():
    """
    The paper's rig.

    The motor the only actuator, 5 moves from 10 um to 20 mm through the topics (lockstep). pid_ff
    through the same belt misses (eq. 8: a break-away slips up to 2 dF/k = 40 counts).
    """
    res = study.point_to_point({'mode': 'two_mass'}, 'belt drive', study.moves(5))
    assert all(r.ok for r in res), [round(r.worst, 1) for r in res]
    assert np.median([r.settle for r in res]) < 0.3
    assert (
        max(
            r.worst for r in study.point_to_point({'mode': 'pid_ff'}, 'belt drive', study.moves(2))
        )
        > 1.0
    )


def test_pid_baseline_hunts_where_the_others_do_not():
    res = study.point_to_point(study.PID_BASELINE, 'carriage', study.moves(4))
    assert max(r.worst for r in res) > 1.0  # integral hunting against stiction, measured


def smc_move_both_ways(decimation: int = 1):
    """Return a 1 mm smc move of 0.5 s through the harness's topics, and in the core loop."""
    with Harness(rig={**FREE, 'publish_decimation': decimation},
                 controller={'mode': 'smc', 'publish_decimation': decimation}) as h:
        h.reference(1e-3)
        h.run(0.5)
        rec = h.record()
    smc = ControllerConfig().with_changes({'mode': 'smc'})
    run = simulate(RigConfig().with_changes(FREE), smc, 0.5, [(0.0, 1e-3)])
    return rec, run


def test_harness_loop_equals_core_closed_loop():
    rec, run = smc_move_both_ways()
    assert np.array_equal(rec.position, run.position)    # the same trajectory, sample for sample
    assert np.array_equal(rec.command, run.effort)
    assert np.allclose(rec.tracking_error, run.desired - run.position)


def test_decimated_auxiliary_topics_leave_the_loop_as_it_was():
    """publish_decimation 5: one aux message in five, the same trajectory and commands."""
    rec, run = smc_move_both_ways(5)
    assert np.array_equal(rec.position, run.position)
    assert np.array_equal(rec.command, run.effort)   # effort_command on every answered sample
    n, answered = len(rec.position), len(rec.command)
    assert n >= 500 and answered >= 500
    assert len(rec.friction) == math.ceil(n / 5)   # the rig's 1st, 6th, 11th, ... sample
    for aux in (rec.tracking_error, rec.desired, rec.friction_compensation):
        assert len(aux) == math.ceil(answered / 5)
    # the published ones are those of the 1st, 6th, ... answer
    assert np.allclose(rec.tracking_error, (run.desired - run.position)[:answered:5])


def test_parameter_changes_take_effect_at_once_and_bad_ones_change_nothing():
    with Harness(rig=FREE, controller={'mode': 'pid_ff'}) as h:
        h.reference(1e-3)
        h.run(0.3)
        c = h.controller.controller
        assert all(
            r.successful
            for r in h.set_parameters('controller', {'gains.kp': 1.0e5, 'gains.kd': 1200.0})
        )
        assert c.pid.gains.kp == 1.0e5 and c.pid.gains.kd == 1200.0
        n = len(h.record().command)
        assert all(r.successful for r in h.set_parameters('controller', {'mode': 'smc'}))
        h.run(0.01)
        assert c.mode == 'smc'
        u = h.record().command
        assert abs(u[n] - u[n - 1]) < 1.0                  # bumpless: no force step at the switch
        # read-only while running
        for bad, why in [
            ({'mode': 'bang_bang'}, 'one of'),
            ({'smc.reaching_rate': 2000.0}, 'below 1'),  # q T >= 1: unstable reaching law
            ({'friction.static': 1.0}, 'friction.static'),  # below coulomb
            ({'gains.kp': -1.0}, ''),
            ({'mass': 5}, ''),  # range; integer for a double
            ({'rate_hz': 500.0}, ''),
        ]:
            res = h.set_parameters('controller', bad)
            assert not res[0].successful, bad
            assert why in res[0].reason
        cfg = h.controller.params.config
        assert (cfg.mode, cfg.gains.kp, cfg.friction.static, cfg.mass) == ('smc', 1.0e5, 10.0, 5.0)
        h.run(0.5)
        rec = h.record()
    assert abs(1e-3 - rec.position[-1]) <= 5e-6


class Feeder(Node):
    """Stands in for the rig in real time: publishes joint_states, collects the answers."""

    def __init__(self, context, parameter_overrides=()):
        super().__init__('feeder', context=context, parameter_overrides=list(parameter_overrides))
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.create_publisher(JointState, 'joint_states', qos)
        self.efforts, self.diags = [], []
        self.create_subscription(
            Float64, 'effort_command', lambda m: self.efforts.append(m.data), qos
        )
        from diagnostic_msgs.msg import DiagnosticArray
        self.create_subscription(DiagnosticArray, 'diagnostics', self.diags.append, qos)

    def sample(self, x, v=0.0, age=0.0):
        """Publish a sample at ``x`` m, ``v`` m/s, stamped ``age`` s before now."""
        js = JointState(
            name=['carriage', 'drive'], position=[x, 0.0], velocity=[v, 0.0], effort=[0.0, 0.0]
        )
        js.header.stamp = (self.get_clock().now() - Duration(nanoseconds=int(age * 1e9))).to_msg()
        self.pub.publish(js)


@contextlib.contextmanager
def fed_controller(sim_time=False):
    """
    controller_node with a Feeder in its place of the rig, on one executor.

    (node, feeder, spin_until). ``sim_time``: both nodes on ``/clock``, which the test publishes.
    """
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        clock = [Parameter('use_sim_time', value=sim_time)]
        # one process: no discovery to listen through before the actuator is taken
        ctrl = ControllerNode(context=ctx, parameter_overrides=[
            *clock, Parameter('claim_grace', value=0.0)])
        feed = Feeder(ctx, clock)
        ex = make_executor('events', ctx)
        ex.add_node(ctrl)
        ex.add_node(feed)

        def spin_until(cond, limit=5.0):
            end = time.monotonic() + limit
            while not cond() and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)
            assert cond()
        spin_until(
            lambda: feed.pub.get_subscription_count() > 0
            and ctrl.effort_pub.get_subscription_count() > 0
        )
        yield ctrl, feed, spin_until
        ex.shutdown()
        ctrl.destroy_node()
        feed.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_nonfinite_measurements_and_silence_give_zero_force_and_errors():
    with fed_controller() as (ctrl, feed, spin_until):
        feed.sample(0.0)
        spin_until(lambda: len(feed.efforts) >= 1)
        ctrl.controller.set_reference(1e-3)
        for x, v in [(math.nan, 0.0), (0.0, math.nan), (math.inf, math.nan)]:
            n = len(feed.efforts)
            feed.sample(x, v)
            spin_until(lambda: len(feed.efforts) > n)
            assert math.isfinite(feed.efforts[-1])
            if not math.isfinite(x):
                assert feed.efforts[-1] == 0.0
        spin_until(lambda: any(s.level == b'\x02' and 'non-finite carriage position' in s.message
                               for d in feed.diags for s in d.status))
        n = len(feed.efforts)                                   # now silence: the watchdog
        spin_until(lambda: ctrl.timed_out, limit=2.0)
        spin_until(lambda: len(feed.efforts) > n)
        assert feed.efforts[-1] == 0.0
        spin_until(lambda: any(s.level == b'\x02' and 'no joint_states' in s.message
                               for d in feed.diags for s in d.status))


def test_samples_a_lockstep_rig_went_on_past_get_no_answer():
    """
    Under sim time a sample more than half a period behind ``/clock`` is not answered (WARN).

    Each answer steps a lockstep rig, so an answer to it would keep the controller that far behind
    for good. In real time a sample as old is answered.
    """
    with fed_controller() as (ctrl, feed, spin_until):
        feed.sample(0.0, age=5e-3)
        spin_until(lambda: len(feed.efforts) == 1)
    with fed_controller(sim_time=True) as (ctrl, feed, spin_until):
        clock = feed.create_publisher(ClockMsg, '/clock', 10)
        spin_until(lambda: clock.get_subscription_count() >= 2)

        def at(t):   # sim time t s in both nodes
            clock.publish(ClockMsg(clock=stamp(t)))
            spin_until(lambda: abs(ros_time(ctrl) - t) < 1e-9 and abs(ros_time(feed) - t) < 1e-9)
        at(1.0)
        feed.sample(0.0)
        spin_until(lambda: len(feed.efforts) == 1)
        at(1.005)
        feed.sample(0.0, age=2e-3)   # 2 periods behind: the rig went on without waiting
        spin_until(lambda: any(s.level == b'\x01' and 'behind the lockstep rig' in s.message
                               for d in feed.diags for s in d.status))
        # the WARN goes out from the step that handled the stale sample, after any force of it
        assert ctrl.commands_sent == 1
        feed.sample(0.0)
        spin_until(lambda: len(feed.efforts) == 2)
        assert ctrl.commands_sent == 2


@pytest.mark.parametrize('reading, step, alarm', [
    (None, 0.0, 'no acceleration reading for 50 samples'),
    (0.0, 0.0, ''),
    (0.0, 1e-6, 'acceleration frozen at 0 m/s^2 for 50 samples while the carriage moved'),
])
def test_an_accelerometer_that_stops_or_freezes_is_named_and_an_ideal_one_is_not(
        reading, step, alarm):
    """
    WARN when readings stop coming, or repeat while the carriage moves (a stuck sensor).

    The measurement is then incomplete (two_mass makes no correction without it). An ideal
    accelerometer (a benchmark rig's, no noise) reads 0 for as long as the carriage stands: no
    alarm, however long.
    """
    with fed_controller() as (ctrl, feed, spin_until):
        accel = feed.create_publisher(Float64, 'acceleration', 100)
        spin_until(lambda: accel.get_subscription_count() > 0)
        for k in range(60):
            if reading is not None:   # the reading first, then its sample
                accel.publish(Float64(data=reading + (k == 0)))   # changes once, then repeats
                spin_until(lambda: ctrl.acceleration_came)
            n = len(feed.efforts)
            feed.sample(k * step)
            spin_until(lambda: len(feed.efforts) > n)
        if alarm:
            spin_until(lambda: any(s.level == b'\x01' and alarm in s.message
                                   for d in feed.diags for s in d.status))
        else:
            assert 'measurement' not in ctrl.conditions, ctrl.conditions
            assert not any('acceleration' in s.message for d in feed.diags for s in d.status)


def test_a_controller_waiting_for_its_first_sample_warns_once_and_commands_nothing():
    """Started before the rig (or while discovering it): a WARN after 1 s, no ERROR, no force."""
    with fed_controller() as (ctrl, feed, spin_until):
        spin_until(lambda: any(s.level == b'\x01' and 'no joint_states yet' in s.message
                               for d in feed.diags for s in d.status), limit=3.0)
        assert not feed.efforts
        assert not any(s.level == b'\x02' for d in feed.diags for s in d.status)
        feed.sample(0.0)   # the first sample clears it
        spin_until(lambda: len(feed.efforts) == 1 and 'waiting' not in ctrl.conditions)
