"""
bag_recorder and the bag reader.

Nothing lost, read back message for message, bad bags reported.
"""

import re
import signal
import struct
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
import yaml
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from stickslip_ros.bag.reader import read_bag
from stickslip_ros.bag.writer import BagError
from stickslip_ros.ros.bag_recorder import BagRecorder
from stickslip_ros.testing.harness import Harness, make_executor, overrides

from conftest import StderrLog, node_process

RELIABLE = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)


def metadata_counts(bag):
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return {
        t['topic_metadata']['name']: t['message_count'] for t in info['topics_with_message_count']
    }


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_recorded_loop_reads_back_message_for_message(tmp_path, storage):
    bag = tmp_path / 'run'

    def recorder(context, parameter_overrides):
        return BagRecorder(context=context, parameter_overrides=parameter_overrides + overrides(
            {'output': str(bag), 'storage': storage}))
    with Harness(rig={'drive.mode': 'force'}, controller={'mode': 'smc'}, nodes=[recorder]) as h:
        rec_node = h.nodes[-1]
        h.spin_until(
            lambda: {'/joint_states', '/effort_command', '/tracking_error'} <= set(rec_node.types)
        )
        h.reference(1e-3)
        h.run(0.5)
        sent = h.record()
    data = read_bag(bag)
    carriage = data.joint('carriage')
    np.testing.assert_array_equal(carriage.position, sent.position)     # every sample, bit for bit
    np.testing.assert_array_equal(carriage.stamp, sent.t)
    np.testing.assert_array_equal(data.scalars['/effort_command'].value, sent.command)
    np.testing.assert_array_equal(data.scalars['/tracking_error'].value, sent.tracking_error)
    counts = metadata_counts(bag)
    assert counts['/joint_states'] == len(sent.t) == 500 and counts['/effort_command'] == 500


class Publisher(Node):
    def __init__(self, context):
        super().__init__('publisher', context=context)
        self.pub = self.create_publisher(JointState, 'joint_states', RELIABLE)


def publish_at_1khz(proc, n: int) -> int:
    """
    Publish joint_states k (position k um, stamp k ms) at about 1 kHz to the recorder ``proc``.

    From k = 0, once its subscription has matched, up to ``n`` or until it has exited, each
    delivered; returns how many were published. A failed check leaves no recorder behind it.
    """
    ctx = Context()
    rclpy.init(context=ctx)
    sent = 0
    try:
        node = Publisher(ctx)
        ex = make_executor('events', ctx)
        ex.add_node(node)
        end = time.monotonic() + 30
        while node.pub.get_subscription_count() == 0 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
        assert node.pub.get_subscription_count() == 1
        time.sleep(0.3)   # the recorder's subscription matched both ways
        t0 = time.monotonic()
        while sent < n and proc.poll() is None:
            js = JointState(name=['carriage'], position=[sent * 1e-6], velocity=[0.0],
                            effort=[0.0])
            js.header.stamp.sec, js.header.stamp.nanosec = sent // 1000, sent % 1000 * 1_000_000
            node.pub.publish(js)
            sent += 1
            while time.monotonic() < t0 + sent * 1e-3:
                pass
        # all delivered before the writer goes
        assert proc.poll() is not None or node.pub.wait_for_all_acked(Duration(seconds=10))
        ex.shutdown()
        node.destroy_node()
    except BaseException:
        proc.kill()
        proc.wait(timeout=30)
        raise
    finally:
        rclpy.try_shutdown(context=ctx)
    return sent


def record_while_publishing(tmp_path, n, stop_signal, **params):
    """
    Publish n joint_states at about 1 kHz into a bag_recorder process.

    Then stop it with a signal.
    """
    bag = tmp_path / 'bag'
    proc = node_process('bag_recorder', f'output:={bag}', 'topics:=[joint_states]',
                        'discovery_period:=0.05', *(f'{k}:={v}' for k, v in params.items()))
    publish_at_1khz(proc, n)
    if stop_signal == signal.SIGKILL:
        time.sleep(float(params.get('flush_period', 1.0)) + 0.5)
    proc.send_signal(stop_signal)
    proc.wait(timeout=30)
    return bag, proc


