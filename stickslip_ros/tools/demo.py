"""
stickslip-demo: the paper's story on the simulated rig, through the real nodes, with a report.

1. stick-slip below v_c without control: the measured jump and period against
   eq. (4)/(7) as published and the exact theory;
2. the identification experiments (``identification_node`` against
   ``rig_node``, recorded by ``bag_recorder``): identified against true;
3. the controllers on point-to-point moves and slow tracking (``pid``,
   ``pid_ff`` with the identified parameters, ``adaptive_ff``, ``smc``), and
   a Monte-Carlo population of machines;
4. the paper's own rig, the motor the only actuator: identified through the motor
   (``identification_node``), ``two_mass`` commissioned from that file alone beside the
   hand-written model;
5. the optimum active damping below v_c: stick-slip gone, its gain against
   the least gain;
6. ``stickslip-identify``'s estimators on the bag of part 2 against the
   online result;
7. a report folder: ``report.md`` with the tables and the PNG plots.

Every number in the report is measured in the run. The nodes run in the
launch-free harness (lockstep sim time), so the result is the same on any
machine. The parts are shared among two processes (``--jobs``), each harness
isolated from the machine's ROS graph and from the other's; about two minutes on 2
cores, three and a half in one process (``--jobs 1``), with the same report.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import os
import shutil
import signal
import sys
import time
import traceback
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from ..model.sensors import COUNT
from ..params import iter_specs
from ..rig.config import RigConfig
from ..rig.operating_point import operating_point
from ..theory import equations as theory
from ..theory import metrics
from ..theory.monitor import levels

PARTS = ('stickslip', 'identification', 'controllers', 'belt', 'damping', 'bag')
# the steps of the parts, in the report's order, with their rough wall time in s on 2 cores (by
# which they are shared among the processes); the controllers part is two steps, one of them
# with the identified parameters
STEPS = {'stickslip': 5.0, 'identification': 56.0, 'controllers': 26.0,
         'controllers (identified)': 12.0, 'belt identification': 58.0, 'belt': 34.0,
         'damping': 5.0, 'bag': 4.0}
IDENTIFIED = 'pid_ff (identified)'   # the controller that needs the identification's result
CONTROLLERS = ('pid', IDENTIFIED, 'adaptive_ff', 'smc')   # in the report's order
COMMISSIONED = 'two_mass (commissioned)'   # the belt rig's controller from its identification
BELT_MODES = ('pid_ff', 'two_mass', COMMISSIONED)  # the belt part's, in the report's order
POPULATION = (IDENTIFIED, 'smc')      # also on a Monte-Carlo population of machines


class PartFailed(Exception):
    """A part could not measure what the report gives (the reason in the message)."""


class Progress:
    """One line per step on stderr, with the time since ``t0`` (``time.monotonic``, s)."""

    def __init__(self, t0: float | None = None):
        self.t0 = time.monotonic() if t0 is None else t0

    def __call__(self, text: str) -> None:
        print(f'[{time.monotonic() - self.t0:6.1f} s] {text}', file=sys.stderr, flush=True)


@dataclass
class Results:
    """What the parts measured, for the report."""

    rig: RigConfig
    seed: int
    stickslip: list = field(default_factory=list)       # rows per drive speed
    traces: dict = field(default_factory=dict)          # name -> (t, carriage speed, drive speed)
    chart_points: list = field(default_factory=list)    # (alpha, A, stick-slip seen?, label)
    identification: object = None                       # Identification
    ident_seconds: float = math.nan
    controllers: dict = field(default_factory=dict)     # mode -> dict of figures
    monte_carlo: dict = field(default_factory=dict)     # mode -> worst errors per machine, counts
    belt: dict = field(default_factory=dict)  # mode -> figures of the moves through the belt
    # mode -> (t s, carriage reading m) of a 0.5 mm move
    belt_traces: dict = field(default_factory=dict)
    belt_machines: object = None                        # two_mass worst errors per machine, counts
    belt_identification: object = None                  # MotorIdentification of the belt rig
    belt_ident_seconds: float = math.nan                # its wall time, s
    belt_ident_rig_time: float = math.nan               # its rig time, s
    damping: object = None                              # DampingResult
    damping_gain: float = math.nan                      # the controller's added damping, N s/m
    offline: object = None                              # Identification from the bag
    bag: Path | None = None
    timings: dict = field(default_factory=dict)         # step -> wall time, s
    wall: float = math.nan                              # the steps' wall time in all, s
    processes: int = 1                                  # the steps were shared among them

    def sticks(self, trace: str) -> int | None:
        """Stick phases after the first second of a trace (None if it was not run)."""
        if trace not in self.traces:
            return None
        t, speed, v = self.traces[trace]
        return len(metrics.stick_phases(speed[t > 1.0], 0.05 * v))

    def merge(self, other: Results) -> None:
        """Take in what another process's steps measured (on the same rig)."""
        for f in fields(self):
            theirs = getattr(other, f.name)
            if f.name in ('rig', 'seed', 'wall', 'processes'):
                continue
            if isinstance(theirs, dict):
                getattr(self, f.name).update(theirs)
            elif isinstance(theirs, list):
                getattr(self, f.name).extend(theirs)
            elif theirs is not None and not (isinstance(theirs, float) and math.isnan(theirs)):
                setattr(self, f.name, theirs)
        self.controllers = {k: self.controllers[k] for k in CONTROLLERS if k in self.controllers}
        self.belt = {k: self.belt[k] for k in BELT_MODES if k in self.belt}
        self.timings = {k: self.timings[k] for k in STEPS if k in self.timings}


