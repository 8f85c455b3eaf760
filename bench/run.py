"""
The benchmarks: every speed figure as a ratio against a baseline measured in the same run.

1. lockstep: rig + controller through the topics in one process (harness), steps/s,
   against a bare rclpy ping-pong on the same executor that carries the loop's nine messages a
   step (and one of the four the loop needs); and the loop with its auxiliary topics decimated
   (publish_decimation 10 on both nodes) against the loop as it is;
2. realtime: a closed smc loop at 1 kHz, rig_node and controller_node as two processes and
   as stickslip_bringup (one process; the controller fed on the rig's sampling thread, and with
   ``--through-topics`` the loop through the topics, thread only), the rig's deadline thread and
   the executor timer it replaced (the baseline), on a quiet machine and with one core kept
   busy by a process the benchmark starts and stops, and two processes with every thread at
   normal priority (loop_priority 0: a machine that grants no SCHED_FIFO): rate,
   sensor-to-command latency p50/p99/max, late and missed cycles (the rig's own diagnostics),
   beside the machine's floor (the deadline loop alone, no work: the cycles any sleeping loop
   misses); and the belt drive (mode two_mass) in real time as two processes and fed in the
   bringup, and the carriage (smc) as two processes (quiet and busy, with and without the
   priorities) and in the bringup fed and through the topics: how many of 8 moves end within
   one count;
3. sim core: the fixed-step plant (compiled kernels), one machine and batches, against scipy
   solve_ivp (Radau, LSODA) at matched accuracy on the LuGre stick-slip case, and against the
   same kernels uncompiled (NUMBA_DISABLE_JIT=1, part sim_core_uncompiled); and the live
   stick-slip monitor's CPU per sample;
4. bag: a bag of 1 million joint_states (and 1 million accelerometer readings) of identification
   runs: read_bag and the whole stickslip-identify against a bare rosbags loop, peak memory;
5. study: the control study's sensitivity part serial and on a local Dask cluster, wall time
   (and whether the results are the same).

Nothing fails on a threshold. Run: make bench (python bench/run.py [--quick]); the table
is printed and written as JSON (--json, default bench-results.json).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from scipy.integrate import solve_ivp
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64

from stickslip_ros.bag.writer import BagWriter
from stickslip_ros.identification.experiments import simulate_suite
from stickslip_ros.model.plant import Mechanics, Plant
from stickslip_ros.model.sensors import COUNT
from stickslip_ros.params import with_changes
from stickslip_ros.rig.config import RigConfig
from stickslip_ros.rig.operating_point import operating_point
from stickslip_ros.rig.sim import SimRig
from stickslip_ros.ros.deadline_loop import DeadlineLoop
from stickslip_ros.ros.loop_timing import LoopTiming
from stickslip_ros.testing.harness import Harness, make_executor
from stickslip_ros.theory.monitor import StickSlipMonitor, levels

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
EXECUTORS = ('single', 'events')


# --- 1. lockstep closed loop against the transport limit ------------------------------------
def joints() -> JointState:
    return JointState(
        name=['carriage', 'drive'], position=[0.0, 0.0], velocity=[0.0, 0.0], effort=[0.0, 0.0]
    )


class Ping(Node):
    """
    Publishes what the rig publishes per step, the next step when the answer comes.

    ``full``: all five of the rig's messages (/clock, acceleration, imu, joint_states,
    friction_force); else the three a controller needs.
    """

    def __init__(self, context, steps, full: bool):
        super().__init__('ping', context=context)
        self.steps, self.done, self.full = steps, 0, full
        self.finished = Future()   # spun to as the harness spins to its pause
        self.clock = self.create_publisher(Clock, '/bench_clock', QOS)
        self.joints = self.create_publisher(JointState, 'bench_joint_states', QOS)
        self.accel = self.create_publisher(Float64, 'bench_acceleration', QOS)
        self.imu = self.create_publisher(Imu, 'bench_imu', QOS)
        self.friction = self.create_publisher(Float64, 'bench_friction', QOS)
        self.create_subscription(Float64, 'bench_effort', self.answer, QOS)

    def send(self):
        self.clock.publish(Clock())
        self.accel.publish(Float64(data=0.0))
        if self.full:
            self.imu.publish(Imu())
        self.joints.publish(joints())
        if self.full:
            self.friction.publish(Float64(data=0.0))

    def answer(self, msg):
        self.done += 1
        if self.done < self.steps:
            self.send()
        else:
            self.finished.set_result(True)


class Pong(Node):
    """Answers each joint_states with the effort; ``full``: and the controller's three more."""

    def __init__(self, context, full: bool):
        super().__init__('pong', context=context)
        self.full = full
        self.pub = self.create_publisher(Float64, 'bench_effort', QOS)
        self.aux = [self.create_publisher(Float64, f'bench_aux{i}', QOS) for i in range(2)]
        self.state = self.create_publisher(JointState, 'bench_reference_state', QOS)
        self.create_subscription(JointState, 'bench_joint_states', self.answer, QOS)
        self.create_subscription(Float64, 'bench_acceleration', lambda m: None, QOS)

    def answer(self, msg):
        self.pub.publish(Float64(data=1.0))
        if self.full:
            self.state.publish(joints())
            for p in self.aux:
                p.publish(Float64(data=0.0))


