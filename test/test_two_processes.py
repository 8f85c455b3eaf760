"""
rig_node and controller_node as separate processes with their default config files, real time.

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

import numpy as np
import pytest
import rclpy
from conftest import CONFIG, commanding, node_process, stop
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from stickslip_ros.model.sensors import COUNT
from stickslip_ros.ros.common import SAMPLES, passed
from stickslip_ros.testing.harness import make_executor

CARRIAGE_MOVES = (('smc', 5e-4), ('pid_ff', 0.0))   # (mode, target m) in turn
BELT_MOVES = (('two_mass', 5e-4), ('two_mass', 3.5e-3))


@pytest.mark.parametrize(
    'setup',
    [
        pytest.param('two processes', marks=pytest.mark.realtime),
        'stickslip_bringup',
        'belt drive, two processes, lockstep',
    ],
)
def test_reference_steps_end_within_one_count(setup):
    """
    Each move is judged on the last second of 2.5 s of rig time after the reference.

    Rig time is the samples' stamps: wall time in real time, sim time in lockstep.
    """
    moves = CARRIAGE_MOVES
    late_controller = setup.endswith('lockstep')   # started once the lockstep rig runs free
    if setup == 'two processes':
        procs = [node_process('rig_node', CONFIG / 'rig.yaml'),
                 node_process('controller_node', CONFIG / 'controller.yaml')]
    elif setup == 'stickslip_bringup':
        procs = [
            node_process(
                'bringup',
                CONFIG / 'rig.yaml',
                CONFIG / 'controller.yaml',
                'lockstep:=true',
                'use_sim_time:=true',
            )
        ]
    else:   # the controller comes once the rig runs free (below)
        procs = [node_process('rig_node', CONFIG / 'rig_belt.yaml', 'lockstep:=true',
                              'lockstep_start:=free')]
        moves = BELT_MOVES
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        user = Node('user', context=ctx)
        samples, commands = [], []
        user.create_subscription(
            JointState,
            'joint_states',
            lambda m: samples.append(
                (m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, m.position[0])
            ),
            SAMPLES,   # every sample is judged (best effort loses some beside SCHED_FIFO nodes)
        )
        user.create_subscription(
            Float64, 'effort_command', commands.append, qos_profile_sensor_data
        )
        ref = user.create_publisher(
            Float64, 'reference', QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        )
        controller_commands = commanding(user)
        ex = make_executor('events', ctx)
        ex.add_node(user)

        def spin_until(cond, limit=30.0):
            end = time.monotonic() + limit
            while not cond() and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)
            assert cond(), (
                [p.poll() for p in procs],
                f'{len(samples)} samples, {len(commands)} commands, the reference matched '
                f'{ref.get_subscription_count()} times',
            )

        # a lockstep rig free-running while nobody commands it; then the controller
        if late_controller:
            spin_until(lambda: len(samples) > 3000)
            procs.append(
                node_process(
                    'controller_node', CONFIG / 'controller_belt.yaml', 'use_sim_time:=true'
                )
            )
        # the loop is closed once the controller commands and answers the rig's samples
        spin_until(lambda: controller_commands() and ref.get_subscription_count() > 0)
        answered = len(commands)
        spin_until(lambda: len(commands) > answered + 100 and len(samples) > 100)
        client = AsyncParameterClient(user, 'controller')
        spin_until(client.services_are_ready)
        for mode, target in moves:
            future = client.set_parameters([Parameter('mode', value=mode)])
            spin_until(future.done)
            assert future.result().results[0].successful
            t0 = samples[-1][0]   # rig time of the newest sample when the reference goes out
            ref.publish(Float64(data=target))
            spin_until(lambda: samples[-1][0] >= t0 + 2.5)
            last = np.array([x for t, x in samples if t > t0 + 1.5])    # the last second
            assert last.size > 100                                      # the loop really ran
            counts = np.round((last - target) / COUNT)
            assert np.abs(last - target).max() <= COUNT * (1 + 1e-6), (mode, np.unique(counts))
        ex.shutdown()
        user.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        codes = stop(procs)
    assert codes == [0] * len(procs), [p.stderr.read() for p in procs]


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