def _harness(**kw):
    from ..testing.harness import Harness  # rclpy only when a part runs
    return Harness(**kw)


def stick_slip(
    res: Results, say: Progress, fractions=(0.25, 0.5, 0.8, 1.3), seconds: float = 3.0
) -> None:
    """Part 1: the drive at fractions of v_c, no control, through the topics."""
    cfg = res.rig
    vc = operating_point(cfg, 1e-3).critical_velocity
    for frac in fractions:
        v = frac * vc
        op = operating_point(cfg, v)
        say(f'stick-slip: drive at {frac:g} v_c = {v * 6e4:.0f} mm/min, no control')
        with _harness(rig={'sim.seed': res.seed}) as h:
            h.drive_velocity(v)
            h.run(seconds)
            rec = h.record()
            # the rig's own monitor: [jump, period, margin, peak, stuck, level]
            live = h.probe.stick_slip[-1]
        late = rec.t > 1.0
        stick, slip = levels(op.delta_f, cfg.belt.stiffness, cfg.carriage.mass, v)
        st = metrics.stick_slip_stats(
            rec.t[late],
            rec.position[late],
            rec.velocity[late],
            v,
            slip_speed=slip,
            stick_speed=stick,
        )
        say(
            f'stick-slip: offline {st.cycles} cycles, jump {st.jump * 1e6:.1f} um, period '
            f'{st.period * 1e3:.0f} ms; '
            f'live monitor jump {live.data[0] * 1e6:.1f} um, period {live.data[1] * 1e3:.0f} ms, '
            f'{("OK", "WARN", "ERROR")[int(live.data[-1])]}'
        )
        res.stickslip.append(
            {
                'fraction': frac,
                'v': v,
                'op': op,
                'stats': st,
                'live': list(live.data),
                'published': theory.jump_published(op.delta_f, cfg.belt.stiffness, op.alpha),
            }
        )
        res.chart_points.append((op.alpha, op.a, st.cycles > 0, f'{frac:g} v_c, no control'))
        if frac == 0.5:
            res.traces['no control'] = (rec.t, rec.velocity, v)


def _identified(h, node, say: Progress, what: str):
    """Run the harness ``h`` until identification_node ``node`` is done; return its result."""
    last = ''
    while node.state not in ('done', 'failed'):
        h.run(1.0)
        phase = node.suite.phase if node.suite is not None else node.state
        if phase != last:
            say(f'{what}: {phase} (sim time {h.time:.0f} s)')
            last = phase
    if node.state != 'done':
        raise PartFailed(f'{what} failed: {node.message}')
    return node.result