def full_disk_recording(tmp_path, storage: str, limit: int, flush_period: float):
    """
    Record joint_states at about 1 kHz into a bag_recorder whose files may not exceed ``limit`` B.

    RLIMIT_FSIZE in the child: a write past it fails with EFBIG, as on a full disk. Publishes
    until the recorder has stopped (60 s at most). Returns (bag, exit code, stderr, messages
    published).
    """
    import resource

    def limited():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    bag = tmp_path / f'bag_{storage}_{limit}'
    proc = subprocess.Popen(
        [sys.executable, '-m', 'stickslip_ros.ros.bag_recorder', '--ros-args', '-p',
         f'output:={bag}', '-p', 'topics:=[joint_states]', '-p', f'storage:={storage}', '-p',
         f'flush_period:={flush_period}'],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, preexec_fn=limited)
    sent = publish_at_1khz(proc, 60_000)
    if proc.poll() is None:
        proc.kill()
    proc.wait(timeout=30)
    return bag, proc.returncode, proc.stderr.read(), sent


@pytest.mark.realtime
@pytest.mark.parametrize('stop', [signal.SIGINT, signal.SIGTERM])
def test_interrupt_keeps_every_message_and_closes_the_bag(tmp_path, stop):
    n = 3000
    bag, proc = record_while_publishing(tmp_path, n, stop)
    assert proc.returncode == 0, proc.stderr.read()
    assert metadata_counts(bag) == {'/joint_states': n}
    data = read_bag(bag)
    assert not data.recovered
    np.testing.assert_array_equal(data.joint('carriage').position, np.arange(n) * 1e-6)


@pytest.mark.realtime
@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_killed_recorder_leaves_a_bag_readable_to_the_last_flush(tmp_path, storage):
    n = 2000
    bag, proc = record_while_publishing(
        tmp_path, n, signal.SIGKILL, flush_period=0.2, storage=storage
    )
    assert not (bag / 'metadata.yaml').exists()
    data = read_bag(bag)
    assert data.recovered and f'recovered {n} messages' in data.note
    np.testing.assert_array_equal(data.joint('carriage').position, np.arange(n) * 1e-6)


