"""
Two controllers on one rig: trials with random start order and timing (issue 37's fault table).

``python -m stickslip_ros.tools.ownership_trials --trials 20`` (``bench/``): per trial a
``rig_node`` (the default rig with ``drive.mode: force``; real time, or lockstep with
``--lockstep``) and two ``controller_node`` processes, ``controller`` and ``controller_b``
(each its own ``reference`` topic), started in a random order with a random gap of up to
``--gap`` s between them. Once both are up, they are given opposite targets (+0.5 and
-0.5 mm); then a random one of them is stopped (SIGINT). Per trial it measures:

- whether both took the actuator (the rig saw two ``effort_command`` publishers) or the later
  one found it held and stayed silent;
- the carriage's largest excursion (counts) from where it stood, over the time two
  publishers existed (zero force on a stuck carriage: at most a count);
- the time to the first ERROR that names both nodes, the rig's or a controller's, by the stamps
  of their log lines: from the second 'took the actuator' when both took, from the later of the
  later controller's 'controller ready' and the holder's 'took the actuator' when it stayed
  silent (the diagnostics of a process that has only just started reach a listener once
  discovery has matched them, up to seconds later on a busy machine: the log lines do not wait);
- whether, once one is stopped, the other holds the actuator and ends at its own target within
  a count (the loop resumes by itself).

Prints a line per trial and the summary; exit 1 if any trial misses a goal.
"""

from __future__ import annotations

import argparse
import random
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ..model.safety import ERROR
from ..ros.common import RELIABLE, SAMPLES
from ..ros.discovery import announce_often
from ..ros.runner import make_executor

CONFIG = Path(__file__).resolve().parents[2] / 'config'
COUNT = 5e-6 * (1 + 1e-9)   # m: the transducer's count (and float rounding)
TARGETS = {'/controller': 0.5e-3, '/controller_b': -0.5e-3}   # m
ERROR_WITHIN = 0.5          # s: the goal for the ERROR that names both
# what the ERRORs that name both say: the rig's, the controller's beside another, the later one's
ERRORS = ('publishers on effort_command', 'also publish effort_command', 'the actuator is held')


@dataclass
class Trial:
    first: str              # the controller started first
    gap: float              # s between the two starts
    both_took: bool         # the rig saw two publishers
    excursion: float        # counts the carriage moved while two publishers existed
    named_after: float      # s from the second start to an ERROR naming both (inf: none)
    stopped: str            # the controller stopped
    resumed: bool           # the other ended at its target within a count
    final_error: float      # counts off its target at the end

    def met(self) -> bool:
        return self.excursion <= 1.0 and self.named_after <= ERROR_WITHIN and self.resumed

    def line(self) -> str:
        return (f'first {self.first:14s} gap {self.gap:5.2f} s  '
                f'{"both took" if self.both_took else "later one silent":16s} '
                f'excursion {self.excursion:4.1f} counts  ERROR naming both after '
                f'{self.named_after * 1e3:5.0f} ms  stopped {self.stopped:14s} '
                f'the other at its target: {self.resumed} ({self.final_error:.1f} counts)')


LOG = re.compile(r'\[(\w+)\] \[(\d+\.\d+)\] \[([^\]]+)\]: (.*)')   # rclpy's console format


def _logged(p: subprocess.Popen, lines: list) -> subprocess.Popen:
    """Collect ``p``'s log lines as (severity, stamp s of the system clock, node, message)."""
    def read():
        for line in p.stderr:
            m = LOG.search(line)
            if m:
                lines.append((m[1], float(m[2]), m[3], m[4]))
    threading.Thread(target=read, daemon=True).start()
    return p


def _start(name: str, lockstep: bool, lines: list) -> subprocess.Popen:
    """Start the controller ``name``, its log lines into ``lines``."""
    args = [sys.executable, '-m', 'stickslip_ros.ros.controller_node', '--ros-args',
            '--params-file', str(CONFIG / 'controller.yaml')]
    if name != '/controller':
        args += ['-r', f'__node:={name[1:]}', '-r', f'reference:=reference_{name[-1]}']
    if lockstep:
        args += ['-p', 'use_sim_time:=true']
    p = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    return _logged(p, lines)


