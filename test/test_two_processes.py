"""
rig_node and controller_node as two processes from their default files, in real time.

Judged by mechanism (the moves taken and made): the one-count outcome is a benchmark figure.

The two nodes in one process (stickslip_bringup) with the same files, in lockstep; and the paper's
own rig (config/*_belt.yaml: the motor the only actuator, mode two_mass) as two processes in
lockstep, the controller started after the rig has run free for a while (``lockstep_start: free``;
a controller joining a free-running lockstep rig once went unheard: the rig's executor, never
idle, starved its discovery; the rig now rests 1 ms every 10 ms while free-running). With the
parallel tests beside it, that late controller twice never answered: the rig ran on flat out past
it while it ignored the samples queued from the free run; the rig now never runs on past a
commander that is there. As the README starts them (``lockstep_start: commander``), the rig holds
at t = 0 for its controller (test_rig_node; ``bench/lockstep_repeat.py`` for the same parameter
file from 20 runs in two processes).

The belt drive in real time is a benchmark figure (``bench/run.py``, part realtime_moves), not a
test: its loop holds one count only while the answers come within about two samples, and on a
loaded 2-core VM a Python controller cannot promise that (it failed 2 to 8 runs in 8 here, the code
unchanged, as the machine's scheduling noise varied; with its endgame compiled and the processes'
priorities, 8 of 8 in the benchmark, fed and as two processes). In lockstep the same processes are
judged deterministically. So is the bringup. In real time it now feeds the controller on the rig's
sampling thread: its carriage moves ended within one count in 10 of 10 runs of this test's moves
and 8 of 8 of the benchmark's, against 6 of 10 and 4 of 8 through the topics; still a benchmark
figure, since a stall of the VM (a bare sleeping loop misses cycles here) can throw one.
"""

import time
from dataclasses import dataclass

import numpy as np
import pytest
import rclpy
from conftest import CONFIG, node_process, stop
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from stickslip_ros.model.sensors import COUNT
from stickslip_ros.ros.common import SAMPLES, Asked, passed
from stickslip_ros.testing.harness import make_executor

CARRIAGE_MOVES = (('smc', 5e-4), ('pid_ff', 0.0))   # (mode, target m) in turn
BELT_MOVES = (('two_mass', 5e-4), ('two_mass', 3.5e-3))


@dataclass
class Move:
    """One reference step as the test saw it: positions m by rig time s, from the reference on."""

    mode: str
    target: float
    start: float                       # the newest position when the reference went out, m
    samples: list[tuple[float, float]]  # (rig time s after the reference, position m)
    said: dict[str, str]               # the controller's diagnostics values at the end


