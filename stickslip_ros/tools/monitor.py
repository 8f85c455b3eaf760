"""
stickslip-monitor: the live stick-slip monitor run over a recorded bag.

It reports cycle by cycle, against the theory.

    stickslip-monitor BAG [--params config/rig.yaml] [--drive-velocity V]

The bag must hold ``joint_states`` (joint ``carriage``); the drive speed of
each sample is the last ``drive_velocity`` command received before it (each
change starts a new segment), or ``--drive-velocity`` (m/s). The theory takes
the rig's parameters from ``--params`` (a rig parameter file; default: the
package's defaults). Exit codes: 0 done, 2 bad arguments, 3 a topic or joint
is missing, 5 a corrupt or unreadable bag.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from .. import param_file
from ..bag.reader import ScalarSeries, read_bag
from ..bag.writer import BagError
from ..params import iter_specs, with_changes
from ..rig.config import RigConfig
from ..rig.operating_point import monitor_for, operating_point
from ..theory.monitor import status
from .identify import EXIT_CORRUPT, EXIT_MISSING_TOPIC

LEVELS = ('OK', 'WARN', 'ERROR')


def segments(t: np.ndarray, commands: ScalarSeries) -> list[tuple[int, int, float]]:
    """
    Index ranges (first, end, drive speed m/s) of samples under one drive command.

    Samples received at ``t`` (s); zero before the first command.
    """
    speed = np.nan_to_num(commands.at(t), nan=0.0)
    cuts = np.flatnonzero(np.diff(speed)) + 1
    bounds = np.concatenate(([0], cuts, [t.size]))
    return [(int(a), int(b), float(speed[a])) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


def report(cfg: RigConfig, stamp, x, v, drive_speed: float) -> list[str]:
    """
    Report the cycles of one segment and the summary.

    The segment's stamps in s, positions in m, speeds in m/s at one drive speed.
    """
    vc = operating_point(cfg, 1e-3).critical_velocity
    lines = [
        f'drive {drive_speed * 1e3:.3f} mm/s ({drive_speed / vc:.2f} v_c), '
        f'{stamp[-1] - stamp[0]:.2f} s, '
        f'{stamp.size} samples'
    ]
    if cfg.drive.mode != 'velocity' or drive_speed == 0.0:
        return lines + [
            '  not monitored: the theory needs the drive as a velocity source at a speed other '
            'than 0'
        ]
    monitor, predicted = monitor_for(cfg.friction, cfg.belt, cfg.carriage.mass, drive_speed)
    lines.append(
        f'  theory: A {predicted.a:.4g}, A_c {predicted.a_critical:.4g} (published '
        f'{predicted.a_published:.4g}), A_c/A {predicted.margin:.3f}; jump '
        f'{predicted.jump * 1e3:.4f} mm, period {predicted.period * 1e3:.1f} ms'
        if math.isfinite(predicted.jump)
        else f'  theory: A {predicted.a:.4g}, A_c {predicted.a_critical:.4g}, A_c/A '
        f'{predicted.margin:.3f}: '
        f'continuous sliding'
    )
    for i in range(stamp.size):
        if monitor.update(stamp[i], x[i], v[i]):
            j = (monitor.cycles - 1) % monitor.window
            lines.append(
                f'  cycle {monitor.cycles:3d} ending at {stamp[i]:9.3f} s: jump '
                f'{monitor.jumps[j] * 1e3:.4f} '
                f'mm, period {monitor.periods[j] * 1e3:7.1f} ms, peak '
                f'{monitor.peaks[j] * 1e3:.2f} mm/s, '
                f'stuck {monitor.stuck[j]:.0%}'
            )
    level, message, _ = status(monitor, predicted, stamp[-1])
    if monitor.cycles:
        lines.append(
            f'  {monitor.cycles} cycles: mean jump {monitor.total_jump * 1e3:.4f} mm, period '
            f'{monitor.total_period * 1e3:.1f} ms (theory {predicted.jump * 1e3:.4f} mm, '
            f'{predicted.period * 1e3:.1f} ms)'
        )
    return lines + [f'  at the end: {LEVELS[level]}: {message}']


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='stickslip-monitor', description=__doc__.splitlines()[0])
    ap.add_argument('bag', help='bag folder or file (mcap, sqlite3)')
    ap.add_argument(
        '--params', help='rig parameter file (the theory uses its friction, belt and carriage)'
    )
    ap.add_argument(
        '--drive-velocity',
        type=float,
        help='drive speed in m/s when the bag has no drive_velocity',
    )
    ap.add_argument('--joint-states', default='/joint_states')
    args = ap.parse_args(argv)
    cfg = RigConfig()
    if args.params:
        names = {n for n, _, _ in iter_specs(cfg)}
        try:
            given = param_file.read(args.params, 'rig')
            cfg = with_changes(cfg, {k: v for k, v in given.items() if k in names}).validate()
        except (OSError, KeyError, ValueError) as e:
            print(f'stickslip-monitor: --params {args.params}: {e}', file=sys.stderr)
            return 2
    try:
        bag = read_bag(args.bag, topics=[args.joint_states, '/drive_velocity'])
    except BagError as e:
        print(f'stickslip-monitor: {e}', file=sys.stderr)
        return EXIT_CORRUPT
    carriage = bag.joints.get(args.joint_states, {}).get('carriage')
    if carriage is None:
        print(f'stickslip-monitor: no joint carriage on {args.joint_states} in the bag (topics: '
              f'{", ".join(sorted(bag.counts)) or "none"})', file=sys.stderr)
        return EXIT_MISSING_TOPIC
    if args.drive_velocity is not None:
        parts = [(0, carriage.t.size, args.drive_velocity)]
    elif '/drive_velocity' in bag.scalars:
        parts = segments(carriage.t, bag.scalars['/drive_velocity'])
    else:
        print(
            'stickslip-monitor: no /drive_velocity in the bag: give the drive speed with '
            '--drive-velocity',
            file=sys.stderr,
        )
        return EXIT_MISSING_TOPIC
    for a, b, speed in parts:
        print(
            '\n'.join(
                report(
                    cfg, carriage.stamp[a:b], carriage.position[a:b], carriage.velocity[a:b], speed
                )
            )
        )
    return 0


if __name__ == '__main__':
    sys.exit(main())