def _stop(procs) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def trial(rng: random.Random, lockstep: bool, gap_max: float, limit: float = 30.0) -> Trial:
    """Run one trial, as the module says; ``limit`` s per wait."""
    lines: list[tuple[str, float, str, str]] = []   # every process's log
    rig = _logged(subprocess.Popen(
        [sys.executable, '-m', 'stickslip_ros.ros.rig_node', '--ros-args', '--params-file',
         str(CONFIG / 'rig.yaml'), '-p', 'drive.mode:=force', '-p', f'lockstep:={lockstep}'],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True), lines)
    ctx = Context()
    rclpy.init(context=ctx)
    procs = {}
    try:
        node = Node('trials', context=ctx)
        xs: list[tuple[float, float]] = []        # (monotonic s, measured carriage position m)
        # (monotonic s, message, from the rig) of every status: ERRORs, and the rig's changes
        named_all: list[tuple[float, str, bool]] = []
        node.create_subscription(JointState, 'joint_states',
                                 lambda m: xs.append((time.monotonic(), m.position[0])), SAMPLES)

        def on_diag(msg):
            for s in msg.status:
                if s.level == bytes([ERROR]) or s.name.startswith('rig'):
                    named_all.append((time.monotonic(), s.message, s.name.startswith('rig')))
        node.create_subscription(DiagnosticArray, 'diagnostics', on_diag, SAMPLES)
        targets = {n: node.create_publisher(Float64, 'reference' + ('_b' if n[-1] == 'b' else ''),
                                            RELIABLE) for n in TARGETS}
        ex = make_executor('events', ctx)
        ex.add_node(node)

        def spin(until, what: str) -> None:
            end = time.monotonic() + limit
            while not until():
                now = time.monotonic()
                if now > end or rig.poll() is not None:
                    raise RuntimeError(f'trial: {what} did not happen')
                ex.spin_once(timeout_sec=0.005)
        # the rig is up (in lockstep it holds at t = 0 and publishes nothing until a commander)
        spin(lambda: 'rig' in node.get_node_names() and (lockstep or len(xs) > 100), 'the rig')
        order = list(TARGETS)
        rng.shuffle(order)
        gap = rng.uniform(0.0, gap_max)
        procs[order[0]] = _start(order[0], lockstep, lines)
        began = time.monotonic()
        spin(lambda: time.monotonic() > began + gap, 'the gap')
        procs[order[1]] = _start(order[1], lockstep, lines)
        spin(lambda: sum('controller ready' in m for *_, m in lines) == 2, 'both controllers')
        spin(lambda: all(p.get_subscription_count() > 0 for p in targets.values()),
             'the references matched')
        for n, pub in targets.items():
            pub.publish(Float64(data=TARGETS[n]))
        settled = time.monotonic()
        spin(lambda: time.monotonic() > settled + 2.0, 'two seconds of both')
        stopped = rng.choice(order)
        stopped_at = time.monotonic()
        procs[stopped].send_signal(signal.SIGINT)
        procs[stopped].wait(timeout=10)
        other = next(n for n in order if n != stopped)
        after = time.monotonic()

        def at_target() -> bool:
            recent = [x for t, x in xs[-300:] if t > after]
            return len(recent) == 300 and all(abs(x - TARGETS[other]) <= COUNT for x in recent)
        try:
            spin(at_target, 'the other at its target')
            resumed = True
        except RuntimeError:
            resumed = False
        final_error = abs(xs[-1][1] - TARGETS[other]) / COUNT
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        _stop([*procs.values(), rig])
    # the rig's own view: the stretches its status says two publishers (forced out at each change)
    rig_says = [(t, 'publishers on effort_command' in m) for t, m, rig_status in named_all
                if rig_status]
    before = [False] + [c for _, c in rig_says[:-1]]
    starts = [t for (t, c), c0 in zip(rig_says, before) if c and not c0]
    ends = [t for (t, c), c0 in zip(rig_says, before) if c0 and not c]
    both_took = any(t < stopped_at for t in starts)
    excursion = 0.0   # over each stretch the rig said two, before the stop, from where it stood
    t_x = np.array([t for t, _ in xs])
    x = np.array([p for _, p in xs])
    for a, b in zip(starts, ends + [float('inf')]):
        if a >= stopped_at:
            break
        i0, i1 = np.searchsorted(t_x, [a, min(b, stopped_at)])
        if i0 > 0 and i1 > i0:
            excursion = max(excursion, float(np.max(np.abs(x[i0:i1] - x[i0 - 1]))) / COUNT)
    # from the moment there was something to name, on the system clock of the log stamps: the
    # later of the two controllers' starts and their first 'took the actuator' lines (the
    # second publisher made, when both took; the holder's, which the later one must see, when
    # it stayed silent), to the first ERROR line of any of the three that names both
    ready = [t for _, t, _, m in lines if 'controller ready' in m]
    took = sorted({n: t for _, t, n, m in reversed(lines) if 'took the actuator' in m}.values())
    since = max(ready + took[-1:] if both_took else ready + took[:1])
    naming = [t for level, t, _, m in lines if level == 'ERROR' and t >= since
              and '/controller_b' in m and re.search(r'/controller(?!_b)', m)
              and any(w in m for w in ERRORS)]
    named_after = min(naming) - since if naming else float('inf')
    return Trial(order[0], gap, both_took, excursion, named_after, stopped, resumed, final_error)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--trials', type=int, default=20)
    parser.add_argument('--lockstep', action='store_true', help='the rig in lockstep')
    parser.add_argument('--gap', type=float, default=1.0, help='largest gap between starts, s')
    parser.add_argument('--seed', type=int, default=0)
    args = parser.parse_args(argv)
    announce_often()   # this process and the nodes it starts, as the executables do
    rng = random.Random(args.seed)
    results = []
    for i in range(args.trials):
        r = trial(rng, args.lockstep, args.gap)
        results.append(r)
        print(f'{i + 1:2d} {r.line()}', flush=True)
    met = sum(r.met() for r in results)
    named = np.array([r.named_after for r in results])
    print(f'{"lockstep" if args.lockstep else "real time"}: {met}/{len(results)} trials meet '
          f'every goal; both took the actuator in {sum(r.both_took for r in results)}; largest '
          f'excursion while two published {max(r.excursion for r in results):.1f} counts; '
          f'ERROR naming both: median {np.median(named) * 1e3:.0f} ms, worst '
          f'{named.max() * 1e3:.0f} ms; the other at its target after a stop in '
          f'{sum(r.resumed for r in results)}/{len(results)}')
    return 0 if met == len(results) else 1


if __name__ == '__main__':
    sys.exit(main())