def identification(res: Results, say: Progress, folder: Path) -> None:
    """Part 2: identification_node against rig_node, recorded by bag_recorder."""
    from ..ros.bag_recorder import BagRecorder
    from ..ros.identification_node import IdentificationNode
    from ..testing.harness import overrides
    res.bag = folder / 'identification_bag'
    if res.bag.exists():
        shutil.rmtree(res.bag)

    def ident(context, parameter_overrides):
        return IdentificationNode(
            context=context,
            parameter_overrides=parameter_overrides
            + overrides({'autostart': True, 'output': str(folder / 'identified.yaml')}),
        )

    def recorder(context, parameter_overrides):
        return BagRecorder(
            context=context,
            parameter_overrides=parameter_overrides
            + overrides(
                {
                    'output': str(res.bag),
                    'topics': [
                        '/joint_states',
                        '/acceleration',
                        '/reference_state',
                        '/effort_command',
                        '/drive_velocity',
                    ],
                }
            ),
        )
    t0 = time.perf_counter()
    with _harness(rig={'sim.seed': res.seed}, nodes=[recorder, ident]) as h:
        rec_node, node = h.nodes
        h.spin_until(lambda: {'/joint_states', '/acceleration'} <= set(rec_node.types))
        res.identification = _identified(h, node, say, 'identification')
    res.ident_seconds = time.perf_counter() - t0


def _mode(name: str, res: Results) -> dict:
    """controller_node parameters of a controller of the report."""
    from . import control_study as study
    if name == 'pid':
        return study.PID_BASELINE
    if name == IDENTIFIED:
        identified = res.identification.parameters() if res.identification is not None else {}
        return {'mode': 'pid_ff', **identified}
    return {'mode': name}


def controllers(res: Results, say: Progress, names=CONTROLLERS, moves: int = 6,
                machines: int = 40) -> None:
    """Part 3: position controllers through the topics, slow tracking, Monte Carlo."""
    from . import control_study as study
    steps = study.moves(moves)
    for name in names:
        say(f'controllers: {name}, {moves} point-to-point moves through the topics')
        results = study.point_to_point(_mode(name, res), 'carriage', steps)
        rms, sticks = study.slow_tracking(_mode(name, res), 18.0 / 60e3)
        settle = [r.settle for r in results]
        res.controllers[name] = {
            'ok': sum(r.ok for r in results),
            'moves': len(results),
            'final': max(abs(r.final) for r in results),
            'settle': float(np.median(settle)),
            'hunting': max(r.hunting for r in results),
            'rms': rms / COUNT,
            'sticks': sticks,
        }
    for name in (n for n in POPULATION if n in names):
        say(
            f'controllers: {name} on {machines} machines with +-30 % spread (batched core '
            'simulation)'
        )
        _, worst = study.monte_carlo(
            _mode(name, res), 'carriage', machines=machines, steps=study.moves(4), seed=res.seed
        )
        res.monte_carlo[name] = worst


def belt_identification(res: Results, say: Progress, folder: Path) -> None:
    """
    Part 4a: the belt rig identified through the motor alone, as a user commissions it.

    ``identification_node`` against ``rig_node`` with the motor the only actuator; it writes
    ``identified_belt.yaml`` in the report folder, the file the commissioned two_mass runs on.
    """
    from ..ros.identification_node import IdentificationNode
    from ..testing.harness import overrides
    from . import control_study as study
    out = folder / 'identified_belt.yaml'

    def ident(context, parameter_overrides):
        return IdentificationNode(context=context, parameter_overrides=parameter_overrides
                                  + overrides({'autostart': True, 'output': str(out)}))
    t0 = time.perf_counter()
    with _harness(rig={**study.RIGS['belt drive'], 'sim.seed': res.seed}, nodes=[ident]) as h:
        res.belt_identification = _identified(h, h.nodes[0], say,
                                              'identification through the motor')
        res.belt_ident_rig_time = h.time
    res.belt_ident_seconds = time.perf_counter() - t0


