"""rig_node through its topics, parameter services and services, in the launch-free harness."""
import math
import subprocess
import sys
import time

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from stickslip_ros.model.sensors import COUNT
from stickslip_ros.rig.config import RigConfig
from stickslip_ros.rig.operating_point import operating_point
from stickslip_ros.testing.harness import Harness, float64s, joint_arrays
from stickslip_ros.theory import metrics


def call(h, future):
    h.spin_until(future.done)
    return future.result()


def set_params(h, **values):
    return h.set_parameters('rig', values)


def test_stick_slip_through_joint_states_matches_exact_jump():
    op = operating_point(RigConfig(), 0.5 * operating_point(RigConfig(), 1e-3).critical_velocity)
    with Harness() as h:
        h.drive_velocity(op.velocity)
        h.run(3.0)
        rec = h.record()
    assert len(rec.t) == 3000 and np.allclose(np.diff(rec.t), 1e-3)
    late = rec.t > 1.0
    st = metrics.stick_slip_stats(rec.t[late], rec.position[late], rec.velocity[late], op.velocity)
    assert st.stick_phases >= 10 and st.stick_fraction > 0.1       # it really sticks
    assert st.jump == pytest.approx(op.jump, rel=0.05)
    assert np.all(rec.friction[late] <= 10.0 + 1e-6)               # never above break-away Fs


def test_the_probes_bytes_decode_to_the_messages_that_were_sent():
    rng = np.random.default_rng(1)
    values = rng.normal(size=(50, 6)) * 10.0 ** rng.integers(-9, 9, size=(50, 6))
    sent = []
    for i, v in enumerate(values):
        m = JointState(name=['carriage', 'drive'], position=v[:2], velocity=v[2:4], effort=v[4:])
        m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id = i, 7 * i, 'f' * (i % 3)
        sent.append(m)
    for msgs in (sent[:1], [m for m in sent if m.header.frame_id == ''],   # one layout: at once
                 sent):                                                     # mixed: one by one
        t, position, velocity, effort = joint_arrays([serialize_message(m) for m in msgs])
        assert np.array_equal(t, [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
                                  for m in msgs])
        for got, field in ((position, 'position'), (velocity, 'velocity'), (effort, 'effort')):
            assert np.array_equal(got, [getattr(m, field) for m in msgs])
    one = JointState(name=['carriage'], position=[1.5], velocity=[2.5], effort=[3.5])
    assert np.array_equal(joint_arrays([serialize_message(one)] * 3)[1], [[1.5]] * 3)
    data = values[:, 0]
    assert np.array_equal(float64s([serialize_message(Float64(data=x)) for x in data]), data)
    assert float64s([]).size == 0 and joint_arrays([])[0].size == 0


def test_lockstep_is_deterministic():
    runs = []
    for _ in range(2):
        with Harness() as h:
            h.drive_velocity(0.003)
            h.run(0.5)
            runs.append(h.record().position)
    assert np.array_equal(runs[0], runs[1])


def test_parameters_valid_change_applies_invalid_refused_unchanged():
    with Harness() as h:
        ok = set_params(h, **{'friction.coulomb': 6.0, 'friction.static': 9.0})
        assert all(r.successful for r in ok)
        assert (
            h.lockstep.sim.cfg.friction.coulomb == 6.0
            and h.lockstep.sim.plant.mech.friction.static == 9.0
        )
        bad = set_params(h, **{'friction.static': 5.0})        # below coulomb
        assert not bad[0].successful and 'friction.static' in bad[0].reason
        bad = set_params(h, **{'belt.stiffness': -1.0})       # out of its descriptor range
        assert not bad[0].successful and bad[0].reason
        bad = set_params(h, **{'carriage.mass': 3})           # integer for a double
        assert not bad[0].successful
        ro = set_params(h, backend='sim')                      # read-only while running
        assert not ro[0].successful
        # a frictionless LuGre contact: its bristle rate sigma0 |v| / g(v) is 1/0 (it had been
        # taken, and the rig's next sample raised ZeroDivisionError)
        bad = set_params(h, **{'friction.normal_force': 0.0})
        assert not bad[0].successful and 'lugre model needs friction' in bad[0].reason
        # the lightest carriage: an overdamped belt (alpha 7), no stick-slip threshold (the
        # stick-slip monitor's A_c had raised inside the parameter callback)
        assert set_params(h, **{'carriage.mass': 1e-3})[0].successful
        h.run(0.01)
        assert (
            h.lockstep.sim.cfg.friction.static == 9.0
            and h.lockstep.sim.cfg.belt.stiffness == 2.0e4
        )
        assert h.rig.get_parameter('friction.static').value == 9.0


