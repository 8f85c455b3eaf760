"""
Faults injected one at a time, each with the outcome it must have (issue 17).

start-up errors, a reference outside the travel, a fault that lasts, late answers in real time,
a node that hangs on its way out.
"""

import math
import queue
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import rclpy
from builtin_interfaces.msg import Time
from conftest import CONFIG, StderrLog, node_process
from rclpy.context import Context
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from stickslip_ros.model.safety import ERROR, WARN
from stickslip_ros.ros.common import Diagnostics
from stickslip_ros.ros.loop_timing import ANSWERING, LogHistogram, LoopTiming
from stickslip_ros.testing.harness import Harness, make_executor


@pytest.mark.parametrize('content, reason', [
    (None, 'No such file'),
    ('rig:\n  ros__parameters:\n    rate_hz: [1000.0\n', 'not valid YAML (line 4'),
    ('- just\n- a list\n', 'not a ROS parameter file'),
])
def test_a_bad_params_file_is_one_line_and_exit_2(tmp_path, content, reason):
    path = tmp_path / 'rig.yaml'
    if content is not None:
        path.write_text(content)
    proc = node_process('rig_node', path)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, err
    assert (
        err.strip().count('\n') == 0
        and err.startswith('rig_node: --params-file')
        and reason in err
    ), err


def test_unknown_names_in_a_params_file_are_named(tmp_path):
    path = tmp_path / 'typo.yaml'
    path.write_text('controller:\n  ros__parameters:\n    friction:\n      colomb: 7.0\n')
    proc = node_process('controller_node', CONFIG / 'controller.yaml', path)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(line) for line in proc.stderr], daemon=True).start()
    try:
        line = ''
        while 'not parameters of this node' not in line:   # logged once the node is built
            line = lines.get(timeout=60)
        assert 'friction.colomb' in line and 'friction.coulomb' not in line, line
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0


def test_a_reference_outside_the_travel_is_refused_and_the_target_stays():
    with Harness(rig={'drive.mode': 'force'}, controller={'mode': 'pid_ff'}) as h:
        h.reference(1e-3)
        h.run(0.5)
        h.probe.reference_pub.publish(Float64(data=1e308))
        h.run(0.5)
        rec = h.record()
    assert h.controller.reference == 1e-3
    assert abs(rec.position[-1] - 1e-3) <= 5e-6 and np.max(np.abs(rec.effort)) < 50.0
    warned = [
        s
        for d in rec.diagnostics
        for s in d.status
        if s.name == 'controller'
        and s.level == bytes([WARN])
        and 'outside the travel' in s.message
    ]
    assert warned, [s.message for d in rec.diagnostics for s in d.status]


class _Publisher:
    def __init__(self):
        self.sent = []

    def publish(self, msg):
        self.sent.append(msg)


class _Node:
    """Just enough of a node for Diagnostics: its publisher keeps what is sent."""

    def create_publisher(self, *args):
        self.pub = _Publisher()
        return self.pub


def test_a_lasting_fault_whose_text_changes_publishes_once_per_period():
    node = _Node()
    diag = Diagnostics(node, 'rig', period=0.5)

    def sample(t, conditions):
        if diag.due(t, conditions):
            diag.publish(t, Time(), conditions, {})
    for k in range(2000):   # 2 s at 1 kHz, a count in the fault's text that changes every sample
        sample(k * 1e-3, {'nonfinite': (ERROR, f'non-finite effort_command refused ({k} so far)')})
    assert len(node.pub.sent) == 4                     # at 0, 0.5, 1 and 1.5 s, not 2000
    sample(2.1, {'nonfinite': (WARN, 'refused')})       # a level change is news at once
    sample(2.2, {})                                     # and so is the fault going
    assert len(node.pub.sent) == 6
    assert node.pub.sent[-1].status[0].level == b'\x00'