def test_bad_bags_give_clear_errors(tmp_path):
    with pytest.raises(BagError, match='no such bag'):
        read_bag(tmp_path / 'missing')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match='not a rosbag2 bag'):
        read_bag(tmp_path / 'empty')
    bag, _ = record_while_publishing(tmp_path, 500, signal.SIGINT)
    mcap = next(bag.glob('*.mcap'))
    whole = mcap.read_bytes()
    mcap.write_bytes(whole[:len(whole) // 2])                           # truncated
    with pytest.raises(BagError, match='corrupt or truncated'):
        read_bag(bag)
    mcap.write_bytes(whole[:40] + bytes(len(whole) - 40))               # corrupt
    with pytest.raises(BagError, match='corrupt'):
        read_bag(bag)
    at = whole.index(struct.pack('<d', 250e-6))  # sample 250's carriage position
    flipped = bytes([whole[at] ^ 0x10])
    mcap.write_bytes(whole[:at] + flipped + whole[at + 1:])   # one bit flipped in the data
    with pytest.raises(BagError, match='checksum'):  # not 250e-6 read back wrong
        read_bag(bag)
    (bag / 'metadata.yaml').rename(bag / 'metadata.away')                # and so in a recovery
    with pytest.raises(BagError, match='fails its CRC'):
        read_bag(bag)
    (bag / 'metadata.away').rename(bag / 'metadata.yaml')
    (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: [')
    with pytest.raises(BagError):
        read_bag(bag)


@pytest.mark.realtime
@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_full_disk_stops_the_recording_with_every_flushed_message_in_a_closed_bag(
        tmp_path, storage):
    """
    A file size limit at random points of a recording: one ERROR line and exit code 3.

    The bag opens with rosbags, metadata.yaml and all, and holds exactly the first N messages
    published, N as the line says: every one up to the last flush, none after it.
    """
    from rosbags.rosbag2 import Reader
    from stickslip_ros.ros.bag_recorder import DISK_FULL
    rng = np.random.default_rng(37 + len(storage))
    for limit in rng.integers(40_000, 400_000, size=2):
        bag, code, err, sent = full_disk_recording(tmp_path, storage, int(limit), 0.05)
        assert code == DISK_FULL, err
        assert 'Traceback' not in err, err
        errors = [line for line in err.splitlines() if '[ERROR]' in line]
        assert len(errors) == 1, err
        # the OS's EFBIG, in mcap's words or sqlite3's
        assert ('File too large' if storage == 'mcap' else 'disk I/O error') in errors[0]
        assert 'closed there' in errors[0], errors[0]
        written = int(re.search(r'recording stopped; (\d+) messages written', errors[0])[1])
        assert 0 < written < sent
        with Reader(bag) as reader:
            assert reader.message_count == written
            assert sum(1 for _ in reader.messages()) == written
        data = read_bag(bag)
        assert not data.recovered
        np.testing.assert_array_equal(data.joint('carriage').position, np.arange(written) * 1e-6)


def test_recorder_refuses_to_overwrite(tmp_path):
    (tmp_path / 'taken').mkdir()
    p = subprocess.run(
        [
            sys.executable,
            '-m',
            'stickslip_ros.ros.bag_recorder',
            '--ros-args',
            '-p',
            f'output:={tmp_path / "taken"}',
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2 and 'never overwritten' in p.stderr and 'Traceback' not in p.stderr


@pytest.mark.realtime
def test_recorder_beside_rig_node_holds_what_the_rig_published(tmp_path):
    bag = tmp_path / 'rig'
    rig = node_process('rig_node')
    recorder = node_process('bag_recorder', f'output:={bag}')
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        user = Node('user', context=ctx)
        stamps = []
        user.create_subscription(
            JointState,
            'joint_states',
            lambda m: stamps.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec),
            RELIABLE,
        )
        ex = make_executor('events', ctx)
        ex.add_node(user)

        def spin(seconds, until=lambda: False):
            end = time.monotonic() + seconds
            while time.monotonic() < end and not until():
                ex.spin_once(timeout_sec=0.01)
        spin(30, lambda: user.count_subscribers('/joint_states') >= 2 and len(stamps) > 0)
        spin(0.5)
        first = stamps[-1]                      # from here on both record every sample
        spin(2.0)
        rig.send_signal(signal.SIGINT)
        assert rig.wait(timeout=10) == 0
        spin(0.5)                               # the last samples in flight
        ex.shutdown()
        user.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        rig.kill()
    recorder.send_signal(signal.SIGINT)
    assert recorder.wait(timeout=30) == 0, recorder.stderr.read()
    counts = metadata_counts(bag)
    data = read_bag(bag)
    recorded = data.joint('carriage').stamp  # s; float64 resolves about 0.2 us at today's epoch
    assert counts['/joint_states'] == recorded.size
    published = np.array([s for s in stamps if s >= first]) * 1e-9
    assert published.size > 200                 # the rig ran (its rate is for bench/ to measure)
    # the recorder's reader may match the rig's writer a little later than the listener's did
    # (volatile QoS: what was published before is not delivered); from its first sample on it must
    # hold every one
    start = max(published[0], recorded[0])
    assert start - published[0] < 1.0, (published[0], recorded[0])  # it did start recording
    # to the listener's last sample: the rig's very last one, published as it exits, may reach the
    # recorder and not the listener (a fresh clone: 1,770 kept against 1,769 heard)
    end = published[-1] + 1e-6
    kept = recorded[(recorded >= start - 1e-6) & (recorded <= end)]
    sent = published[published >= start - 1e-6]
    # (a fresh clone: 1,962 kept against 1,963 heard; the rig now waits at exit until its readers
    # have acknowledged what it sent)
    missing = np.setdiff1d(np.round(sent * 1e6), np.round(kept * 1e6)) * 1e-6 - start
    assert sent.size > 200 and kept.size == sent.size, (kept.size, sent.size, missing[:5],
                                                        published[-1] - start)
    np.testing.assert_allclose(kept, sent, rtol=0, atol=1e-6)  # none lost, none extra
    after = recorded[recorded > end]   # only the rig's last few samples, one 1 ms period apart
    steps = np.diff(np.r_[published[-1], after])
    assert after.size <= 5 and np.allclose(steps, 1e-3, atol=1e-5), steps


@pytest.mark.realtime
def test_split_recording_reads_back_whole(tmp_path):
    n = 1500
    bag, proc = record_while_publishing(
        tmp_path, n, signal.SIGINT, split_size=0.03, flush_period=0.1
    )
    assert proc.returncode == 0
    parts = sorted(bag.glob('part_*'))
    assert len(parts) >= 3 and all((p / 'metadata.yaml').exists() for p in parts)
    assert sum(metadata_counts(p).get('/joint_states', 0) for p in parts) == n
    np.testing.assert_array_equal(read_bag(bag).joint('carriage').position, np.arange(n) * 1e-6)


@pytest.mark.realtime
def test_interrupt_while_the_rig_publishes_stops_at_once_with_what_came_in(tmp_path):
    """
    Ctrl-C on a recorder beside the real-time rig.

    It stops, keeps every message it had, adds none.
    """
    bag = tmp_path / 'rig'
    rig = node_process('rig_node')
    recorder = node_process(
        'bag_recorder', f'output:={bag}', 'topics:=[joint_states, acceleration]'
    )
    log = StderrLog(recorder)
    try:
        ctx = Context()
        rclpy.init(context=ctx)
        try:   # until the recorder has had a second of samples
            user = Node('user', context=ctx)
            seen = []
            user.create_subscription(JointState, 'joint_states', seen.append, RELIABLE)
            ex = make_executor('events', ctx)
            ex.add_node(user)
            # a second of samples once the recorder, a process of its own, has its first: its
            # subscription in the graph was not yet data (one run recorded none in a second of
            # samples; another matched the rig 3 s after this node did)
            end = time.monotonic() + 60
            while not log.has('first message on /joint_states') and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)
            assert log.has('recording 2 topics'), str(log)   # none waiting
            assert log.has('first message on /joint_states'), str(log)
            start = len(seen)
            while len(seen) < start + 1000 and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)
            assert len(seen) >= start + 1000
            ex.shutdown()
            user.destroy_node()
        finally:
            rclpy.try_shutdown(context=ctx)
        signalled = time.time_ns()
        recorder.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        assert recorder.wait(timeout=30) == 0
        took = time.monotonic() - t0
        closed = log.first('closed')
    finally:
        rig.send_signal(signal.SIGINT)
        rig.wait(timeout=20)
        recorder.kill()
    counts = metadata_counts(bag)
    assert f': {sum(counts.values())} messages' in closed, (closed, counts)   # written = received
    # about a second of the rig (discovery may take the first samples)
    assert counts['/joint_states'] > 500
    data = read_bag(bag)
    received = data.joint('carriage').t * 1e9      # ns, the recorder's receive times
    assert np.sum(received > signalled + 5e7) == 0  # nothing that came in 50 ms after the signal
    assert took < 5.0, took                # it stopped at once (1 kHz input never goes quiet)


def test_stamped_readings_pair_by_stamp_whatever_order_they_came_in():
    from stickslip_ros.bag.reader import StampedSeries

    stamps = 1.7e9 + np.arange(10) * 1e-3  # s, today's epoch: float64 resolves ~0.2 us
    order = np.array([1, 0, 2, 3, 5, 4, 6, 7, 9, 8])    # received in bursts, out of step
    imu = StampedSeries(np.arange(10) * 1e-3, stamps[order], order * 0.5)
    got = imu.at_stamps(np.append(stamps, stamps[-1] + 1e-3))   # and one sample without a reading
    np.testing.assert_array_equal(got[:10], np.arange(10) * 0.5)
    assert np.isnan(got[10])
