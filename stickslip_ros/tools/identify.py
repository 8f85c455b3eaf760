"""
stickslip-identify: the identification estimators on one or more bags.

The result goes out to a parameter file and a plot.

The bags (mcap or sqlite3, from ``bag_recorder`` or ``ros2 bag record``, a
split recording's folder for its parts) must hold ``joint_states`` (joints
``carriage`` and ``drive``) and ``acceleration`` of an experiment run such
as ``identification_node``'s; ``reference_state`` adds the mass from the
desired acceleration (and, through the motor, tells the experiments apart).
``--set`` says which experiments the run was (``auto``: the motor set where the
force was on the drive joint alone). Exit codes: 0 done, 2 bad arguments, 3 a
topic or joint is missing, 4 too little excitation (the message names the
experiment), 5 a corrupt or unreadable bag.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from ..bag.reader import BagData, StampedSeries, read_bag
from ..bag.writer import BagError
from ..identification.data import ExperimentData, Knowns, TooLittleExcitation
from ..identification.detection import identify
from ..identification.motor_detection import identify_motor
from ..identification.result import Identification, MotorIdentification, parameter_file
from . import plots

EXIT_MISSING_TOPIC, EXIT_EXCITATION, EXIT_CORRUPT = 3, 4, 5


class MissingTopic(LookupError):
    """A topic or joint the estimators need is not in the bag."""


def experiment_data(
    bag: BagData,
    joint_states: str = '/joint_states',
    acceleration: str = '/acceleration',
    reference_state: str = '/reference_state',
    imu: str = '/imu',
) -> ExperimentData:
    """
    Return the samples the estimators take, from a bag: one row per ``joint_states`` message.

    The accelerometer reading of each sample is the ``imu`` message with the
    sample's stamp where the bag has that topic; in older bags, the
    ``acceleration`` reading found by order
    (:meth:`~stickslip_ros.bag.reader.ScalarSeries.paired`): the rig publishes
    one reading with each sample, and receive times alone would pair them
    wrongly when a busy recorder takes messages in bursts. Samples without a
    reading are left out. The desired acceleration is the ``reference_state``
    that answered the sample (same header stamp), NaN where none did.
    """
    topics = ', '.join(f'{t} ({n})' for t, n in sorted(bag.counts.items())) or 'none'
    if joint_states not in bag.joints:
        raise MissingTopic(f'no JointState topic {joint_states} in the bag (topics: {topics}); '
                           f'name it with --joint-states')
    for joint in ('carriage', 'drive'):
        if joint not in bag.joints[joint_states]:
            raise MissingTopic(f'{joint_states} has no joint {joint!r} (joints: '
                               f'{", ".join(bag.joints[joint_states])})')
    if imu not in bag.stamped and acceleration not in bag.scalars:
        raise MissingTopic(
            f'no Imu topic {imu} nor Float64 topic {acceleration} in the bag (topics: {topics}); '
            f'name one with --imu or --acceleration'
        )
    c, d = bag.joints[joint_states]['carriage'], bag.joints[joint_states]['drive']
    n = min(c.t.size, d.t.size)
    ref = bag.joints.get(reference_state, {}).get('carriage')
    desired = (
        StampedSeries(ref.t, ref.stamp, ref.effort).at_stamps(c.stamp[:n])
        if ref is not None
        else np.full(n, np.nan)
    )
    desired_velocity = (
        StampedSeries(ref.t, ref.stamp, ref.velocity).at_stamps(c.stamp[:n])
        if ref is not None
        else np.full(n, np.nan)
    )
    acc = (bag.stamped[imu].at_stamps(c.stamp[:n]) if imu in bag.stamped else
           bag.scalars[acceleration].paired(c.t[:n]))
    # samples recorded before or after the accelerometer topic are left out
    keep = np.isfinite(acc)
    return ExperimentData(
        c.stamp[:n][keep],
        c.position[:n][keep],
        c.velocity[:n][keep],
        d.position[:n][keep],
        d.velocity[:n][keep],
        c.effort[:n][keep],
        acc[keep],
        desired[keep],
        d.effort[:n][keep],
        desired_velocity[keep],
    )


def _bar(done: int, total: int | None) -> None:
    if total:
        k = int(30 * done / total)
        sys.stderr.write(
            f'\rreading {done}/{total} messages [{"#" * k}{"." * (30 - k)}] {done / total:4.0%}'
        )
    else:
        sys.stderr.write(f'\rreading {done} messages')
    sys.stderr.flush()


def summary(result: Identification | MotorIdentification) -> str:
    values, errors, caveats = result.parameters(), result.uncertainties(), result.caveats()
    lines = []
    for name, value in values.items():
        err = errors.get(name)
        text = f'{value:.6g}' if isinstance(value, float) else str(value)
        if err is not None and np.isfinite(err):
            text += f' +- {err:.2g}'
        if name in caveats:
            text += f' ({caveats[name]})'
        lines.append(f'  {name:28s} {text}')
    if isinstance(result, MotorIdentification):
        m = result.model
        lines.append(f'  {"carriage mass (mass less drive)":28s} {m.carriage_mass:.6g} +- '
                     f'{m.stderr["carriage_mass"]:.2g}')
    if result.mass_desired is not None:
        lines.append(f'  {"mass (desired acceleration)":28s} {result.mass_desired.mass:.6g} +- '
                     f'{result.mass_desired.stderr:.2g}')
    if result.rejected:
        lines.append(
            f'  no steady sliding at {", ".join(f"{v * 1e3:+.3g}" for v in result.rejected)} mm/s '
            f'(left out of the map)'
        )
    return '\n'.join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog='stickslip-identify',
        description=__doc__.splitlines()[0],
        epilog='Exit codes: 3 missing topic, 4 too little excitation, 5 corrupt bag.',
    )
    ap.add_argument('bags', nargs='+', help='rosbag2 folders (or split-recording folders)')
    ap.add_argument(
        '--joint-states', default='/joint_states', help='JointState topic (default /joint_states)'
    )
    ap.add_argument(
        '--acceleration',
        default='/acceleration',
        help='Float64 accelerometer topic (bags without --imu)',
    )
    ap.add_argument(
        '--imu', default='/imu', help='sensor_msgs/Imu topic, paired with the samples by stamp'
    )
    ap.add_argument(
        '--reference-state', default='/reference_state', help='desired motion (optional)'
    )
    ap.add_argument('-o', '--output', default='identified.yaml', help='parameter file to write')
    ap.add_argument('--node', default='controller', help='node name in the parameter file')
    ap.add_argument('--plot', default='identified.png', help="PNG of the fit ('' for none)")
    ap.add_argument(
        '--truth',
        help='rig parameter file (rig: ros__parameters) whose friction is drawn as truth',
    )
    ap.add_argument(
        '--belt-stiffness', type=float, default=Knowns.belt_stiffness, help='belt k, N/m'
    )
    ap.add_argument(
        '--belt-damping', type=float, default=Knowns.belt_damping, help='belt c1, N s/m'
    )
    ap.add_argument(
        '--resolution', type=float, default=Knowns.resolution, help='transducer count, m'
    )
    ap.add_argument('--stribeck-exponent', type=float, default=Knowns.stribeck_exponent,
                    help='delta taken as known; 0 fits it')
    ap.add_argument('--set', choices=('auto', 'carriage', 'motor'), default='auto',
                    help='the experiments of the run (auto: motor where the force was on the '
                    'drive alone)')
    ap.add_argument('--drive-resolution', type=float, default=Knowns.drive_resolution,
                    help='motor set: drive encoder count, m')
    ap.add_argument('--position-noise', type=float, default=Knowns.position_noise,
                    help='motor set: noise of both position readings before quantisation, m')
    ap.add_argument('--effort-limit', type=float, default=math.inf,
                    help="motor set: the rig's motor limit, N, written as the controller's")
    ap.add_argument('--no-transient-fit', action='store_true',
                    help="carriage set: keep the staircase's vs (or its bound) instead of fitting "
                         'it on the plant to the held break-aways (seconds of CPU)')
    ap.add_argument('-q', '--quiet', action='store_true', help='no progress bar')
    args = ap.parse_args(argv)
    truth = None
    if args.truth:
        from .. import param_file
        from ..rig.config import RigConfig
        try:
            truth = RigConfig().with_changes(param_file.read(args.truth, 'rig')).friction
        except (OSError, KeyError, ValueError) as e:
            ap.error(f'--truth {args.truth}: {e}')
    try:
        bag = read_bag(args.bags, progress=None if args.quiet else _bar)
    except BagError as e:
        if not args.quiet:
            sys.stderr.write('\n')
        print(f'stickslip-identify: {e}', file=sys.stderr)
        return EXIT_CORRUPT
    if not args.quiet:
        sys.stderr.write('\n')
    if bag.note:
        print(f'stickslip-identify: note: {bag.note}', file=sys.stderr)
    try:
        data = experiment_data(
            bag, args.joint_states, args.acceleration, args.reference_state, args.imu
        )
        knowns = Knowns(args.belt_stiffness, args.belt_damping, args.resolution,
                        args.stribeck_exponent, drive_resolution=args.drive_resolution,
                        position_noise=args.position_noise,
                        fit_transients=not args.no_transient_fit)
        motor = args.set == 'motor' or (args.set == 'auto' and not np.any(data.effort)
                                        and np.any(data.drive_effort))
        result = (identify_motor(data, knowns, args.effort_limit) if motor
                  else identify(data, knowns))
    except MissingTopic as e:
        print(f'stickslip-identify: {e}', file=sys.stderr)
        return EXIT_MISSING_TOPIC
    except TooLittleExcitation as e:
        print(f'stickslip-identify: {e}', file=sys.stderr)
        return EXIT_EXCITATION
    Path(args.output).write_text(
        parameter_file(result, args.node, 'stickslip-identify ' + ' '.join(args.bags))
    )
    if args.plot:
        plots.friction_map(result, args.plot, truth)
    print(f'identified from {len(data)} samples:\n{summary(result)}\nwrote {args.output}'
          + (f' and {args.plot}' if args.plot else ''))
    return 0


if __name__ == '__main__':
    sys.exit(main())
