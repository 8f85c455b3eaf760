"""
The serial backend.

The protocol alone, then rig_node against the board emulator over a pty, real time.

End to end: the loop closed with controller_node gives the sim backend's result within sensor
noise. Faults (corrupt frames, a stalled board, the port vanishing): ERROR on diagnostics and zero
force while they last, and the link recovers when the board is back.
"""

import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from conftest import CONFIG, node_process, stop
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from stickslip_ros.backends.serial import protocol as proto
from stickslip_ros.model.sensors import COUNT
from stickslip_ros.ros.common import SAMPLES
from stickslip_ros.testing.harness import make_executor
from stickslip_ros.tools.serial_stress import stress

RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


# --- the protocol ---------------------------------------------------------------------------
def test_crc_is_ccitt_false():
    assert proto.crc16(b'123456789') == 0x29B1


def test_frames_round_trip_through_garbage_and_count_what_was_lost():
    p = proto.Parser()
    frames = [
        proto.Frame(proto.SAMPLE, seq, (1000 * seq, seq, -seq, 0.5, 2.0, 0.01, proto.ENABLED))
        for seq in (1, 2, 5)
    ]
    spoiled = bytearray(frames[1].encode())
    spoiled[10] ^= 0x40
    stream = b'\x00\xa5junk' + frames[0].encode() + bytes(spoiled) + frames[2].encode()
    got = p.feed(stream[:7]) + p.feed(stream[7:])           # split anywhere: the parser buffers
    assert [m.carriage_counts for m in got] == [1, 5]
    assert p.bad == 1 and p.lost == 3  # the spoiled frame, and seq 2..4 missing
    cmd = proto.Parser().feed(proto.Frame(proto.COMMAND, 9, (1.5, -0.002, 1)).encode())[0]
    assert cmd == proto.Command(1.5, pytest.approx(-0.002), True)