def moves_through(procs: list, moves, late_controller: str = '', real_time: bool = False):
    """
    Close the loop of node processes ``procs``, then make each (mode, target) of ``moves``.

    The mode is set through the controller's parameter services, the target goes out on
    ``reference``, and 2.5 s of rig time are recorded after it. ``late_controller``: a parameter
    file for a controller_node started once the (lockstep) rig has run free. Rig time is the
    samples' stamps: wall time in real time, sim time in lockstep. Returns the moves.
    """
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        user = Node('user', context=ctx)
        samples, commands, said = [], [], {}

        def watch():
            return user.create_subscription(
                JointState,
                'joint_states',
                lambda m: samples.append(
                    (m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, m.position[0])
                ),
                SAMPLES,   # every sample is judged (best effort loses some beside SCHED_FIFO)
            )
        sample_sub = watch()
        command_sub = user.create_subscription(
            Float64, 'effort_command', commands.append, qos_profile_sensor_data
        )

        def on_status(msg):
            for status in msg.status:
                if status.name == 'controller':
                    said.update({kv.key: kv.value for kv in status.values})
        user.create_subscription(DiagnosticArray, 'diagnostics', on_status, 100)
        ref = user.create_publisher(
            Float64, 'reference', QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        )
        ex = make_executor('events', ctx)
        ex.add_node(user)

        def spin_until(cond, limit=30.0):
            end = time.monotonic() + limit
            while not cond() and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)
            assert cond(), (
                [p.poll() for p in procs],
                f'{len(samples)} samples, {len(commands)} commands, the reference matched '
                f'{ref.get_subscription_count()} times; the controller said {said}',
            )

        # a lockstep rig free-running while nobody commands it; then the controller
        if late_controller:
            spin_until(lambda: len(samples) > 3000)
            procs.append(node_process('controller_node', late_controller, 'use_sim_time:=true'))
        # the loop is closed once the controller commands and answers the rig's samples
        spin_until(lambda: said.get('actuator') == 'commanding'
                   and ref.get_subscription_count() > 0)
        answered = len(commands)
        spin_until(lambda: len(commands) > answered + 100 and len(samples) > 100)
        # The commands are not needed from here on, nor in real time the samples outside a move.
        # The two real-time processes take 1.75 of the 2 cores at SCHED_FIFO; taking 2 kHz of
        # messages in the rest, this one fell behind for good, its queue of events grew (its
        # newest sample stayed 1 s old, its history's depth), and a parameter answer or the
        # controller's diagnostics, queued behind them, came 2-30 s late (over 30 s in a CI run).
        user.destroy_subscription(command_sub)
        if real_time:
            user.destroy_subscription(sample_sub)
        client = AsyncParameterClient(user, 'controller')
        spin_until(client.services_are_ready)
        done = []
        for mode, target in moves:
            asked = Asked(lambda: client.set_parameters([Parameter('mode', value=mode)]),
                          attempts=30)   # a late answer, not only a lost one, is waited for
            spin_until(asked.done)
            assert asked.answer().results[0].successful
            # Rig time when the reference goes out. In real time the wall clock, with the
            # samples watched from a moment before (the newest sample received would be as old
            # as this process lags). In lockstep the rig waits on the controller and this
            # process keeps up: the newest sample's.
            if real_time:
                sample_sub, heard = watch(), len(samples)
                spin_until(lambda: len(samples) > heard)
            t0 = user.get_clock().now().nanoseconds * 1e-9 if real_time else samples[-1][0]
            start, first = samples[-1][1], len(samples)
            ref.publish(Float64(data=target))
            spin_until(lambda: samples[-1][0] >= t0 + 2.5)
            if real_time:
                user.destroy_subscription(sample_sub)
            said.clear()   # the diagnostics after the move
            spin_until(lambda: 'reference_m' in said)
            done.append(Move(mode, target, start,
                             [(t - t0, x) for t, x in samples[first:] if t > t0], dict(said)))
        ex.shutdown()
        user.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        codes = stop(procs)
    assert codes == [0] * len(procs), [p.stderr.read() for p in procs]
    return done


@pytest.mark.parametrize('setup', ['stickslip_bringup', 'belt drive, two processes, lockstep'])
def test_reference_steps_end_within_one_count(setup):
    """Each move is judged on the last second of 2.5 s of rig time after the reference."""
    if setup == 'stickslip_bringup':
        procs = [node_process('bringup', CONFIG / 'rig.yaml', CONFIG / 'controller.yaml',
                              'lockstep:=true', 'use_sim_time:=true')]
        moves = moves_through(procs, CARRIAGE_MOVES)
    else:   # the controller comes once the rig runs free
        procs = [node_process('rig_node', CONFIG / 'rig_belt.yaml', 'lockstep:=true',
                              'lockstep_start:=free')]
        moves = moves_through(procs, BELT_MOVES, late_controller=CONFIG / 'controller_belt.yaml')
    for move in moves:
        last = np.array([x for t, x in move.samples if t > 1.5])    # the last second
        assert last.size > 100                                     # the loop really ran
        counts = np.round((last - move.target) / COUNT)
        assert np.abs(last - move.target).max() <= COUNT * (1 + 1e-6), (
            move.mode, np.unique(counts))