def test_loop_statistics_are_percentiles_to_five_percent_from_a_fixed_histogram():
    rng = np.random.default_rng(0)
    latency = rng.lognormal(np.log(300e-6), 0.8, 50_000)    # s
    hist = LogHistogram()
    for x in latency:
        hist.add(float(x))
    for q in (50, 90, 99):
        assert hist.percentile(q) == pytest.approx(np.percentile(latency, q), rel=0.05)
    assert hist.counts.size == 351                          # fixed, whatever the run's length


def test_loop_health_warns_at_one_late_in_a_thousand_or_a_missed_cycle_errs_above_5_percent():
    """
    1 kHz ticks answered by a controller.

    1 late answer in a second is healthy, 2 a WARN (over 0.1 %), 60 an ERROR (over 5 %); one missed
    cycle is a WARN; one quiet second later the loop is healthy again. A node that commands at its
    own lower rate makes no late answers.
    """
    timing, t = LoopTiming(1e-3), 0.0

    def second(late=0, gap=0.0):
        """
        One second of samples; ``late`` answers come after the next tick.

        One tick ``gap`` s late.
        """
        nonlocal t
        pending = False
        for k in range(1000):
            t += 1e-3 + (gap if k == 500 else 0.0)
            timing.tick(t)
            if pending:                        # the previous sample's answer comes after this tick
                timing.command(t + 1e-4)
            timing.published(t + 2e-4)
            pending = k < late
            if not pending:
                timing.command(t + 5e-4)
    second()
    assert timing.health(t) is None
    for late, gap, level, text in (
        (1, 0.0, None, ''),
        (2, 0.0, WARN, '2 of 1000 samples answered late'),
        (60, 0.0, ERROR, '60 of 1000 samples answered late'),
        (0, 2.2e-3, WARN, '2 cycles missed'),
    ):
        second()                               # a quiet second clears the window
        second(late, gap)
        health = timing.health(t)
        assert (health and health[0]) == level, (late, gap, health)
        assert text in (health[1] if health else ''), health
    second()
    assert timing.health(t) is None and timing.missed == 2 and timing.late == 63
    for _ in range(100):  # the controller stopped: unanswered samples are no late answers
        t += 1e-3
        timing.tick(t)
        timing.published(t)
    assert timing.late == 63 + ANSWERING - 1  # late until ANSWERING periods after the last command
    for k in range(1000):  # a node commanding at 200 Hz answers no sample: no late ones
        t += 1e-3
        timing.tick(t)
        timing.published(t)
        if k % 5 == 0:
            timing.command(t + 5e-4)
    assert timing.late > 63 + ANSWERING and timing.health(t) is None


def test_a_second_clock_publisher_is_named_by_the_lockstep_rig_and_stops_the_harness():
    """
    The rig names the other /clock publisher (WARN); the harness stops with that reason.

    Two clocks would interleave in the harness's nodes: it says which node and what to do.
    """
    def intruder(context, parameter_overrides):
        node = Node('other_sim', context=context)
        node.create_publisher(ClockMsg, '/clock', 10)
        return node
    with Harness(nodes=[intruder]) as h:
        h.spin_until(lambda: 'clock' in h.lockstep.faults())   # the rig's 0.1 s check of the graph
        with pytest.raises(RuntimeError, match='other_sim.*isolated'):
            h.run(0.6)                                         # a status goes out with it
        rec = h.record()
    warned = [s.message for d in rec.diagnostics for s in d.status if s.level == bytes([WARN])]
    assert any('/other_sim' in m and 'ROS_DOMAIN_ID' in m for m in warned), warned