def test_nonfinite_effort_never_reaches_plant_and_reports_error():
    with Harness() as h:
        h.effort(float('nan'))
        h.run(0.05)
        rec = h.record()
        assert np.all(rec.effort == 0.0) and np.all(np.isfinite(rec.position))
        levels = [s.level for d in rec.diagnostics for s in d.status]
        assert b'\x02' in levels
        messages = ' '.join(s.message for d in rec.diagnostics for s in d.status)
        assert 'non-finite' in messages


def test_effort_command_is_applied_saturated_and_estop_latches():
    with Harness(rig={'limits.max_effort': 20.0}) as h:
        h.effort(30.0)
        h.run(0.02)
        assert h.record().effort[-1] == 20.0
        cli = h.probe.create_client(Trigger, 'rig/emergency_stop')
        assert cli.wait_for_service(timeout_sec=10)
        assert call(h, cli.call_async(Trigger.Request())).success
        h.effort(10.0)
        h.run(0.02)
        assert h.record().effort[-1] == 0.0
        reset = h.probe.create_client(Trigger, 'rig/reset')
        assert call(h, reset.call_async(Trigger.Request())).success
        h.effort(10.0)
        h.run(0.02)
        assert h.record().effort[-1] == 10.0


def test_command_timeout_zeroes_force():
    """
    The rig runs free once its commander has gone, and its watchdog zeroes the force.

    First the rig runs free for 3 s: that once stopped its watchdog (an EventsExecutor bug, in
    rig_clocking), and a rig waiting on a commander then waited for ever (here: 37 s, until
    the watchdog's timer came round again).
    """
    with Harness(rig={'command_timeout': 0.01}, timeout=10.0) as h:
        h.run(3.0)
        h.effort(5.0)
        h.run(0.005)
        assert h.record().effort[-1] == 5.0
        h.effort(None)       # the commander goes without a last word: the rig runs free
        h.lockstep.run_until = float('inf')
        h.run(0.05)
        rec = h.record()
        assert rec.effort[-1] == 0.0
        assert any('no effort_command' in s.message for d in rec.diagnostics for s in d.status)


@pytest.mark.parametrize('args, text', [
    (['-p', 'backend:=warp_drive'], "no backend 'warp_drive' (built in: sim"),
    (['-p', 'friction.coulomb:=12.0'], 'friction.static'),
    (['-p', 'rate_hz:=1000'], 'rate_hz'),
])
def test_bad_start_configuration_exits_with_reason(args, text):
    p = subprocess.run([sys.executable, '-m', 'stickslip_ros.ros.rig_node', '--ros-args', *args],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert text in p.stderr and 'Traceback' not in p.stderr


def test_imu_carries_each_samples_acceleration_with_its_stamp():
    got = []

    def listener(context, parameter_overrides):
        node = Node('imu_listener', context=context, parameter_overrides=parameter_overrides)
        node.create_subscription(Imu, 'imu', got.append,
                                 QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE))
        return node
    with Harness(nodes=[listener]) as h:
        h.drive_velocity(0.01)
        h.run(0.3)
        rec = h.record()
    stamps = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in got}
    assert len(got) == len(rec.t) == 300
    for t, a in zip(rec.t, rec.acceleration):   # the same reading, the same stamp as the sample's
        m = stamps[(int(t), int(round((t - int(t)) * 1e9)))]
        assert m.linear_acceleration.x == a and m.header.frame_id == 'carriage'
        assert m.orientation_covariance[0] == -1.0


