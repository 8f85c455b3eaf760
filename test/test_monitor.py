"""
The live stick-slip monitor (issue 20) on the simulated default rig, sensor noise on, without ROS.

The same cycles as the offline metrics, the first ERROR within two cycles of the onset, no false
ERROR while sliding, and the theory's prediction beside it.
"""

import math

import numpy as np
import pytest

from stickslip_ros.rig.config import RigConfig
from stickslip_ros.rig.operating_point import operating_point
from stickslip_ros.rig.sim import SimRig
from stickslip_ros.theory import metrics
from stickslip_ros.theory.monitor import (
    ERROR,
    OK,
    WARN,
    StickSlipMonitor,
    levels,
    prediction,
    status,
)

CFG = RigConfig()
K, M = CFG.belt.stiffness, CFG.carriage.mass
VC = operating_point(CFG, 1e-3).critical_velocity


def drive(fraction: float, seconds: float):
    """
    Return the rig without control, the drive at ``fraction`` v_c from rest.

    The record, the monitor fed with its measured position and speed, the time of its first ERROR,
    and the prediction.
    """
    v = fraction * VC
    op = operating_point(CFG, v)
    predicted = prediction(op.delta_f, K, M, op.alpha, v)
    stick, slip = levels(op.delta_f, K, M, v)
    monitor = StickSlipMonitor(stick, slip)
    sim = SimRig(CFG)
    sim.command(0.0, 0.0)
    n = int(round(seconds / CFG.dt))
    rec = np.empty((3, n))
    first_error = math.nan
    for i in range(n):
        s = sim.step(v, i * CFG.dt)
        rec[:, i] = s.t, s.position, s.velocity
        monitor.update(s.t, s.position, s.velocity)
        if math.isnan(first_error) and status(monitor, predicted, s.t)[0] == ERROR:
            first_error = s.t
    offline = metrics.stick_slip_stats(*rec, v, stick_speed=stick, slip_speed=slip)
    return rec, monitor, first_error, predicted, offline


@pytest.mark.parametrize('fraction', [0.1, 0.5, 0.9])
def test_live_cycles_are_the_offline_ones_and_the_error_comes_within_two_cycles(fraction):
    v = fraction * VC
    period = prediction(
        operating_point(CFG, v).delta_f, K, M, operating_point(CFG, v).alpha, v
    ).period
    rec, monitor, first_error, predicted, offline = drive(fraction, max(4.0, 12 * period))
    assert monitor.cycles == offline.cycles >= 8
    # the run's totals are the offline statistics of the same record; the last cycles within 2 % of
    # them
    assert monitor.total_jump == pytest.approx(offline.jump, rel=1e-9)
    assert monitor.total_period == pytest.approx(offline.period, rel=1e-9)
    assert monitor.jump == pytest.approx(offline.jump, rel=0.02)
    assert monitor.period == pytest.approx(offline.period, rel=0.02)
    # and the theory's exact jump and period within the 2 % the plant's friction model allows
    assert monitor.jump == pytest.approx(predicted.jump, rel=0.02)
    assert monitor.period == pytest.approx(predicted.period, rel=0.02)
    assert (
        predicted.margin == pytest.approx(fraction, rel=1e-6)
        and predicted.a > predicted.a_critical
    )
    # onset: the first break-away; the ERROR once one cycle has completed, within two
    assert monitor.first_break < first_error <= monitor.first_break + 2 * offline.period
    level, message, values = status(monitor, predicted, rec[0, -1])
    assert level == ERROR and 'stick-slip' in message and float(values['cycles']) == offline.cycles


def test_sixty_seconds_of_sliding_above_the_boundary_give_no_error():
    rec, monitor, first_error, predicted, offline = drive(1.3, 60.0)
    assert math.isnan(first_error) and monitor.cycles == offline.cycles == 0
    assert status(monitor, predicted, rec[0, -1])[0] == OK and math.isnan(predicted.jump)
    near = prediction(
        operating_point(CFG, VC).delta_f, K, M, operating_point(CFG, VC).alpha, 1.05 * VC
    )
    assert status(monitor, near, rec[0, -1])[0] == WARN     # within 10 % of the boundary


def test_the_monitor_forgets_a_stick_slip_that_stopped():
    """
    Cycles every 0.1 s, then steady sliding.

    stick-slipping until two periods after the last break-away.
    """
    monitor = StickSlipMonitor(stick_speed=1e-4, slip_speed=2e-3)
    t = x = 0.0
    for cycle in range(5):
        for k in range(100):                      # 40 ms stuck, 60 ms slipping at 5 mm/s
            v = 0.0 if k < 40 else 5e-3
            t += 1e-3
            x += v * 1e-3
            monitor.update(t, x, v)
    assert (
        monitor.cycles == 4
        and monitor.period == pytest.approx(0.1)
        and monitor.jump == pytest.approx(3e-4)
    )
    assert monitor.stuck_fraction == pytest.approx(0.4)
    assert monitor.stick_slipping(t)
    assert monitor.stick_slipping(monitor.t_break + 0.2) and not monitor.stick_slipping(
        monitor.t_break + 0.21
    )