# --- processes --------------------------------------------------------------------------------
def emulator(link, *args):
    return subprocess.Popen(
        [
            sys.executable,
            '-m',
            'stickslip_ros.backends.serial.emulator',
            '--link',
            str(link),
            '--params-file',
            str(CONFIG / 'rig.yaml'),
            *args,
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def wait_for(path, limit=10.0):
    end = time.monotonic() + limit
    while not path.exists() and time.monotonic() < end:
        time.sleep(0.02)
    assert path.exists()


class User:
    """Listens to joint_states and the rig's diagnostics; publishes reference or effort_command."""

    def __init__(self):
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = Node('user', context=self.ctx)
        self.samples, self.diag, self.stamps, self.commands = [], [], [], []
        # every sample, as the recorder takes them: best effort, this process (at normal priority
        # beside the rig and controller at SCHED_FIFO) once heard 460 of a second's 1000
        self.node.create_subscription(JointState, 'joint_states', self._sample, SAMPLES)
        self.node.create_subscription(Float64, 'effort_command', self.commands.append,
                                      qos_profile_sensor_data)
        self.node.create_subscription(DiagnosticArray, 'diagnostics', lambda m: self.diag.extend(
            (time.monotonic(), s) for s in m.status if s.name == 'rig: actuator'), RELIABLE)
        self.ref = self.node.create_publisher(Float64, 'reference', RELIABLE)
        self.effort = None
        self.ex = make_executor('events', self.ctx)
        self.ex.add_node(self.node)

    def _sample(self, m: JointState) -> None:
        self.samples.append((time.monotonic(), m.position[0], m.effort[0]))
        self.stamps.append(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec)   # rig time, s

    def spin(self, seconds, every=None):
        end = time.monotonic() + seconds
        next_pub = 0.0
        while time.monotonic() < end:
            if every is not None and time.monotonic() >= next_pub:
                every()
                next_pub = time.monotonic() + 0.01
            self.ex.spin_once(timeout_sec=0.002)

    def spin_until(self, cond, limit=20.0, every=None):
        end = time.monotonic() + limit
        while not cond() and time.monotonic() < end:
            self.spin(0.05, every)
        assert cond()

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def hold_half_a_millimetre(rig_params, controller_params=()) -> np.ndarray:
    """
    Carriage readings of a second of rig time, from 1.5 s after an smc move to 0.5 mm on.

    From rig_node and controller_node with these parameters; rig time is the samples' stamps.
    The second is the first that holds within a count, if one comes within 30 s of wall time,
    else the last: on a busy 2-core machine a stall of the real-time loop once threw the
    carriage 5-10 mm off before it came back (the loop's timing is issue 14's), which is not
    what this test is about. (In three fresh clones it never came back: the controller process,
    at normal priority and starved, answered a sample in five and its smc chattered at the force
    limit, 6 mm about the target; the executables now ask for SCHED_FIFO, test_realtime_loop.)
    """
    procs = [node_process('rig_node', CONFIG / 'rig.yaml', *rig_params),
             node_process('controller_node', CONFIG / 'controller.yaml', 'mode:=smc',
                          *controller_params)]
    user = User()
    try:
        # samples here, and the loop closed: the controller answers (a lockstep rig that nobody
        # answers yet runs free, and once ran 1.5 s of rig time past the reference before the
        # controller had it)
        user.spin_until(lambda: len(user.samples) > 200 and len(user.commands) > 200
                        and user.ref.get_subscription_count() > 0)
        user.ref.publish(Float64(data=5e-4))
        t0 = user.stamps[-1]
        user.spin_until(lambda: user.stamps[-1] >= t0 + 2.5, limit=30.0)

        def last_second() -> np.ndarray:
            end = user.stamps[-1]
            tail = [x for (_, x, _), t in zip(user.samples[-3000:], user.stamps[-3000:])
                    if max(t0 + 1.5, end - 1.0) < t <= end]
            return np.array(tail)
        deadline = time.monotonic() + 30.0
        while (np.abs(last_second() - 5e-4).max() > COUNT * (1 + 1e-6)
               and time.monotonic() < deadline):
            user.spin(0.05)
        return last_second()
    finally:
        user.close()
        codes = stop(procs)
        assert codes == [0, 0], [p.stderr.read() for p in procs]


@pytest.mark.realtime
def test_serial_backend_closes_the_loop_as_the_sim_backend_does(tmp_path):
    link = tmp_path / 'board'
    board = emulator(link)
    try:
        wait_for(link)
        serial = hold_half_a_millimetre(['backend:=serial', f'serial.port:={link}'])
    finally:
        stop([board])
    # the reference in lockstep: in real time it once made a 7.5 mm excursion after a stall of
    # the busy test machine, which is not what this test is about
    sim = hold_half_a_millimetre(['lockstep:=true'], ['use_sim_time:=true'])
    for last in (serial, sim):
        # the loop ran (a starved observer loses samples from its history: 460 of 1000 once)
        assert last.size > 100
        assert np.abs(last - 5e-4).max() <= COUNT * (1 + 1e-6)  # within 1 count, as the spec asks
    assert abs(serial.mean() - sim.mean()) <= COUNT  # same result within sensor noise


# the fault starts when the test signals the board, once rig_node commands through it
@pytest.mark.realtime
@pytest.mark.parametrize('fault, args', [
    ('corrupt', ['--corrupt', '0.05', '--corrupt-until', '1.5']),
    ('stalled', ['--stall-at', '0', '--stall-for', '1.5']),
    ('link', ['--vanish-at', '0']),
])
def test_link_faults_zero_the_force_raise_error_and_recover(tmp_path, fault, args):
    link = tmp_path / 'board'
    procs = [emulator(link, '--faults-on-signal', *args)]
    wait_for(link)
    procs.append(
        node_process(
            'rig_node',
            CONFIG / 'rig.yaml',
            'backend:=serial',
            f'serial.port:={link}',
            'serial.reconnect_period:=0.1',
        )
    )
    user = User()
    push = user.node.create_publisher(Float64, 'effort_command', RELIABLE)

    def command():   # 3 N on the carriage, below break-away: it stays where it is
        push.publish(Float64(data=3.0))

    def applied():
        return [
            float(dict((kv.key, kv.value) for kv in s.values)['applied_effort_N'])
            for _, s in user.diag[-3:]
        ]
    try:
        user.spin_until(
            lambda: any(abs(e - 3.0) < 1e-9 for _, _, e in user.samples[-5:]), every=command
        )
        procs[0].send_signal(signal.SIGUSR1)   # the fault, now
        user.spin_until(
            lambda: any(s.level == b'\x02' and fault in s.message for _, s in user.diag[-3:]),
            limit=10.0,
            every=command,
        )
        error = [s for _, s in user.diag if s.level == b'\x02' and fault in s.message][-1]
        assert 'zero force' in error.message
        # nothing reaches the actuator: the next check of the link (10 ms) writes zero (a sample
        # taken just before the fault may still report the force written at it)
        user.spin_until(
            lambda: user.diag[-1][1].level == b'\x02' and applied()[-1] == 0.0,
            limit=2.0,
            every=command,
        )
        if fault == 'link':  # the board comes back on its port
            procs.append(emulator(link))
        user.spin_until(
            lambda: user.diag and user.diag[-1][1].level == b'\x00', limit=15.0, every=command
        )
        user.spin_until(
            lambda: any(abs(e - 3.0) < 1e-9 for _, _, e in user.samples[-5:]), every=command
        )
    finally:
        user.close()
        stop(procs)


def test_nidaqmx_backend_without_the_library_or_device_says_so_and_exits_non_zero():
    p = subprocess.run(
        [
            sys.executable,
            '-m',
            'stickslip_ros.ros.rig_node',
            '--ros-args',
            '-p',
            'backend:=nidaqmx',
        ],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert p.returncode != 0
    assert 'nidaqmx' in p.stderr and (
        'pip install nidaqmx' in p.stderr or 'no NI-DAQmx device' in p.stderr
    )
    assert 'Traceback' not in p.stderr


@pytest.mark.realtime
def test_rig_node_survives_the_board_killed_while_commands_stream_at_2_khz():
    """
    The board SIGKILLed 5 times (bench/serial_stress.py does 100).

    The node lives, the force goes to zero and comes back on each new board: every kill is seen
    zeroed and every new board applied (the tool gives up on a cycle after 30 s). How soon is a
    figure, not judged here: seen through diagnostics in this process, the delivery is included,
    and beside the real-time rig on a busy machine it took 489 ms once where the rig zeroes at
    serial.timeout (50 ms; 4 of those 5 kills within it). bench/serial_stress.py measures it.
    """
    result = stress(5, CONFIG / 'rig.yaml', rate_hz=2000.0)
    assert result.rig_exit is None and not result.failure, result.summary(0.05)
    assert result.cycles == len(result.to_zero) == len(result.to_back) == 5, result.summary(0.05)
