"""
The bag pipeline: messages lost by bag_recorder on Ctrl-C, and read speed against bare rosbags.

1. joint_states at 1 kHz for --seconds (default 30) into a bag_recorder process,
   then SIGINT: published against recorded (metadata.yaml and read back).
2. The same bag read by stickslip_ros.bag.reader.read_bag against a bare
   rosbags loop (Reader.messages + typestore.deserialize_cdr) on the same bag,
   best of 3: messages per second and the ratio.
Run: python bench/bag_pipeline.py [--seconds 30]
"""

import argparse
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import rclpy
import yaml
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState

from stickslip_ros.bag.reader import read_bag
from stickslip_ros.bag.writer import TYPESTORE
from stickslip_ros.testing.harness import make_executor


def record(bag: Path, seconds: float) -> int:
    proc = subprocess.Popen(
        [
            sys.executable,
            '-m',
            'stickslip_ros.ros.bag_recorder',
            '--ros-args',
            '-p',
            f'output:={bag}',
            '-p',
            'topics:=[joint_states]',
            '-p',
            'discovery_period:=0.05',
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node('bench_publisher', context=ctx)
    pub = node.create_publisher(
        JointState, 'joint_states', QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
    )
    ex = make_executor('events', ctx)
    ex.add_node(node)
    while pub.get_subscription_count() == 0:
        ex.spin_once(timeout_sec=0.01)
    time.sleep(0.3)
    n = int(seconds * 1000)
    t0 = time.monotonic()
    for i in range(n):
        js = JointState(name=['carriage', 'drive'], position=[i * 1e-6, 0.0], velocity=[0.0, 0.0],
                        effort=[0.0, 0.0])
        js.header.stamp = node.get_clock().now().to_msg()
        pub.publish(js)
        while time.monotonic() < t0 + (i + 1) * 1e-3:
            pass
    pub.wait_for_all_acked(Duration(seconds=10))   # all delivered before the writer goes
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=60)
    return n


def bare(bag: Path) -> int:
    n = 0
    with Reader(bag) as reader:
        for conn, _, data in reader.messages():
            TYPESTORE.deserialize_cdr(data, conn.msgtype)
            n += 1
    return n


def best(fn, *args, repeat=3) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn(*args)
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument('--seconds', type=float, default=30.0)
    args = ap.parse_args()
    bag = Path(tempfile.mkdtemp()) / 'bench'
    published = record(bag, args.seconds)
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    in_meta = meta['message_count']
    read = read_bag(bag).counts['/joint_states']
    print(f'loss on SIGINT: published {published}, metadata.yaml {in_meta}, read back {read}, '
          f'lost {published - read}')
    t_bare, t_ours = best(bare, bag), best(read_bag, bag)
    print(
        f'read {read} joint_states: bare rosbags loop {read / t_bare:,.0f} msg/s, read_bag '
        f'{read / t_ours:,.0f} '
        f'msg/s: {t_bare / t_ours:.2f}x the baseline'
    )
    return 0


if __name__ == '__main__':
    sys.exit(main())