def belt(res: Results, say: Progress, folder: Path, moves: int = 6, machines: int = 40) -> None:
    """
    Part 4b: the paper's own rig (its Fig. 7).

    Positioning through the belt, the motor the only actuator: pid_ff and two_mass on the
    hand-written model of config/controller_belt.yaml, and two_mass with the identified file of
    part 4a over it, nothing else.
    """
    from .. import param_file
    from . import control_study as study
    steps = study.moves(moves)
    modes = {'pid_ff': {'mode': 'pid_ff'}, 'two_mass': {'mode': 'two_mass'}}
    if res.belt_identification is not None:
        modes[COMMISSIONED] = {'mode': 'two_mass',
                               **param_file.read(folder / 'identified_belt.yaml', 'controller')}
    for name, mode in modes.items():
        say(f'belt drive: {name}, {moves} point-to-point moves through the topics')
        results = study.point_to_point(mode, 'belt drive', steps)
        res.belt[name] = {'ok': sum(r.ok for r in results), 'moves': len(results),
                          'worst': max(r.worst for r in results),
                          'settle': float(np.median([r.settle for r in results]))}
        with _harness(
            rig=study.RIGS['belt drive'], controller={**study.SETTINGS['belt drive'], **mode}
        ) as h:
            h.run(0.05)
            h.reference(5e-4)
            h.run(0.8)
            r = h.record()
        res.belt_traces[name] = (r.t, r.position)
    say(
        f'belt drive: two_mass on {machines} machines with +-30 % spread (batched core simulation)'
    )
    _, res.belt_machines = study.monte_carlo({'mode': 'two_mass'}, 'belt drive', machines=machines,
                                             steps=study.moves(4), seed=res.seed)


def damping(res: Results, say: Progress, seconds: float = 3.0) -> None:
    """Part 4: the optimum active damping at 0.5 v_c, through the topics, and its least gain."""
    from . import control_study as study
    cfg = res.rig
    v = 0.5 * operating_point(cfg, 1e-3).critical_velocity
    say('active damping: controller_node in active_damping mode at 0.5 v_c')
    with _harness(rig={'sim.seed': res.seed}, controller={'mode': 'active_damping'}) as h:
        h.drive_velocity(v)
        h.run(seconds)
        rec = h.record()
        gain = float(h.controller.controller.damping.gain)
    res.traces['active damping'] = (rec.t, rec.velocity, v)
    say('active damping: least gain by bisection in simulation')
    res.damping = study.active_damping(tolerance=0.03)
    op = operating_point(cfg, v)
    k, m = cfg.belt.stiffness, cfg.carriage.mass
    alpha_with = theory.alpha(cfg.belt.damping + gain, op.c2, k, m)
    res.chart_points.append(
        (alpha_with, op.a, res.sticks('active damping') > 0, '0.5 v_c, active damping')
    )
    res.damping_gain = gain


def bag(res: Results, say: Progress) -> None:
    """Part 5: the offline estimators on the bag of part 2."""
    from ..bag.reader import read_bag
    from ..identification.detection import identify
    from .identify import experiment_data
    say(f'bag: stickslip-identify on {res.bag}')
    res.offline = identify(experiment_data(read_bag(res.bag)))


def true_values(cfg: RigConfig) -> dict:
    flat = {name: value for name, value, _ in iter_specs(cfg)}
    out = {'mass': cfg.carriage.mass}
    out.update({k: v for k, v in flat.items() if k.startswith('friction.')})
    return out


def chains(parts) -> list[list[str]]:
    """
    Return the steps of the chosen parts, in chains.

    A step may use what the steps before it in its chain measured: the identified parameters and
    the bag come after the identification. The chains need nothing from one another.
    """
    head = ['identification'] if 'identification' in parts else []
    after = [s for s, p in (('controllers (identified)', 'controllers'), ('bag', 'bag'))
             if p in parts]
    out = [head + after] if head or after else []
    if 'belt' in parts:   # two_mass commissioned from the belt rig's own identification
        out.append(['belt identification', 'belt'])
    return out + [[p] for p in ('controllers', 'stickslip', 'damping') if p in parts]


def share(work: list[list[str]], lanes: int) -> list[list[list[str]]]:
    """Share the chains among ``lanes`` processes: the longest first, each to the least loaded."""
    out, load = [[] for _ in range(lanes)], [0.0] * lanes
    for chain in sorted(work, key=lambda c: -sum(STEPS[s] for s in c)):
        i = load.index(min(load))
        out[i].append(chain)
        load[i] += sum(STEPS[s] for s in chain)
    return out