@pytest.mark.realtime
def test_two_processes_from_the_config_files_close_the_loop_in_real_time():
    """
    rig_node and controller_node from their default files: each move is taken and made.

    By mechanism, not by its accuracy: the mode and the reference reach the controller (its
    diagnostics say them), the samples are stamped on the wall clock in whole periods, and the
    carriage goes at least half way to each target. Whether a move ends within one count in real
    time depends on the machine's scheduling (here, with the same code, it failed 1 run in 4 as
    a pid_ff move rang at +-5 mm, where it had passed 10 in 10): that is ``make bench``'s figure
    (part realtime_moves, "carriage, two processes").
    """
    procs = [node_process('rig_node', CONFIG / 'rig.yaml'),
             node_process('controller_node', CONFIG / 'controller.yaml')]
    moves = moves_through(procs, CARRIAGE_MOVES, real_time=True)
    for move in moves:
        taken = move.said['mode'] == move.mode and move.said['reference_m'] == f'{move.target:.9g}'
        assert taken, (move.mode, move.target, move.said)
        t, x = np.array(move.samples).T
        assert t.size > 100 and t.max() >= 2.5   # stamped on the wall clock (sim time: none)
        periods = np.diff(t) / 1e-3   # whole (to the 0.2 us of a float of epoch seconds)
        assert np.allclose(periods, np.round(periods), atol=1e-3) and np.round(periods).min() >= 1
        assert np.abs(x - move.target).min() <= 0.5 * abs(move.start - move.target), move


@pytest.mark.realtime
def test_a_lagging_commander_catches_up_with_a_free_running_lockstep_rig():
    """
    A commander that lags a free-running lockstep rig as it starts commanding takes the loop over.

    It handles a sample in no less than 1 ms and, as controller_node does, answers only the
    samples the rig has not gone on past (``common.passed``). It starts publishing once it has
    ignored 500 samples (a controller slow to start), so that its queue is 1000 samples deep: with
    the rig running on flat out past it after 0.5 s (about 3 samples per ms) it never caught up
    and never answered. Once it has, the rig waits on it again: every sample answered in turn.
    """
    rig = node_process('rig_node', CONFIG / 'rig.yaml', 'lockstep:=true', 'lockstep_start:=free')
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        user = Node('user', context=ctx)
        heard = []
        user.create_subscription(JointState, 'joint_states', heard.append, qos_profile_sensor_data)
        ex = make_executor('events', ctx)
        ex.add_node(user)

        def spin_until(cond, limit=60.0):
            end = time.monotonic() + limit
            while not cond() and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)
            assert cond(), (rig.poll(), len(heard), ignored, len(answered))

        ignored, answered = [0], []   # stamps of the samples answered, s
        spin_until(lambda: len(heard) > 3000)   # the rig runs free
        commander = Node('commander', context=ctx,
                         parameter_overrides=[Parameter('use_sim_time', value=True)])
        effort = []

        def answer(msg):
            time.sleep(1e-3)
            t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            if passed(commander, t, 1e-3) or not effort:
                ignored[0] += 1
            else:
                effort[0].publish(Float64(data=0.0))
                answered.append(t)
        commander.create_subscription(
            JointState, 'joint_states', answer,
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        ex.add_node(commander)
        spin_until(lambda: ignored[0] > 500)
        effort.append(commander.create_publisher(Float64, 'effort_command', 10))
        spin_until(lambda: len(answered) > 1500)
        gaps = np.diff(answered[-500:])
        assert np.allclose(gaps, 1e-3, atol=1e-6), np.unique(np.round(gaps, 6))
        ex.shutdown()
        commander.destroy_node()
        user.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        rig.terminate()
        assert rig.wait(timeout=10) == 0, rig.stderr.read()