def ping_pong(kind: str, steps: int, full: bool) -> float:
    """Steps/s of the ping-pong: 9 messages a step when ``full``, else 4."""
    ctx = Context()
    rclpy.init(context=ctx)
    ping, pong = Ping(ctx, steps, full), Pong(ctx, full)
    ex = make_executor(kind, ctx)
    ex.add_node(ping)
    ex.add_node(pong)
    while ping.joints.get_subscription_count() == 0 or pong.pub.get_subscription_count() == 0:
        ex.spin_once(timeout_sec=0.01)
    t0 = time.perf_counter()
    ping.send()
    ex.spin_until_future_complete(ping.finished, timeout_sec=600.0)   # none: may spin for ever
    rate = steps / (time.perf_counter() - t0)
    ex.shutdown()
    ping.destroy_node()
    pong.destroy_node()
    rclpy.try_shutdown(context=ctx)
    return rate


def lockstep(kind: str, seconds: float, decimation: int = 1) -> float:
    """Steps/s of the harness's smc loop, the auxiliary topics on 1 step in ``decimation``."""
    rig = {'drive.mode': 'force', 'publish_decimation': decimation}
    controller = {'mode': 'smc', 'publish_decimation': decimation}
    with Harness(rig=rig, controller=controller, executor=kind) as h:
        h.reference(1e-3)
        h.run(0.1)
        t0 = time.perf_counter()
        h.run(seconds)
        return seconds * 1000 / (time.perf_counter() - t0)


# --- 2. real time: two processes and the one-process bringup, thread and timer loops, quiet and
# busy ----
# 'normal priority': every thread of both processes at normal priority (loop_priority 0), as
# where the OS grants no SCHED_FIFO
REALTIME_SETUPS = (
    'two processes', 'two processes, normal priority', 'bringup', 'bringup via topics'
)
# the rig's deadline thread, and the executor timer it replaced (the baseline)
LOOPS = ('thread', 'timer')
LOADS = ('quiet', 'one core busy')


