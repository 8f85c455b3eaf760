"""
The rig's real-time sampling thread (issue 14).

Absolute deadlines, a stall counted and the grid kept, the state it shares with the executor's
callbacks (commands, parameters) handed over whole, and the real-time priorities the executables
ask for.
"""

import math
import os
import re
import time

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from conftest import CONFIG, StderrLog, node_process, stop

from stickslip_ros.ros.common import SAMPLES, Asked, seconds
from stickslip_ros.ros.controller_node import ControllerNode
from stickslip_ros.ros.deadline_loop import SPIN, DeadlineLoop
from stickslip_ros.ros.rig_node import RigNode
from stickslip_ros.testing.harness import make_executor

T = 1e-3


class FakeClock:
    """Monotonic time that a sleep advances, and every reading by 1 us (a spin ends)."""

    def __init__(self):
        self.t = 100.0
        self.sleeps = []

    def __call__(self):
        self.t += 1e-6
        return self.t

    def sleep(self, d):
        self.sleeps.append(d)
        self.t += d


def test_a_stall_skips_the_deadlines_it_passed_counts_them_and_keeps_the_grid():
    clock = FakeClock()
    ticks = []

    def work(missed):
        ticks.append((clock.t, missed))
        if len(ticks) == 3:
            clock.t += 3.4 * T               # this tick stalls for 3.4 periods

    loop = DeadlineLoop(T, work, clock=clock, sleep=clock.sleep)
    t0 = clock.t + 1e-6                       # the loop's first reading
    loop.run(lambda: len(ticks) >= 8)
    at = np.array([t for t, _ in ticks]) - t0
    missed = [m for _, m in ticks]
    # deadlines 1, 2, 3; the stall ends at 6.4 T: 4 and 5 are skipped, 6 runs late, then 7, 8, ...
    # on time
    assert missed == [0, 0, 0, 2, 0, 0, 0, 0] and loop.missed == 2 and loop.ticks == 8
    on_time = [0, 1, 2, 4, 5, 6, 7]
    assert np.allclose(at[on_time], (np.array(on_time) + 1 + [0, 0, 0, 2, 2, 2, 2]) * T, atol=3e-6)
    assert at[3] >= 6.4 * T                   # no catch-up burst: the late tick is one tick
    # each sleep ends a spin before its deadline
    assert all(d <= T - SPIN + 1e-9 for d in clock.sleeps)


def test_an_exception_in_the_work_ends_the_loop_and_is_kept():
    def work(missed):
        raise RuntimeError('the device went away')
    loop = DeadlineLoop(T, work)
    loop.start()
    loop.thread.join(5.0)
    assert not loop.alive and loop.failure == 'RuntimeError: the device went away'


def close(ctx: Context, made: dict) -> None:
    """
    Stop the executor and destroy the nodes a test ``made`` (its locals), pass or fail.

    A failed test's nodes had lived on in its traceback, the rig's sampling thread and a rival
    effort_command publisher with them: every later rig of the run counted two commanders and
    applied no command (seven tests failed after one).
    """
    ex = made.get('ex')
    if ex is not None:
        ex.shutdown()
    for name in ('user', 'controller', 'rig'):
        if made.get(name) is not None:
            made[name].destroy_node()
    rclpy.try_shutdown(context=ctx)