def test_a_diverging_simulation_is_an_error_at_rest_not_a_crash():
    # a drive of 0.1 g on the default belt: its explicit update diverges at the default 40 us
    # sub-step (2 h (c1 + bd) / md = 52, where 4 is its bound; the sensors had then raised on a NaN
    # position, ending the rig)
    with Harness(rig={'drive.mode': 'force', 'drive.mass': 1e-4},
                 controller={'mode': 'smc'}) as h:
        h.reference(1e-3)
        h.run(0.3)
        r = h.record()
        assert np.all(np.isfinite(r.position)) and h.time == pytest.approx(0.3)
        errors = [s.message for d in r.diagnostics for s in d.status if s.level == b'\x02']
        assert errors and 'diverged' in errors[-1] and 'lower sim.max_substep' in errors[-1]
        # below the bound: 2 h 65 / 1e-4 = 2.6 at 2 us
        assert set_params(h, **{'sim.max_substep': 2e-6})[0].successful
        h.run(0.3)
        r = h.record()
        rig = [s for d in r.diagnostics for s in d.status if s.name == 'rig: actuator']
        # no longer put back at rest: the move ends on its 1 mm target, within a count
        assert rig[-1].level == b'\x00' and abs(r.position[-1] - 1e-3) <= COUNT


def test_a_lockstep_rig_waits_on_a_busy_commander_in_the_loop_while_it_is_there():
    """
    A commander that answered sample by sample and then goes quiet (busy in a fit) holds the rig.

    For as long as its publisher is there, well past LOCKSTEP_WAIT: a run-on would hand it samples
    it never answered (the identification through the motor, in two processes, then aborted on
    a hole in its samples). Once the publisher is gone the rig runs free by itself.
    """
    from stickslip_ros.ros.common import SAMPLES
    from stickslip_ros.ros.rig_clocking import LOCKSTEP_WAIT

    class Commander(Node):
        def __init__(self, **kw):
            super().__init__('commander', **kw)
            self.quiet = False
            self.pub = self.create_publisher(Float64, 'effort_command', SAMPLES)
            self.create_subscription(JointState, 'joint_states', self.answer, SAMPLES)

        def answer(self, msg):
            if not self.quiet:
                self.pub.publish(Float64(data=0.0))
    with Harness(nodes=[Commander]) as h:
        commander = h.nodes[0]
        h.run(0.05)   # 50 samples answered, each stepping the rig
        commander.quiet = True
        samples = h.rig.samples
        h.lockstep.run_until = math.inf
        h.lockstep.start()
        end = time.monotonic() + 3 * LOCKSTEP_WAIT
        h.spin_until(lambda: time.monotonic() > end)
        assert h.rig.samples <= samples + 1   # the sample it waits on, and no more
        commander.destroy_publisher(commander.pub)
        h.spin_until(lambda: h.rig.samples > samples + 100)   # gone: the rig runs on


def test_a_lockstep_rig_started_for_its_commander_holds_at_zero_until_one_hears_it():
    """
    lockstep_start commander: no sample, no /clock, until a commander is there; then t = 1 ms.

    So that a run from the start is the same every time, whenever the commander comes; once in
    the loop every sample waits on its answer, one by one.
    """
    with Harness(rig={'lockstep_start': 'commander'}) as h:
        h.lockstep.run_until = math.inf
        h.lockstep.start()
        end = time.monotonic() + 0.5
        h.spin_until(lambda: time.monotonic() > end)
        assert h.rig.samples == 0
        h.effort(0.0)    # the probe commands: it answers every sample
        h.spin_until(lambda: len(h.probe.raw['joint_states']) > 200)
        t = h.record().t
        assert t[0] == pytest.approx(1e-3) and np.allclose(np.diff(t), 1e-3)