def stick_slip_statuses(rec):
    """(stamp s, DiagnosticStatus) of the rig's stick-slip monitor in a harness record."""
    return [(d.header.stamp.sec + 1e-9 * d.header.stamp.nanosec, s) for d in rec.diagnostics
            for s in d.status if s.name == 'rig: stick_slip']


@pytest.mark.parametrize('fraction', [0.1, 0.5, 0.9])
def test_rig_node_reports_the_stick_slip_it_sees_on_diagnostics_and_stick_slip(fraction):
    """
    The rig in lockstep, the drive at 0.1, 0.5 and 0.9 v_c, sensor noise on.

    An ERROR status within two cycles of the first slip, its jump and period within 2 % of the
    offline metrics of the samples the rig published, the same on the stick_slip topic, at the
    diagnostics rate; at 0.5 v_c the drive then goes to 1.3 v_c: OK again, sliding, with no ERROR
    after the first second of the new speed.
    """
    from stickslip_ros.ros.stick_slip_watch import FIELDS
    from stickslip_ros.testing.harness import Harness
    v = fraction * VC
    op = operating_point(CFG, v)
    stick, slip = levels(op.delta_f, K, M, v)
    seconds = max(4.0, 12 * prediction(op.delta_f, K, M, op.alpha, v).period)
    with Harness() as h:
        h.drive_velocity(v)
        h.run(seconds)
        rec = h.record()
        statuses = stick_slip_statuses(rec)
        errors = [(t, s) for t, s in statuses if s.level == b'\x02']
        assert errors, [s.message for _, s in statuses]
        offline = metrics.stick_slip_stats(rec.t, rec.position, rec.velocity, v, stick_speed=stick,
                                           slip_speed=slip)
        assert offline.cycles >= 8
        moving = np.flatnonzero(rec.velocity > slip)
        # within two cycles of the onset
        assert errors[0][0] <= rec.t[moving[0]] + 2 * offline.period
        last = dict((kv.key, kv.value) for kv in errors[-1][1].values)
        assert float(last['jump_m']) == pytest.approx(offline.jump, rel=0.02)
        assert float(last['period_s']) == pytest.approx(offline.period, rel=0.02)
        assert float(last['margin']) == pytest.approx(fraction, rel=1e-3)
        topic = h.probe.stick_slip[-1]
        assert topic.layout.dim[0].label == ','.join(FIELDS) and len(topic.data) == len(FIELDS)
        assert topic.data[0] == pytest.approx(offline.jump, rel=0.02) and topic.data[-1] == ERROR
        assert topic.data[1] == pytest.approx(offline.period, rel=0.02)
        assert len(h.probe.stick_slip) < seconds / 0.5 + 10  # at the diagnostics rate
        if fraction != 0.5:
            return
        h.drive_velocity(1.3 * VC)
        t_change = h.time
        h.run(6.0)
        late = [s for t, s in stick_slip_statuses(h.record()) if t > t_change + 1.0]
        assert late and all(s.level == b'\x00' for s in late), [s.message for s in late]


def test_rig_node_gives_no_error_in_sixty_seconds_of_sliding_above_the_boundary():
    """
    The rig in lockstep, the drive at 1.3 v_c for 60 s from rest, sensor noise on.

    Not one ERROR (nor a WARN: 1.3 v_c is beyond the 10 % band), the monitor counts no cycle, and
    the samples have none.
    """
    from stickslip_ros.testing.harness import Harness
    v = 1.3 * VC
    op = operating_point(CFG, v)
    stick, slip = levels(op.delta_f, K, M, v)
    with Harness() as h:
        assert (
            h.rig.params.config.sensor.position_noise > 0
            and h.rig.params.config.sensor.acceleration_noise > 0
        )
        h.drive_velocity(v)
        h.run(60.0)
        rec = h.record()
        statuses = stick_slip_statuses(rec)
        assert rec.t[-1] >= 60.0 and len(statuses) >= 100
        assert all(s.level == b'\x00' for _, s in statuses), {
            s.message for _, s in statuses if s.level != b'\x00'
        }
        assert h.rig.stick_slip.monitor.cycles == 0
        offline = metrics.stick_slip_stats(rec.t, rec.position, rec.velocity, v, stick_speed=stick,
                                           slip_speed=slip)
        assert offline.cycles == 0