def realtime(setup: str, loop: str, load: str, seconds: float) -> dict:
    """
    Return the rig's own figures over ``seconds`` of a closed 1 kHz smc loop.

    They are differences of its diagnostics.
    """
    config = Path(__file__).resolve().parents[1] / 'config'
    params = Path(tempfile.mkdtemp()) / 'loop.yaml'
    priority = '    loop_priority: 0\n' if setup.endswith('normal priority') else ''
    params.write_text(f'/**/rig:\n  ros__parameters:\n    loop: {loop}\n{priority}'
                      + (f'/**/controller:\n  ros__parameters:\n{priority}' if priority else ''))
    files = [
        '--params-file',
        str(config / 'rig.yaml'),
        '--params-file',
        str(config / 'controller.yaml'),
        '--params-file',
        str(params),
    ]
    modules = ['bringup'] if setup.startswith('bringup') else ['rig_node', 'controller_node']
    extra = ['--through-topics'] if setup == 'bringup via topics' else []
    busy = (
        [subprocess.Popen([sys.executable, '-c', 'while True: pass'])] if load != 'quiet' else []
    )
    procs = [
        subprocess.Popen(
            [sys.executable, '-m', f'stickslip_ros.ros.{m}', *extra, '--ros-args', *files],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        for m in modules
    ]
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node('bench_monitor', context=ctx)
    diags, commands = [], [0]
    node.create_subscription(DiagnosticArray, 'diagnostics', diags.append, QOS)
    node.create_subscription(
        Float64, 'effort_command', lambda m: commands.__setitem__(0, commands[0] + 1), QOS
    )
    ex = make_executor('events', ctx)
    ex.add_node(node)

    def spin(duration, until=lambda: False):
        end = time.monotonic() + duration
        while time.monotonic() < end and not until():
            ex.spin_once(timeout_sec=0.01)

    def rig_status():
        return [
            (
                d.header.stamp.sec + d.header.stamp.nanosec * 1e-9,
                {kv.key: kv.value for kv in s.values},
            )
            for d in diags[first:]
            for s in d.status
            if s.name == 'rig: actuator'
        ]
    # the loop is closed (and the start-up is a second behind)
    spin(60, lambda: commands[0] > 1000)
    first = len(diags)
    spin(5.0, lambda: len(rig_status()) >= 1)
    start = rig_status()[0]
    first = len(diags)
    spin(seconds)
    spin(5.0, lambda: len(rig_status()) >= 1)
    end = rig_status()[-1]
    for p in procs + busy:
        p.terminate()
    for p in procs + busy:
        p.wait(timeout=20)
    spin(0.2)
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    (t_a, a), (t_b, b) = start, end
    out = {'seconds': t_b - t_a, 'sampling': b.get('sampling', '')}
    for key in ('samples', 'late_commands', 'missed_cycles'):
        out[key] = float(b[key]) - float(a[key])
    out['rate_hz'] = out['samples'] / out['seconds']
    for key in ('latency_p50_us', 'latency_p99_us', 'latency_max_us', 'period_jitter_p99_us',
                'period_jitter_max_us'):   # over the whole run
        out[key] = float(b.get(key, 'nan'))
    return out


def wake_floor(load: str, seconds: float) -> dict:
    """
    Return the machine's own floor: the rig's deadline loop with no work, SCHED_FIFO 50 if granted.

    Its ticks counted as the rig counts its samples' (a tick more than 1.5 periods after the
    previous one missed the cycles between). No loop that sleeps can miss fewer.
    """
    busy = (
        [subprocess.Popen([sys.executable, '-c', 'while True: pass'])] if load != 'quiet' else []
    )
    timing = LoopTiming(1e-3)
    loop = DeadlineLoop(1e-3, lambda missed: timing.tick(), priority=50, name='floor')
    loop.start()
    time.sleep(seconds)
    loop.stop()
    for p in busy:
        p.terminate()
        p.wait(timeout=20)
    return {'ticks': loop.ticks, 'missed_cycles': timing.missed, 'sampling': loop.scheduling,
            'worst_interval_ms': timing.worst_interval * 1e3}


# the moves in real time: (the processes, each a module with its files and -p parameters; the
# targets in turn, m), as test_two_processes makes them in lockstep
MOVE_SETUPS = {
    'carriage, two processes': (
        (('rig_node', ['rig.yaml'], ['loop:={loop}']),
         ('controller_node', ['controller.yaml'], ['mode:=smc'])), (5e-4, 0.0)),
    'carriage, two processes, normal priority': (
        (('rig_node', ['rig.yaml'], ['loop:={loop}', 'loop_priority:=0']),
         ('controller_node', ['controller.yaml'], ['mode:=smc', 'loop_priority:=0'])),
        (5e-4, 0.0)),
    'belt drive, two processes': (
        (('rig_node', ['rig_belt.yaml'], ['loop:={loop}']),
         ('controller_node', ['controller_belt.yaml'], ['mode:=two_mass'])),
        (5e-4, 3.5e-3),
    ),
    'belt drive, bringup': (
        (('bringup', ['rig_belt.yaml', 'controller_belt.yaml'], ['rig:loop:={loop}']),),
        (5e-4, 3.5e-3),
    ),
    'carriage, bringup': (
        (('bringup', ['rig.yaml', 'controller.yaml'], ['rig:loop:={loop}']),), (5e-4, 0.0)),
    'carriage, bringup via topics': (
        (('bringup --through-topics', ['rig.yaml', 'controller.yaml'], ['rig:loop:={loop}']),),
        (5e-4, 0.0),
    ),
}


def real_time_moves(setup: str, loop: str, moves: int, load: str = 'quiet') -> dict:
    """
    Return how many of ``moves`` real-time moves of 2.5 s end within one count.

    Over their last second; ``setup`` one of :data:`MOVE_SETUPS` (the paper's rig,
    config/*_belt.yaml in mode two_mass, or the carriage in smc), the rig's loop ``loop``,
    ``load`` one of :data:`LOADS`.
    """
    busy = (
        [subprocess.Popen([sys.executable, '-c', 'while True: pass'])] if load != 'quiet' else []
    )
    config = Path(__file__).resolve().parents[1] / 'config'
    nodes, targets = MOVE_SETUPS[setup]
    procs = []
    for command, files, params in nodes:
        module, *flags = command.split()
        args = [sys.executable, '-m', f'stickslip_ros.ros.{module}', *flags, '--ros-args']
        for f in files:
            args += ['--params-file', str(config / f)]
        for p in params:
            args += ['-p', p.format(loop=loop)]
        procs.append(subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node('bench_mover', context=ctx)
    samples = []
    node.create_subscription(JointState, 'joint_states', lambda m: samples.append(
        (m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, m.position[0])), QOS)
    ref = node.create_publisher(Float64, 'reference', QOS)
    ex = make_executor('events', ctx)
    ex.add_node(node)

    def spin_until(cond, limit=60.0):
        end = time.monotonic() + limit
        while not cond() and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
        return cond()
    worst = []
    if spin_until(lambda: len(samples) > 1000 and ref.get_subscription_count() > 0):
        for k in range(moves):
            target = targets[k % len(targets)]
            t0 = samples[-1][0]
            ref.publish(Float64(data=target))
            if not spin_until(lambda: samples[-1][0] >= t0 + 2.5):
                break
            worst.append(max(abs(x - target) for t, x in samples if t > t0 + 1.5) / COUNT)
    for p in procs + busy:
        p.terminate()
    for p in procs + busy:
        p.wait(timeout=20)
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    return {'moves': len(worst), 'within_one_count': sum(w <= 1 + 1e-6 for w in worst),
            'worst_counts': max(worst, default=float('nan'))}


# --- 3. simulation core against solve_ivp ---------------------------------------------------
T_SIM = 1.2
REPEATS = 3   # timings of the plant against the solvers: the best of this many
V_DRIVE = 0.5 * operating_point(RigConfig(), 1e-3).critical_velocity


def period(t, v):
    """Return the mean stick-slip period in s, over upward crossings of half the drive speed."""
    i = np.flatnonzero((v[:-1] < 0.5 * V_DRIVE) & (v[1:] >= 0.5 * V_DRIVE))
    tc = t[i] + (0.5 * V_DRIVE - v[i]) / (v[i + 1] - v[i]) * (t[i + 1] - t[i])
    return np.diff(tc)[1:].mean()


def solve(method: str, rtol: float):
    mech = Mechanics()
    t0 = time.perf_counter()
    sol = solve_ivp(
        Plant(mech).rhs,
        (0, T_SIM),
        [0, 0, 0, 0, 0],
        method=method,
        rtol=rtol,
        atol=[rtol * 1e-3, rtol * 1e-2, rtol * 1e-6, rtol * 1e-3, rtol * 1e-3],
        args=(0.0, V_DRIVE),
        dense_output=True,
    )
    el = time.perf_counter() - t0
    tt = np.arange(0, T_SIM, 1e-5)
    return el, period(tt, sol.sol(tt)[1])


def plant_rate(seconds: float = T_SIM) -> tuple[float, float, np.ndarray]:
    """
    One machine at stick-slip for ``seconds``.

    (steps/s, wall s per simulated s, carriage speed record).
    """
    plant = Plant(Mechanics())
    n = int(seconds / plant.dt)
    vv = np.zeros(n + 1)
    t0 = time.perf_counter()
    for i in range(n):
        plant.step(0.0, V_DRIVE)
        vv[i + 1] = plant.state.v
    el = time.perf_counter() - t0
    return n / el, el / seconds, vv


def batch_rate(m: int) -> float:
    """Machine-steps/s of a batch of ``m`` machines."""
    bp = Plant(with_changes(Mechanics(), {'carriage.mass': np.full(m, 5.0)}))
    steps = 100 if m <= 1000 else 20
    t0 = time.perf_counter()
    for _ in range(steps):
        bp.step(0.0, V_DRIVE)
    return m * steps / (time.perf_counter() - t0)


def sim_core(batch_sizes=(100, 10000)) -> dict:
    _, p_ref = solve('Radau', 1e-10)
    # each side timed at its best of three: on this shared VM one run of either swung 30 %
    rate, wall, vv = min((plant_rate() for _ in range(REPEATS)), key=lambda r: r[1])
    el = wall * T_SIM
    ours_err = abs(period(np.arange(vv.size) * 1e-3, vv) / p_ref - 1)
    out = {'plant_steps_per_s': rate, 'plant_period_error': ours_err, 'plant_s_per_sim_s': wall}
    for method in ('Radau', 'LSODA'):
        # the loosest that is as accurate as ours, on two tolerances a decade (on one a decade,
        # the plant's 2.8e-4 of 2026-12-17 met Radau at 1e-5 where 3e-5 was as accurate and
        # 15 % faster)
        for rtol in (1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 1e-8, 1e-9):
            el_ivp, p = solve(method, rtol)
            if abs(p / p_ref - 1) <= ours_err:
                break
        el_ivp = min([el_ivp] + [solve(method, rtol)[0] for _ in range(REPEATS - 1)])
        out[f'{method}_rtol'] = rtol
        out[f'{method}_period_error'] = abs(p / p_ref - 1)
        out[f'{method}_s_per_sim_s'] = el_ivp / T_SIM
        out[f'speedup_vs_{method}'] = el_ivp / el
    # a closed loop changes the input every sample: solve_ivp restarted per 1 ms sample
    mech_rhs, y, t_end = Plant(Mechanics()).rhs, [0.0, 0.0, 0.0, 0.0, 0.0], 0.2
    t0 = time.perf_counter()
    for k in range(int(t_end / 1e-3)):
        sol = solve_ivp(
            mech_rhs,
            (k * 1e-3, (k + 1) * 1e-3),
            y,
            method='LSODA',
            rtol=out['LSODA_rtol'],
            atol=[out['LSODA_rtol'] * f for f in (1e-3, 1e-2, 1e-6, 1e-3, 1e-3)],
            args=(0.0, V_DRIVE),
        )
        y = sol.y[:, -1]
    out['LSODA_per_sample_s_per_sim_s'] = (time.perf_counter() - t0) / t_end
    out['speedup_vs_LSODA_per_sample'] = (
        out['LSODA_per_sample_s_per_sim_s'] / out['plant_s_per_sim_s']
    )
    for m in batch_sizes:
        out[f'batch_{m}_machine_steps_per_s'] = batch_rate(m)
        out[f'batch_{m}_vs_one_machine'] = (
            out[f'batch_{m}_machine_steps_per_s'] / out['plant_steps_per_s']
        )
    out.update(monitor_cost())
    return out


def monitor_cost(seconds: float = 20.0) -> dict:
    """
    CPU per sample of the live stick-slip monitor, against the plant's own step.

    Over a recorded stick-slip run (0.5 v_c, default rig).
    """
    cfg = RigConfig()
    op = operating_point(cfg, V_DRIVE)
    sim = SimRig(cfg)
    sim.command(0.0, 0.0)
    samples = [sim.step(V_DRIVE, i * cfg.dt) for i in range(int(seconds / cfg.dt))]
    monitor = StickSlipMonitor(*levels(op.delta_f, cfg.belt.stiffness, cfg.carriage.mass, V_DRIVE))
    t0 = time.process_time()
    for s in samples:
        monitor.update(s.t, s.position, s.velocity)
    cost = (time.process_time() - t0) / len(samples)
    return {'monitor_us_per_sample': cost * 1e6, 'monitor_cycles': monitor.cycles}


# --- 5. the studies on a local Dask cluster ------------------------------------------------------
def study_times(machines: int) -> dict:
    """Wall s of the control study's sensitivity part, serial and on a local cluster."""
    from stickslip_ros.tools import control_study as study
    from stickslip_ros.tools.cluster import available, run_jobs
    jobs = [(c, machines) for c in study.SENSITIVITY.values()]
    out = {'machines': machines, 'jobs': len(jobs), 'workers': os.cpu_count()}
    t0 = time.perf_counter()
    serial = run_jobs(study.sensitivity_job, jobs, serial=True)
    out['serial_s'] = time.perf_counter() - t0
    if available():
        t0 = time.perf_counter()
        spread = run_jobs(study.sensitivity_job, jobs, label='sensitivity')
        out['cluster_s'] = time.perf_counter() - t0
        out['identical'] = all(np.array_equal(a.worst, b.worst) for a, b in zip(serial, spread))
    return out


# --- 4. bag pipeline --------------------------------------------------------------------------
def make_bag(path: Path, n: int) -> None:
    """
    Return a bag of ``n`` joint_states (and as many acceleration readings).

    The identification run of the default rig, repeated end to end with advancing stamps, as a long
    recording of experiments is.
    """
    data, _ = simulate_suite(RigConfig())
    rows = len(data)
    frames = []
    for k in range(rows):  # serialise each sample once; the stamp bytes are patched per repetition
        js = JointState(
            name=['carriage', 'drive'],
            position=[data.position[k], data.drive_position[k]],
            velocity=[data.velocity[k], data.drive_velocity[k]],
            effort=[data.effort[k], 0.0],
        )
        frames.append(
            (serialize_message(js), serialize_message(Float64(data=float(data.acceleration[k]))))
        )
    w = BagWriter(path)
    w.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    w.add_topic('/acceleration', 'std_msgs/msg/Float64')
    span = rows + 1000   # samples per repetition, with a second of rest between runs
    for i in range(n):
        rep, k = divmod(i, rows)
        t_ns = (rep * span + k + 1) * 1_000_000
        js = bytearray(frames[k][0])
        js[4:12] = struct.pack('<iI', *divmod(t_ns, 1_000_000_000))
        w.write('/acceleration', t_ns - 1000, frames[k][1])
        w.write('/joint_states', t_ns, bytes(js))
    w.close()


READERS = {
    'read_bag': (
        'from stickslip_ros.bag.reader import read_bag; n = sum(read_bag(P).counts.values())'
    ),
    'stickslip_identify': (
        'from stickslip_ros.tools.identify import main; import tempfile, os\n'
        'd = tempfile.mkdtemp(); assert main([P, "-q", "-o", os.path.join(d, "x.yaml"), '
        '"--plot", ""]) == 0\nn = N'
    ),
    'bare': (
        'from rosbags.rosbag2 import Reader; from stickslip_ros.bag.writer import TYPESTORE as T\n'
        'n = 0\nwith Reader(P) as r:\n    for c, t, d in r.messages():\n'
        '        T.deserialize_cdr(d, c.msgtype); n += 1'
    ),
}


def bag_read(path: Path, reader: str, messages: int) -> tuple[float, float]:
    """(messages/s, peak resident memory MB) of one reader in a fresh process."""
    code = (
        f'import resource, time\nP = {str(path)!r}\nN = {messages}\nt0 = '
        f'time.perf_counter()\n{READERS[reader]}\n'
        'el = time.perf_counter() - t0\n'
        'print(n / el, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)'
    )
    out = subprocess.run(
        [sys.executable, '-c', code], capture_output=True, text=True, check=True
    ).stdout.split()
    return float(out[-2]), float(out[-1])


def bag(n: int) -> dict:
    path = Path(tempfile.mkdtemp()) / 'bench'
    make_bag(path, n)
    out = {'joint_states': n, 'messages': 2 * n}
    for reader in READERS:
        rate, mem = bag_read(path, reader, 2 * n)
        out[f'{reader}_msg_per_s'], out[f'{reader}_peak_mb'] = rate, mem
    out['read_bag_vs_bare'] = out['read_bag_msg_per_s'] / out['bare_msg_per_s']
    out['stickslip_identify_vs_bare'] = out['stickslip_identify_msg_per_s'] / out['bare_msg_per_s']
    return out


PARTS = ('lockstep', 'wake_floor', 'realtime', 'realtime_moves', 'sim_core', 'sim_core_uncompiled',
         'bag', 'study')


def run_part(part: str, quick: bool) -> dict:
    """One benchmark part; each runs in a fresh process so that none slows the next."""
    if part == 'lockstep':
        out = {}
        seconds, steps = (1.0, 1000) if quick else (5.0, 5000)
        for kind in EXECUTORS:
            loop, lean = lockstep(kind, seconds), lockstep(kind, seconds, decimation=10)
            full, bare = ping_pong(kind, steps, True), ping_pong(kind, steps, False)
            out[kind] = {'loop_steps_per_s': loop, 'ping_pong_per_s': full,
                         'ping_pong_4_per_s': bare, 'ratio': loop / full,
                         'decimated_steps_per_s': lean, 'decimated_ratio': lean / loop}
        return out
    if part == 'realtime':
        return {f'{setup}, {loop}, {load}': realtime(setup, loop, load, 3.0 if quick else 30.0)
                for setup in REALTIME_SETUPS for load in LOADS for loop in LOOPS
                if setup in ('two processes', 'bringup') or loop == 'thread'}
    if part == 'wake_floor':
        return {load: wake_floor(load, 3.0 if quick else 30.0) for load in LOADS}
    if part == 'realtime_moves':   # the carriage's with the thread only, and loaded too
        return {f'{setup}, {loop}, {load}': real_time_moves(setup, loop, 2 if quick else 8, load)
                for setup in MOVE_SETUPS for loop in LOOPS for load in LOADS
                if (setup == 'belt drive, two processes' and load == 'quiet')
                or (setup != 'belt drive, two processes' and loop == 'thread'
                    and (load == 'quiet' or 'two processes' in setup))}
    if part == 'study':
        return study_times(10 if quick else 40)
    if part == 'sim_core':
        return sim_core((100,) if quick else (100, 10000))
    # run with NUMBA_DISABLE_JIT=1: the same kernels as plain Python
    if part == 'sim_core_uncompiled':
        return {
            'plant_steps_per_s': plant_rate(0.3)[0],
            'batch_100_machine_steps_per_s': batch_rate(100),
        }
    return bag(100_000 if quick else 1_000_000)


def table(results: dict) -> list[tuple[str, str, str, str]]:
    rows = []
    for kind, r in results['lockstep'].items():
        rows.append((f'lockstep loop, {kind} executor', f'{r["loop_steps_per_s"]:,.0f} steps/s',
                     f'ping-pong of 9 msgs {r["ping_pong_per_s"]:,.0f}/s', f'{r["ratio"]:.2f}'))
        rows.append((f'  ping-pong of the 4 needed, {kind}', f'{r["ping_pong_4_per_s"]:,.0f}/s',
                     f'9 msgs {r["ping_pong_per_s"]:,.0f}/s',
                     f'{r["ping_pong_4_per_s"] / r["ping_pong_per_s"]:.2f}'))
        rows.append((f'  lockstep, aux topics 1 in 10, {kind}',
                     f'{r["decimated_steps_per_s"]:,.0f} steps/s',
                     f'every step {r["loop_steps_per_s"]:,.0f}', f'{r["decimated_ratio"]:.2f}'))
    for load, r in results['wake_floor'].items():
        rows.append(
            (
                f'real time 1 kHz, the deadline loop alone (the machine\'s floor), {load}',
                f'{r["missed_cycles"]:.0f} missed',
                f'of {r["ticks"] + r["missed_cycles"]:.0f} periods',
                f'{r["missed_cycles"] / (r["ticks"] + r["missed_cycles"]):.2%} missed, worst '
                f'{r["worst_interval_ms"]:.1f} ms',
            )
        )
    for name, r in results['realtime'].items():
        setup, loop, load = name.rsplit(', ', 2)
        rows.append(
            (
                f'real time 1 kHz, {setup}, {loop} '
                f'loop{" (baseline)" if loop == "timer" else ""}, {load}',
                f'{r["rate_hz"]:.1f} Hz',
                'rate 1000 Hz',
                f'{r["rate_hz"] / 1000:.4f}',
            )
        )
        rows.append(
            (
                '  latency p50 / p99 / max',
                f'{r["latency_p50_us"]:.0f} / {r["latency_p99_us"]:.0f} / '
                f'{r["latency_max_us"]:.0f} us',
                'period 1000 us',
                f'{r["latency_p99_us"] / 1000:.3f} (p99)',
            )
        )
        rows.append(
            (
                f'  late, missed in {r["seconds"]:.0f} s',
                f'{r["late_commands"]:.0f}, {r["missed_cycles"]:.0f}',
                f'of {r["samples"]:.0f} samples',
                f'{r["late_commands"] / r["samples"]:.2%} late, '
                f'{r["missed_cycles"] / r["samples"]:.2%} missed',
            )
        )
    for name, r in results['realtime_moves'].items():
        setup, loop, load = name.rsplit(', ', 2)
        rows.append(
            (
                f'{setup}, real time, {loop} loop, {load}',
                f'{r["within_one_count"]} of ' f'{r["moves"]} moves within one count',
                f'worst {r["worst_counts"]:.0f} counts',
                f'{r["within_one_count"] / max(r["moves"], 1):.2f}',
            )
        )
    s = results['sim_core']
    u = results['sim_core_uncompiled']
    rows.append(('plant, one machine', f'{s["plant_steps_per_s"]:,.0f} steps/s',
                 f'period error {s["plant_period_error"]:.1e}', ''))
    rows.append(
        (
            '  vs the same kernels uncompiled',
            f'{s["plant_steps_per_s"]:,.0f} steps/s',
            f'{u["plant_steps_per_s"]:,.0f} steps/s',
            f'{s["plant_steps_per_s"] / u["plant_steps_per_s"]:.1f}x',
        )
    )
    for method in ('Radau', 'LSODA'):
        rows.append(
            (
                f'  vs solve_ivp {method} (rtol {s[method + "_rtol"]:g})',
                f'{s[method + "_s_per_sim_s"] * 1e3:.0f} ms per sim s',
                f'error {s[method + "_period_error"]:.1e}',
                f'{s["speedup_vs_" + method]:.2f} speed ratio',
            )
        )
    rows.append(('  vs LSODA restarted every 1 ms sample',
                 f'{s["LSODA_per_sample_s_per_sim_s"] * 1e3:.0f} ms per sim s',
                 'as a closed loop needs', f'{s["speedup_vs_LSODA_per_sample"]:.2f} speed ratio'))
    for key in s:
        if key.startswith('batch_') and key.endswith('_machine_steps_per_s'):
            m = key.split('_')[1]
            rows.append(
                (
                    f'plant, batch of {m}',
                    f'{s[key]:,.0f} machine-steps/s',
                    'vs one machine',
                    f'{s[f"batch_{m}_vs_one_machine"]:.1f}x',
                )
            )
    rows.append(
        (
            f'stick-slip monitor, {s["monitor_cycles"]} cycles',
            f'{s["monitor_us_per_sample"]:.2f} us per sample',
            'plant step',
            f'{s["monitor_us_per_sample"] * 1e-6 * s["plant_steps_per_s"]:.3f}',
        )
    )
    rows.append(
        (
            'plant, batch of 100, uncompiled',
            f'{u["batch_100_machine_steps_per_s"]:,.0f} machine-steps/s',
            'compiled',
            f'{u["batch_100_machine_steps_per_s"] / s["batch_100_machine_steps_per_s"]:.3f}',
        )
    )
    st = results['study']
    if 'cluster_s' in st:
        rows.append((f'study (sensitivity, {st["jobs"]} x {st["machines"]} machines), local Dask '
                     f'cluster of {st["workers"]}', f'{st["cluster_s"]:.1f} s',
                     f'serial {st["serial_s"]:.1f} s'
                     + ('' if st['identical'] else ' (results differ!)'),
                     f'{st["serial_s"] / st["cluster_s"]:.2f}x'))
    b = results['bag']
    bare = f'bare rosbags {b["bare_msg_per_s"]:,.0f} msg/s, {b["bare_peak_mb"]:.0f} MB'
    rows.append((f'read_bag, {b["joint_states"]:,} joint_states + acceleration',
                 f'{b["read_bag_msg_per_s"]:,.0f} msg/s, {b["read_bag_peak_mb"]:.0f} MB', bare,
                 f'{b["read_bag_vs_bare"]:.2f}'))
    rows.append(
        (
            'stickslip-identify, same bag (read + fit)',
            f'{b["stickslip_identify_msg_per_s"]:,.0f} msg/s, '
            f'{b["stickslip_identify_peak_mb"]:.0f} MB',
            bare,
            f'{b["stickslip_identify_vs_bare"]:.2f}',
        )
    )
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument(
        '--quick', action='store_true', help='short runs (a smoke test of the benchmarks)'
    )
    ap.add_argument('--json', default='bench-results.json')
    # internal: one part, JSON on stdout
    ap.add_argument('--part', choices=PARTS, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.part:
        print(json.dumps(run_part(args.part, args.quick)))
        return 0
    results: dict = {'machine': {'python': platform.python_version(), 'cpus': os.cpu_count(),
                                 'platform': platform.platform()}}
    for part in PARTS:
        t0 = time.monotonic()
        cmd = [sys.executable, __file__, '--part', part] + (['--quick'] if args.quick else [])
        env = {**os.environ, 'NUMBA_DISABLE_JIT': '1' if part == 'sim_core_uncompiled' else '0'}
        out = subprocess.run(cmd, capture_output=True, text=True, check=True, env=env).stdout
        results[part] = json.loads(out.strip().splitlines()[-1])
        print(f'  {part}: {time.monotonic() - t0:.0f} s', file=sys.stderr)
    rows = table(results)
    head = ('benchmark', 'measured', 'baseline', 'ratio')
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    print('| ' + ' | '.join(h.ljust(w) for h, w in zip(head, widths)) + ' |')
    print('|' + '|'.join('-' * (w + 2) for w in widths) + '|')
    for r in rows:
        print('| ' + ' | '.join(c.ljust(w) for c, w in zip(r, widths)) + ' |')
    Path(args.json).write_text(json.dumps(results, indent=2))
    print(f'\n{results["machine"]}; JSON in {args.json}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