@pytest.mark.realtime
def test_commands_and_parameter_changes_from_the_executor_land_whole_between_samples():
    """
    The sampling thread runs while the executor sends commands and parameter changes.

    2000 saturated commands (+-100 N) and 1000 changes of limits.max_effort (20 N <-> 30 N) through
    the parameter service: every sample carries exactly one of the allowed forces, the stamps keep
    the 1 ms grid, and the last change holds. Each change is made slow (0.3 ms with the interpreter
    lock released in the middle): no sample may be taken inside one (without the rig's lock,
    hundreds are).
    """
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        rig = RigNode(context=ctx, parameter_overrides=[Parameter('drive.mode', value='force')])
        sim, inside, torn = rig.clocking.sim, [False], []
        configure, step = sim.configure, sim.step

        def slow_configure(cfg):
            inside[0] = True
            time.sleep(3e-4)                  # another thread may run here
            configure(cfg)
            inside[0] = False

        def watched_step(*args):
            torn.append(inside[0])
            return step(*args)
        sim.configure, sim.step = slow_configure, watched_step
        user = Node('user', context=ctx)
        samples = []
        user.create_subscription(JointState, 'joint_states', samples.append, SAMPLES)
        commands = user.create_publisher(
            Float64,
            'effort_command',
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE),
        )
        client = AsyncParameterClient(user, 'rig')
        ex = make_executor('events', ctx)
        ex.add_node(rig)
        ex.add_node(user)

        def spin_until(cond, limit=60.0):
            end = time.monotonic() + limit
            while not cond() and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)
            assert cond()
        assert client.wait_for_services(10.0)
        spin_until(lambda: len(samples) > 100 and commands.get_subscription_count() > 0)
        for change in range(1000):
            limit = 20.0 if change % 2 else 30.0
            wanted = [Parameter('limits.max_effort', value=limit)]
            asked = Asked(lambda: client.set_parameters(wanted))
            # the sign turns every second change: the carriage stays near the middle
            for _ in range(2):
                commands.publish(Float64(data=100.0 if change // 2 % 2 else -100.0))
            spin_until(asked.done)
            assert asked.answer().results[0].successful
        final = len(samples)
        end = time.monotonic() + 60.0
        while len(samples) < final + 200 and time.monotonic() < end:   # commands go on: no timeout
            commands.publish(Float64(data=100.0))
            ex.spin_once(timeout_sec=0.01)
        assert rig.clocking.loop.alive and not rig.clocking.loop.failure
        assert len(torn) > 1000 and not any(torn)      # no sample inside a parameter change
        efforts = np.array([m.effort[0] for m in samples])
        assert set(np.round(np.abs(efforts), 9)) <= {0.0, 20.0, 30.0}
        assert np.count_nonzero(efforts) > 1000
        # (a zero is the command timeout after a stall of this busy test)
        held = efforts[efforts != 0.0]
        assert np.all(held[-50:] == 20.0)               # the last change (999 is odd: 20 N) holds
        ns = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in samples])
        steps = np.diff(ns) / (T * 1e9)
        # whole periods, in ns
        assert np.allclose(steps, np.round(steps), atol=1e-6) and steps.min() >= 1
        assert rig.samples >= len(samples)
    finally:
        close(ctx, locals())


@pytest.mark.realtime
def test_a_controller_fed_in_one_process_owns_the_actuator_while_it_answers():
    """
    stickslip_bringup's real-time loop: the controller steps on the samples the rig hands over.

    It answers on the sampling thread; effort_command from the topic (7 N here) is not taken
    while it answers, and is once it is disabled (the identification's case), and not again when
    it is enabled. Rig time only advances with samples, so a stall does not let the topic in by
    itself; but the samples a stall delivers late are older than the controller's
    measurement_timeout (0.1 s), and it answers none of them, so then the topic is taken (it
    was, once in a loaded run, at that default). The controller here waits 10 s. Before its
    first answer the topic is taken too.

    The loop runs at 250 Hz (pid, the carriage at rest): ownership does not depend on the
    rate, and at 1 kHz this one process fell behind for good on a slower VM (2026-12-25: a rig
    tick 0.5 ms of work, the sampling thread 5.5 of every 6.5 ticks late; 896 samples reached
    the test's subscription in 60 s and a parameter answer none). 1 kHz is ``make bench``'s.
    """
    rate = 250.0   # Hz
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        rig = RigNode(context=ctx, parameter_overrides=[Parameter('drive.mode', value='force'),
                                                        Parameter('rate_hz', value=rate)])
        controller = ControllerNode(context=ctx, parameter_overrides=[
            Parameter('measurement_timeout', value=10.0), Parameter('rate_hz', value=rate),
            Parameter('mode', value='pid')])
        controller.take_samples_from(rig)
        user = Node('user', context=ctx)
        samples, answers = [], []
        user.create_subscription(JointState, 'joint_states', samples.append, SAMPLES)
        answer_sub = user.create_subscription(Float64, 'effort_command', answers.append, SAMPLES)
        commands = user.create_publisher(
            Float64, 'effort_command', QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        )
        user.create_timer(0.01, lambda: commands.publish(Float64(data=7.0)))   # a rival, 100 Hz
        client = AsyncParameterClient(user, 'controller')
        ex = make_executor('events', ctx)
        for node in (rig, controller, user):
            ex.add_node(node)

        def spin_until(cond, limit=60.0):
            end = time.monotonic() + limit
            while not cond() and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)
            assert cond(), (   # what decides whose force is applied, for a failure's reader
                len(samples), len(answers), rig.clocking.loop.failure,
                f'{rig.commanders()} commanders matched, feeding {rig.feeding()}, controller '
                f'publisher {controller.effort_pub}, applied {applied(len(samples) - 50)}',
            )

        def applied(since):
            return {m.effort[0] for m in samples[since:]}

        def enable(on):
            asked = Asked(lambda: client.set_parameters([Parameter('enabled', value=on)]),
                          attempts=60)   # a late answer (a busy executor) is waited for too
            spin_until(asked.done)
            assert asked.answer().results[0].successful
        assert client.wait_for_services(10.0)
        # before its first answer nothing is fed yet and the topic is the rig's (a fresh clone once
        # applied the rival's 7 N at the first ticks): judged from the tick after that answer
        spin_until(lambda: rig.fed_answer > -math.inf)
        first_fed = rig.fed_answer + rig.params.config.dt
        spin_until(lambda: controller.steps > 2000 and len(samples) > 2000)
        # fed, and the controller's forces told on the topic
        assert controller.sample_subscriptions == [] and sum(a.data != 7.0 for a in answers) > 1000
        # Not needed from here on: with 3 kHz of messages on this process's executor beside the
        # sampling thread (the rig takes its own controller's echo), it fell behind on a busy
        # machine, and an answer of the parameter services queued behind them came after 10 s.
        user.destroy_subscription(answer_sub)
        assert 7.0 not in {m.effort[0] for m in samples if seconds(m.header.stamp) >= first_fed}
        # and the rival is named: a second publisher on effort_command is an ERROR
        spin_until(lambda: rig.ownership)
        why = rig.ownership['ownership'][1]
        assert '/user' in why and '/controller' in why and 'keeps the actuator' in why, why
        enable(False)
        start = len(samples)
        spin_until(lambda: 7.0 in applied(start))
        enable(True)
        start, steps = len(samples), controller.steps
        spin_until(lambda: controller.steps > steps + 1000 and len(samples) > start + 1000)
        assert 7.0 not in applied(len(samples) - 500)
        assert rig.clocking.loop.alive and not rig.clocking.loop.failure
    finally:
        close(ctx, locals())