def test_stickslip_monitor_prints_the_cycles_of_a_bag_per_drive_speed(tmp_path, capsys):
    """
    A bag of the rig at 0.5 v_c for 3 s, then at 1.3 v_c for 2 s (drive_velocity commands in it).

    The tool finds the offline cycles of the first segment and none in the second.
    """
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from stickslip_ros.bag.writer import BagWriter
    from stickslip_ros.tools.monitor import main
    w = BagWriter(tmp_path / 'bag')
    w.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    w.add_topic('/drive_velocity', 'std_msgs/msg/Float64')
    sim = SimRig(CFG)
    sim.command(0.0, 0.0)
    rec, i = [], 0
    for fraction, seconds in ((0.5, 3.0), (1.3, 2.0)):
        w.write(
            '/drive_velocity', i * 1_000_000 + 1, serialize_message(Float64(data=fraction * VC))
        )
        for _ in range(int(seconds / CFG.dt)):
            s = sim.step(fraction * VC, i * CFG.dt)
            i += 1
            js = JointState(name=['carriage', 'drive'], position=[s.position, s.drive_position],
                            velocity=[s.velocity, s.drive_velocity], effort=[0.0, 0.0])
            ns = i * 1_000_000 + 5
            js.header.stamp.sec, js.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            w.write('/joint_states', ns, serialize_message(js))
            rec.append((ns * 1e-9, s.position, s.velocity))
    w.close()
    assert main([str(tmp_path / 'bag')]) == 0
    out = capsys.readouterr().out.splitlines()
    t, x, v = np.array(rec[:3000]).T
    stick, slip = levels(operating_point(CFG, 0.5 * VC).delta_f, K, M, 0.5 * VC)
    offline = metrics.stick_slip_stats(t, x, v, 0.5 * VC, stick_speed=stick, slip_speed=slip)
    heads = [k for k, line in enumerate(out) if line.startswith('drive ')]
    assert len(heads) == 2 and '(0.50 v_c)' in out[heads[0]] and '(1.30 v_c)' in out[heads[1]]
    first, second = out[heads[0]:heads[1]], out[heads[1]:]
    assert sum(line.lstrip().startswith('cycle') for line in first) == offline.cycles >= 15
    summary = next(line for line in first if 'cycles: mean jump' in line)
    assert f'mean jump {offline.jump * 1e3:.4f} mm' in summary
    assert (
        not any(line.lstrip().startswith('cycle') for line in second)
        and 'continuous sliding' in second[1]
    )
    assert (
        main([str(tmp_path / 'nothing')]) == 5 and 'stickslip-monitor:' in capsys.readouterr().err
    )


def test_auto_damping_ends_stick_slip_within_a_second_of_first_error_lets_go_at_drive_stop():
    """
    controller_node idle with active_damping.auto, the drive at 0.5 v_c through drive_velocity.

    The controller's monitor sees the stick-slip, the mode becomes active_damping (its diagnostics
    and the parameter say so) and, one second after the first ERROR, the carriage slides: no
    stick-slip cycle in the rig's samples, and the rig's own monitor says it slides (WARN: below
    v_c, held). The drive stopped, the mode is idle again.
    """
    from stickslip_ros.testing.harness import Harness
    v = 0.5 * VC
    op = operating_point(CFG, v)
    stick, slip = levels(op.delta_f, K, M, v)
    with Harness(controller={'mode': 'idle', 'active_damping.auto': True}) as h:
        h.drive_velocity(v)
        h.spin_until(lambda: h.controller.drive_speed == v)
        h.run(3.0)
        assert h.controller.params.config.mode == 'active_damping'
        rec = h.record()

        def stamped(name):
            return [
                (d.header.stamp.sec + 1e-9 * d.header.stamp.nanosec, s)
                for d in rec.diagnostics
                for s in d.status
                if s.name == name
            ]
        first = min(t for t, s in stamped('controller: stick_slip') if s.level == b'\x02')
        engaged = min(
            t
            for t, s in stamped('controller')
            if dict((kv.key, kv.value) for kv in s.values)['mode'] == 'active_damping'
        )
        assert first <= engaged <= first + 0.05
        after = rec.t > first + 1.0
        late = metrics.stick_slip_stats(rec.t[after], rec.position[after], rec.velocity[after], v,
                                        stick_speed=stick, slip_speed=slip)
        assert late.cycles == 0 and late.stick_phases == 0, late
        # sliding below v_c: a WARN
        rig = [s for t, s in stamped('rig: stick_slip') if t > first + 1.0]
        assert rig and all(
            s.level == b'\x01' and 'undamped theory predicts' in s.message for s in rig
        )
        h.drive_velocity(0.0)
        h.spin_until(lambda: h.controller.params.config.mode == 'idle')
