"""
Kill the serial board under a running rig_node again and again while commands stream.

``python -m stickslip_ros.tools.serial_stress --cycles 100`` (``bench/``):
rig_node on the ``serial`` backend against the board emulator, an
``effort_command`` of 3 N at ``--rate`` Hz; each cycle SIGKILLs the emulator,
times the rig's ERROR with zero force (from its ``diagnostics``), starts a new
emulator and waits until the rig applies the command again. Prints the
figures; exit 1 if rig_node died or a cycle did not come back.
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ..ros.common import SAMPLES, seconds
from ..ros.runner import make_executor

COMMAND = 3.0   # N on the carriage: below break-away, so the carriage stays where it is


@dataclass
class StressResult:
    cycles: int = 0                                          # kills done
    # s from each kill to the rig's ERROR at zero force
    to_zero: list[float] = field(default_factory=list)
    # s from each new board to the command applied again
    to_back: list[float] = field(default_factory=list)
    rig_exit: int | None = None                              # None: rig_node still ran at the end
    failure: str = ''                                        # why a cycle did not complete

    def summary(self, timeout: float) -> str:
        z, b = np.array(self.to_zero) * 1e3, np.array(self.to_back)
        lines = [
            f'{self.cycles} kills of the board; rig_node '
            + ('alive' if self.rig_exit is None else f'exited with {self.rig_exit}')
        ]
        if z.size:
            lines.append(
                f'zero force after a kill: median {np.median(z):.0f} ms, max {z.max():.0f} ms; '
                f'{np.sum(z <= timeout * 1e3)}/{z.size} within serial.timeout '
                f'({timeout * 1e3:.0f} ms)'
            )
        if b.size:
            lines.append(
                f'command applied again after a new board: median {np.median(b):.2f} s, max '
                f'{b.max():.2f} s'
            )
        if self.failure:
            lines.append(f'stopped: {self.failure}')
        return '\n'.join(lines)


def _emulator(link: Path, params_file: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [
            sys.executable,
            '-m',
            'stickslip_ros.backends.serial.emulator',
            '--link',
            str(link),
            '--params-file',
            str(params_file),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def stress(cycles: int, params_file: Path, rate_hz: float = 2000.0, timeout: float = 0.05,
           limit: float = 30.0) -> StressResult:
    """
    Run ``cycles`` kill-and-restart cycles (see the module).

    ``limit`` s per wait before giving up.
    """
    result = StressResult()
    with tempfile.TemporaryDirectory() as tmp:
        link = Path(tmp) / 'board'
        board = _emulator(link, params_file)
        end = time.monotonic() + limit
        while not link.exists() and time.monotonic() < end:   # rig_node opens the port at start
            time.sleep(0.01)
        rig = subprocess.Popen(
            [
                sys.executable,
                '-m',
                'stickslip_ros.ros.rig_node',
                '--ros-args',
                '--params-file',
                str(params_file),
                '-p',
                'backend:=serial',
                '-p',
                f'serial.port:={link}',
                '-p',
                'serial.reconnect_period:=0.05',
                '-p',
                f'serial.timeout:={timeout}',
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        ctx = Context()
        rclpy.init(context=ctx)
        try:
            node = Node('stress', context=ctx)
            # (stamp s, carriage effort N) of the board's samples; (time, level, applied) of the
            # rig's status
            applied, status = [], []
            node.create_subscription(
                JointState,
                'joint_states',
                lambda m: applied.append((seconds(m.header.stamp), m.effort[0])),
                SAMPLES,
            )

            def on_diag(msg):
                for s in msg.status:
                    if s.name == 'rig: actuator':
                        values = {kv.key: kv.value for kv in s.values}
                        status.append(
                            (
                                time.monotonic(),
                                s.level[0],
                                float(values.get('applied_effort_N', 'nan')),
                            )
                        )
            node.create_subscription(DiagnosticArray, 'diagnostics', on_diag, SAMPLES)
            push = node.create_publisher(Float64, 'effort_command', SAMPLES)
            ex = make_executor('events', ctx)
            ex.add_node(node)
            period, next_push = 1.0 / rate_hz, 0.0

            def spin_until(cond) -> bool:
                nonlocal next_push
                end = time.monotonic() + limit
                while not cond():
                    now = time.monotonic()
                    if now > end or rig.poll() is not None:
                        return False
                    if now >= next_push:   # the command stream
                        push.publish(Float64(data=COMMAND))
                        next_push = now + period
                    ex.spin_once(timeout_sec=period / 4)
                return True

            # wall time from which samples count: a sample of the killed board may still be queued
            since = 0.0

            def commanded() -> bool:
                fresh = [e for t, e in applied[-5:] if t > since]
                return len(fresh) == 5 and all(abs(e - COMMAND) < 1e-9 for e in fresh)
            if not spin_until(commanded):
                result.failure = 'the rig never applied the command'
            for _ in range(cycles if not result.failure else 0):
                # before the signal: the rig may see the link go before wait() returns
                killed = time.monotonic()
                board.send_signal(signal.SIGKILL)
                board.wait()
                result.cycles += 1
                if not spin_until(
                    lambda: any(
                        t > killed and level == 2 and a == 0.0 for t, level, a in status[-5:]
                    )
                ):
                    result.failure = 'no ERROR with zero force after a kill'
                    break
                result.to_zero.append(
                    next(t for t, level, a in status if t > killed and level == 2 and a == 0.0)
                    - killed
                )
                board = _emulator(link, params_file)
                started, since = time.monotonic(), time.time()
                applied.clear()
                if not spin_until(commanded):
                    result.failure = 'the rig did not apply the command again on a new board'
                    break
                result.to_back.append(time.monotonic() - started)
            ex.shutdown()
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=ctx)
            board.kill()
            result.rig_exit = rig.poll()
            if result.rig_exit is None:
                rig.send_signal(signal.SIGINT)
                rig.wait(timeout=20)
    return result


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--cycles', type=int, default=100)
    ap.add_argument('--rate', type=float, default=2000.0, help='effort_command rate, Hz')
    ap.add_argument(
        '--params-file',
        type=Path,
        default=Path(__file__).resolve().parents[2] / 'config' / 'rig.yaml',
    )
    args = ap.parse_args(argv)
    result = stress(args.cycles, args.params_file, args.rate)
    print(result.summary(0.05))
    return 0 if result.rig_exit is None and not result.failure else 1


if __name__ == '__main__':
    sys.exit(main())