@pytest.mark.realtime
def test_a_stalled_controller_comes_back_without_overshoot():
    """
    SIGSTOP the controller for 1 s at its target, SIGCONT: it commands again and moves on.

    It ignores the samples that went stale and starts a new profile from where the carriage is,
    with no integral from before (issue 17: 515-760 um against a 500 um target): within 2 counts
    of the target until a new one comes, then at the new one (a count) as the move continues.
    Stiction alone holds a carriage within 2 counts; the commands after SIGCONT and the move to
    the next target show the loop came back.

    At 500 Hz (smc's boundary layer widened to stay below the discrete limit m/T): on a slower VM
    (2026-12-25) the 1 kHz pair took 1.9 of the 2 cores, this process at normal priority heard
    401 samples in the 60 s after SIGCONT, and in another run the move after it did not settle
    within a count (3 of 5 runs failed; at 500 Hz 3 of 3 passed in 25-28 s).
    """
    target, after_stall, count = 500e-6, 600e-6, 5e-6
    rig = node_process('rig_node', CONFIG / 'rig.yaml', 'drive.mode:=force', 'rate_hz:=500.0')
    ctrl = node_process('controller_node', CONFIG / 'controller.yaml', 'rate_hz:=500.0',
                        'smc.boundary_layer:=0.02')
    # read as they come: an undrained pipe that fills stops the process at its next log line
    logs = StderrLog(rig), StderrLog(ctrl)
    resumed = math.inf
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        user = Node('user', context=ctx)
        xs: list[tuple[float, float]] = []    # (receive time s, carriage position m)
        efforts: list[float] = []             # receive times of effort_command, s
        user.create_subscription(JointState, 'joint_states',
                                 lambda m: xs.append((time.monotonic(), m.position[0])), 100)
        ref = user.create_publisher(Float64, 'reference', 10)
        ex = make_executor('events', ctx)
        ex.add_node(user)

        def spin(until, limit=60.0):
            end = time.monotonic() + limit
            while not until() and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)
            assert until(), (rig.poll(), ctrl.poll(), len(xs), sum(t > resumed for t, _ in xs),
                             len(efforts), *map(str, logs))

        def settled_at(x):
            return len(xs) > 300 and all(abs(p - x) <= count for _, p in xs[-300:])
        spin(lambda: ref.get_subscription_count() > 0 and len(xs) > 100)
        ref.publish(Float64(data=target))
        spin(lambda: len(xs) > 1500 and settled_at(target))
        ctrl.send_signal(signal.SIGSTOP)
        stopped = time.monotonic()
        spin(lambda: time.monotonic() > stopped + 1.0)
        # the commands are watched only from the stall on: with both 1 kHz topics all along
        # this process, beside two SCHED_FIFO processes, fell behind for good on a busy machine
        command_sub = user.create_subscription(Float64, 'effort_command',
                                               lambda m: efforts.append(time.monotonic()), 1000)
        ctrl.send_signal(signal.SIGCONT)
        resumed = time.monotonic()
        # the loop answers again: a thousand commands (a second at 1 kHz) and readings of the
        # carriage held, however long a busy machine takes to deliver them
        spin(lambda: sum(t > resumed for t in efforts) > 1000
             and sum(t > resumed for t, _ in xs) > 1000)
        user.destroy_subscription(command_sub)
        moved = time.monotonic()
        ref.publish(Float64(data=after_stall))
        spin(lambda: settled_at(after_stall) and xs[-300][0] > moved)
        ex.shutdown()
        user.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        ctrl.send_signal(signal.SIGCONT)
        for p in (ctrl, rig):
            p.send_signal(signal.SIGINT)
            p.wait(timeout=20)
    held = np.array([x for t, x in xs if resumed < t < moved])
    assert np.max(np.abs(held - target)) <= 2 * count, np.max(np.abs(held - target)) / count


HANGS_ON_EXIT = """
import sys, threading
from rclpy.node import Node
from stickslip_ros.ros import runner

class Hangs(Node):
    def __init__(self):
        super().__init__('hangs')
        self.create_timer(0.01, lambda: print('spinning', flush=True))

    def destroy_node(self):
        threading.Event().wait()   # a teardown that never returns

runner.SHUTDOWN_LIMIT = 0.5
sys.exit(runner.run(Hangs, 'hangs', []))
"""


def test_a_node_that_hangs_on_its_way_out_prints_where_and_exits_1():
    proc = subprocess.Popen([sys.executable, '-c', HANGS_ON_EXIT], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline() == 'spinning\n', proc.stderr.read()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
    finally:   # a runner that ignored the signal kept this spinning on a core for half an hour
        proc.kill()
        proc.wait()
    assert proc.returncode == 1, err
    assert 'in destroy_node' in err, err   # the stack of the thread that hung