def run_chains(work: list[list[str]], seed: int, folder: Path, machines: int,
               t0: float) -> list[tuple[int, Results]]:
    """
    Run chains of steps one after another here; return each chain's Results and rank.

    The rank is the first step's place in :data:`STEPS`, the order the results are merged in.
    """
    say = Progress(t0)
    out = []
    for chain in work:
        res = Results(RigConfig().with_changes({'sim.seed': seed}), seed)
        for step in chain:
            t = time.monotonic()
            {'stickslip': lambda: stick_slip(res, say),
             'identification': lambda: identification(res, say, folder),
             'controllers': lambda: controllers(
                 res, say, [n for n in CONTROLLERS if n != IDENTIFIED],
                 machines=machines),
             'controllers (identified)': lambda: controllers(
                 res, say, [IDENTIFIED], machines=machines),
             'belt identification': lambda: belt_identification(res, say, folder),
             'belt': lambda: belt(res, say, folder, machines=machines),
             'damping': lambda: damping(res, say),
             'bag': lambda: bag(res, say)}[step]()
            res.timings[step] = time.monotonic() - t
        out.append((list(STEPS).index(chain[0]), res))
    return out


def _lane(results, work, *common) -> None:
    """In another process: run the chains and send back their results, or what stopped them."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        results.send((True, run_chains(work, *common)))
    except Exception as e:   # handed to the main process, which raises it
        results.send((False, e if isinstance(e, PartFailed) else PartFailed(
            f'{type(e).__name__}: {e}\n{traceback.format_exc()}')))


def _start(work, common) -> tuple:
    """Start a process on some chains; the process and the end of the pipe its results come by."""
    ctx = multiprocessing.get_context('spawn')   # a fresh interpreter: no rclpy state forked
    mine, theirs = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_lane, args=(theirs, work, *common), daemon=True)
    proc.start()
    theirs.close()
    return proc, mine


def _collect(proc, results) -> list:
    """Wait for a process's results; a process that died without them is a failed part."""
    try:
        ok, value = results.recv()   # the pipe closes if the process dies
    except EOFError:
        proc.join()
        raise PartFailed(f'the process running part of the demo ended (exit code {proc.exitcode}) '
                         'before it sent its results') from None
    if not ok:
        raise value
    return value


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='stickslip-demo', description=__doc__.splitlines()[0])
    ap.add_argument('--parts', nargs='+', choices=PARTS, default=list(PARTS),
                    help='parts to run (default: all); bag needs identification')
    ap.add_argument('-o', '--output', default='report', help='report folder (default ./report)')
    ap.add_argument('--seed', type=int, default=0, help='sensor-noise seed of the simulated rig')
    ap.add_argument(
        '--machines', type=int, default=40, help='machines in the Monte-Carlo population'
    )
    ap.add_argument('--jobs', type=int, default=min(2, os.cpu_count() or 1),
                    help='processes to share the parts among (default: 2, or 1 on one core); '
                    'the report is the same')
    args = ap.parse_args(argv)
    if 'bag' in args.parts and 'identification' not in args.parts:
        ap.error('the bag part identifies the bag of the identification part: add identification')
    if args.jobs < 1:
        ap.error(f'--jobs {args.jobs}: at least one process runs the parts')
    from ..testing.harness import isolated
    folder = Path(args.output)
    folder.mkdir(parents=True, exist_ok=True)
    say = Progress()
    res = Results(RigConfig().with_changes({'sim.seed': args.seed}), args.seed)
    here, *others = [lane for lane in share(chains(args.parts), args.jobs) if lane]
    common = (args.seed, folder, args.machines, say.t0)
    try:
        with isolated():
            away = [_start(lane, common) for lane in others]
            try:
                done = run_chains(here, *common)
                for proc, results in away:
                    done += _collect(proc, results)
            finally:   # the others leave Ctrl-C to this process, which ends them
                for proc, _ in away:
                    proc.terminate()
                    proc.join()
    except KeyboardInterrupt:
        print('stickslip-demo: interrupted; no report written', file=sys.stderr)
        return 130
    except PartFailed as e:
        print(f'stickslip-demo: {e}; no report written', file=sys.stderr)
        return 1
    for _, part in sorted(done, key=lambda d: d[0]):
        res.merge(part)
    res.wall, res.processes = time.monotonic() - say.t0, 1 + len(others)
    from .report import write_report
    path = write_report(res, folder, true_values(res.rig))
    say(f'report written: {path}')
    print(path.read_text())
    return 0


if __name__ == '__main__':
    sys.exit(main())