def policies(pid: int) -> dict[int, tuple[int, int]]:
    """Return each thread of process ``pid``: (scheduling policy, priority), from the OS."""
    out = {}
    for tid in map(int, os.listdir(f'/proc/{pid}/task')):
        try:
            out[tid] = (os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority)
        except ProcessLookupError:   # a thread that has ended since the listing
            pass
    return out


@pytest.mark.skipif(not hasattr(os, 'sched_getscheduler'), reason='Linux scheduling calls')
def test_the_executables_ask_for_real_time_priority_in_real_time_and_say_what_they_got():
    """
    In real time every thread of both processes: the rig's sampling thread highest, the rest below.

    Where the OS refuses SCHED_FIFO they say so and every thread keeps normal priority; a
    controller under use_sim_time (lockstep) does not ask.
    """
    rig = node_process('rig_node', CONFIG / 'rig.yaml', 'drive.mode:=force')
    controller = node_process('controller_node', CONFIG / 'controller.yaml')
    lockstep = node_process('controller_node', 'use_sim_time:=true', 'enabled:=false')
    logs = [StderrLog(p) for p in (rig, controller, lockstep)]
    try:
        # a guard against a hang only: three processes started beside a population study and
        # the suite's other worker on 2 cores had not all logged after 30 s
        deadline = time.monotonic() + 120.0
        said = ('sampling: thread', 'scheduling: ', 'scheduling: ')
        while not all(log.has(s) for log, s in zip(logs, said)) and time.monotonic() < deadline:
            time.sleep(0.05)    # polls the logs; nothing waits on their timing
        assert all(log.has(s) for log, s in zip(logs, said)), [str(log) for log in logs]
        rig_threads, controller_threads = policies(rig.pid), policies(controller.pid)
        lockstep_threads = policies(lockstep.pid)
    finally:
        codes = stop([lockstep, controller, rig])
    assert codes == [0, 0, 0], [str(log) for log in logs]

    def got(log) -> str:
        return re.search(r'scheduling: (.*)', str(log)).group(1)
    permitted = got(logs[1]).startswith('SCHED_FIFO')
    if permitted:
        assert got(logs[1]).startswith('SCHED_FIFO 40 (')
        assert got(logs[0]).startswith('SCHED_FIFO 49 (')
        assert set(controller_threads.values()) == {(os.SCHED_FIFO, 40)}
        assert sorted(set(rig_threads.values())) == [(os.SCHED_FIFO, 49), (os.SCHED_FIFO, 50)]
        assert list(rig_threads.values()).count((os.SCHED_FIFO, 50)) == 1   # the sampling thread
        assert 'sampling: thread, SCHED_FIFO 50' in str(logs[0])
    else:
        assert 'not permitted' in got(logs[1]) and 'not permitted' in got(logs[0])
        for threads in (rig_threads, controller_threads):
            assert {policy for policy, _ in threads.values()} == {os.SCHED_OTHER}
    assert got(logs[2]) == 'normal (use_sim_time)'
    assert {policy for policy, _ in lockstep_threads.values()} == {os.SCHED_OTHER}
