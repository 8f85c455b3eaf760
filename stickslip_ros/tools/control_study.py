"""
Closed-loop studies of the controllers on the simulated rig; ``main()`` prints the tables.

- point-to-point moves from 10 um to 20 mm in both directions, through the
  topics in the harness: final error, settling, hunting, per mode;
- the same settings on a population of machines with +-30 % spread (the
  batched core simulation, which gives the harness's trajectories exactly);
- the optimum active damping at half the critical speed against the least
  gain found by bisection in simulation;
- slow tracking over the paper's stick-slip range, 0.18 to 180 mm/min.

Errors are measured on the 5 um transducer reading (what a lab sees), in
counts; targets lie on whole counts. ``python -m stickslip_ros.tools.control_study``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from dataclasses import dataclass

import numpy as np

from ..control.active_damping import optimum_gain
from ..control.closed_loop import simulate
from ..control.controller import ControllerConfig
from ..model.friction import stiction_drop
from ..model.sensors import COUNT
from ..params import with_changes
from ..rig.config import RigConfig
from ..rig.operating_point import operating_point
from ..theory import equations as theory
from ..theory import metrics
from .cluster import ClusterError, run_jobs
from .tables import markdown_table

HOLD = 1.5            # s after a move's profile ends, of which the last 1 s is judged
# as a ros2_control pid_controller user has it
PID_BASELINE = {'mode': 'pid', 'gains.deadband': 0.0, 'gains.reset_on_crossing': False}

# The rig configurations of the positioning studies. The drive is a free mass on the belt
# (force mode) in both, so the carriage can travel 20 mm; the actuator either pushes the
# carriage directly or drives the belt through the motor (the two-mass servo).
RIGS = {
    'carriage': {'drive.mode': 'force', 'actuator': 'carriage'},
    'belt drive': {'drive.mode': 'force', 'actuator': 'drive'},
}
# Controller settings per rig: the same gains for every mode. The free drive mass leaves no
# steady belt pull to cancel; through the belt the moved mass includes the drive and the loop
# must stay below the belt resonance (25 Hz).
SETTINGS = {
    'carriage': {'belt_compensation': False},
    'belt drive': {
        'mass': 6.0,
        'belt_compensation': False,
        'gains.kp': 1.0e4,
        'gains.kd': 340.0,
        'gains.ki': 5.0e4,
        'smc.surface_bandwidth': 10.0,
        'smc.reaching_rate': 10.0,
        'smc.boundary_layer': 5e-3,
        'smc.integral_gain': 5.0e4,
    },
}
PARTS = ['p2p', 'machines', 'sensitivity', 'damping', 'tracking']
# two_mass commissioned from an identification through the motor on each machine, and pid_ff
# loaded with a carriage identification's set: a run of the identification per machine, 15-40 s
# of CPU each, so not among the default parts
COMMISSIONED = 'commissioned'
IDENTIFIED_FF = 'identified_ff'
MODES = {
    'pid (baseline)': PID_BASELINE,
    'pid + deadband, reset': {'mode': 'pid'},
    'pid_ff': {'mode': 'pid_ff'},
    'adaptive_ff': {'mode': 'adaptive_ff'},
    'smc': {'mode': 'smc'},
}
# two_mass acts only through the drive: a mode of the belt-drive rig alone
RIG_MODES = {'carriage': MODES, 'belt drive': {**MODES, 'two_mass': {'mode': 'two_mass'}}}


def moves(n: int = 20, smallest: float = 1e-5, largest: float = 2e-2) -> np.ndarray:
    """Signed move lengths (m), log-spaced, alternating in direction, on whole counts."""
    size = np.round(np.geomspace(smallest, largest, n) / COUNT) * COUNT
    return size * np.where(np.arange(n) % 2 == 0, 1.0, -1.0)


def move_duration(step: float, ctrl: ControllerConfig) -> float:
    """Length (s) of the profile of a move of ``step`` m, plus the hold."""
    v, a = ctrl.trajectory.max_velocity, ctrl.trajectory.max_acceleration
    d = abs(step)
    t = 2.0 * np.sqrt(d / a) if d < v * v / a else d / v + v / a
    return float(t) + HOLD


def move_schedule(
    steps, ctrl: ControllerConfig, start: float = 0.05
) -> tuple[list[tuple[float, float]], list[float]]:
    """
    Return the references of moves of ``steps`` (m) one after another.

    ((time s, target m) per move, end time s of each move's profile and hold); targets on whole
    counts.
    """
    refs, ends, t, x = [], [], start, 0.0
    for d in steps:
        x = round((x + d) / COUNT) * COUNT
        refs.append((t, x))
        t += move_duration(d, ctrl)
        ends.append(t)
    return refs, ends


@dataclass(frozen=True)
class MoveResult:
    """One point-to-point move judged on the transducer reading."""

    step: float          # m
    final: float         # error at the end, counts
    settle: float  # s from the move's start until the reading stays within 1 count (inf: never)
    worst: float         # largest |error| over the last 1 s, counts
    hunting: float       # peak-to-peak error over the last 1 s, counts
    true_worst: float = math.nan   # the same for the true position (simulated runs), counts

    @property
    def ok(self) -> bool:
        return self.worst <= 1.0 + 1e-6


def judge(t, position, steps, starts, targets, ends) -> list[MoveResult]:
    """
    Results of moves of ``steps`` (m) starting at ``starts`` (s) to ``targets`` (m).

    Judged until ``ends`` (s).
    """
    out = []
    for d, t0, x, t1 in zip(steps, starts, targets, ends):
        w = (t > t0) & (t <= t1)
        e = (x - position[w]) / COUNT
        tw = t[w]
        bad = np.flatnonzero(np.abs(e) > 1.0 + 1e-6)
        settle = (
            0.0 if not bad.size else (np.inf if bad[-1] == e.size - 1 else tw[bad[-1] + 1] - t0)
        )
        last = e[tw > t1 - 1.0]
        out.append(MoveResult(float(d), float(e[-1]), float(settle), float(np.abs(last).max()),
                              float(last.max() - last.min())))
    return out


def point_to_point(mode: dict, rig: str = 'carriage', steps=None) -> list[MoveResult]:
    """
    Run the moves through the topics.

    rig_node (lockstep) and controller_node in the harness.
    """
    # ROS only here: the rest of the module is core
    from ..testing.harness import Harness, isolated
    steps = moves() if steps is None else steps
    params = {**SETTINGS[rig], **mode}
    ctrl = ControllerConfig().with_changes(params)
    starts, targets, ends = [], [], []
    # isolated: the simulated rig's /clock reaches no other node on the machine
    with isolated(), Harness(rig=RIGS[rig], controller=params) as h:
        h.run(0.05)
        x = 0.0
        for d in steps:
            x = round((x + d) / COUNT) * COUNT
            starts.append(h.time)
            targets.append(x)
            h.reference(x)
            h.run(move_duration(d, ctrl))
            ends.append(h.time)
        rec = h.record()
    return judge(rec.t, rec.position, steps, starts, targets, ends)


def population_changes(n: int, spread: float = 0.3, seed: int = 0,
                       base: RigConfig | None = None, also: tuple[str, ...] = ()) -> dict:
    """
    ``n`` machines' mass, Fc, Fs, vs, sigma0 and k, drawn uniformly within +-spread of ``base``.

    By dotted name, an array of ``n`` values each. Fs is kept at or above Fc (a contact never
    breaks away below its kinetic friction). ``also``: more parameters drawn the same way, after
    those six (the six stay as they were).
    """
    base = base or RigConfig()
    rng = np.random.default_rng(seed)

    def draw(v):
        return v * rng.uniform(1.0 - spread, 1.0 + spread, n)
    f = base.friction
    fc, fs = draw(f.coulomb), draw(f.static)
    changes = {
        'carriage.mass': draw(base.carriage.mass),
        'friction.coulomb': fc,
        'friction.static': np.maximum(fs, fc),
        'friction.stribeck_velocity': draw(f.stribeck_velocity),
        'friction.sigma0': draw(f.sigma0),
        'belt.stiffness': draw(base.belt.stiffness),
    }
    for name in also:
        group, leaf = name.split('.')
        changes[name] = draw(getattr(getattr(base, group), leaf))
    return changes


def population(n: int, spread: float = 0.3, seed: int = 0, base: RigConfig | None = None,
               also: tuple[str, ...] = ()) -> RigConfig:
    """``n`` machines drawn as :func:`population_changes` draws them, as one batched rig."""
    base = base or RigConfig()
    return with_changes(base, population_changes(n, spread, seed, base, also))


# what else varies from machine to machine when the motor drives the belt
SPREAD_ALSO = {'carriage': (), 'belt drive': ('drive.mass', 'belt.damping')}


@dataclass(frozen=True)
class Population:
    """A population's moves, per machine (arrays of machines)."""

    worst: np.ndarray          # largest last-second |reading - target| over the moves, counts
    true_worst: np.ndarray     # the same for the true carriage position, counts
    # largest peak-to-peak actuator force over a move's last second (the hold), N
    force_spread: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        """Every move within 1 count."""
        return self.worst <= 1.0 + 1e-6


def population_moves(
    mode: dict,
    rig: str = 'carriage',
    machines: int = 100,
    steps=None,
    seed: int = 0,
    spread: float = 0.3,
    rig_changes: dict | None = None,
    **loop,
) -> Population:
    """
    Return the moves of ``steps`` (default 8) with ``mode``.

    They run on ``machines`` machines drawn around ``rig``.

    ``spread`` 0 with one machine is the nominal rig alone; ``rig_changes`` alter the rig of
    ``rig`` (its parameter names) before the population is drawn around it; ``loop`` goes to
    :func:`~stickslip_ros.control.closed_loop.simulate` (``delay``, ``accelerometer``).
    """
    steps = moves(8) if steps is None else steps
    params = {**SETTINGS[rig], **mode}
    ctrl = ControllerConfig().with_changes(params)
    cfg = population(
        machines,
        spread,
        seed,
        RigConfig().with_changes({**RIGS[rig], **(rig_changes or {})}),
        SPREAD_ALSO[rig],
    )
    refs, ends = move_schedule(steps, ctrl)
    run = simulate(cfg, ctrl, ends[-1] + 1e-9, refs, **loop)
    worst, true_worst, force = np.zeros(machines), np.zeros(machines), np.zeros(machines)
    for (t0, xt), t1 in zip(refs, ends):
        w = (run.t > t1 - 1.0) & (run.t <= t1)
        worst = np.maximum(worst, np.abs(xt - run.position[w]).max(axis=0) / COUNT)
        true_worst = np.maximum(true_worst, np.abs(xt - run.true_position[w]).max(axis=0) / COUNT)
        force = np.maximum(force, np.ptp(run.effort[w], axis=0))
    return Population(worst, true_worst, force)


def commissioned_moves(rig_changes: dict, identified: dict, seed: int = 0,
                       steps=None, **loop) -> list[MoveResult]:
    """
    Return the moves of ``two_mass`` commissioned by an identification, on its own rig.

    ``rig_changes``: the rig (changes to the default one, the motor the only actuator);
    ``identified``: the parameter file's values an identification through the motor wrote for
    it. The controller is config/controller_belt.yaml's (the study's belt-drive settings and
    mode two_mass) with those values over it, nothing else; the core closed loop, 8 moves from
    10 um to 20 mm both ways by default (``loop``: :func:`~..control.closed_loop.simulate`'s
    ``delay``, ``accelerometer``). Each result also carries the true position's worst over the
    last second (:attr:`MoveResult.true_worst`).
    """
    ctrl = ControllerConfig().with_changes({**SETTINGS['belt drive'], 'mode': 'two_mass',
                                            **identified})
    rig = RigConfig().with_changes({**RIGS['belt drive'], **rig_changes, 'sim.seed': seed})
    return own_rig_moves(rig, ctrl, steps, **loop)


def own_rig_moves(rig: RigConfig, ctrl: ControllerConfig, steps=None,
                  **loop) -> list[MoveResult]:
    """
    Return the moves of ``steps`` (m; default 8, 10 um to 20 mm both ways) of ``ctrl`` on ``rig``.

    One machine, the core closed loop (``loop``: :func:`~..control.closed_loop.simulate`'s
    options); each result also carries the true position's worst over the last second.
    """
    steps = moves(8) if steps is None else steps
    refs, ends = move_schedule(steps, ctrl)
    run = simulate(rig, ctrl, ends[-1] + 1e-9, refs, **loop)
    out = []
    for r, (t0, x), t1 in zip(judge(run.t, run.position, steps, [t for t, _ in refs],
                                    [x for _, x in refs], ends), refs, ends):
        last = (run.t > t1 - 1.0) & (run.t <= t1)
        true = float(np.abs(x - run.true_position[last]).max() / COUNT)
        out.append(dataclasses.replace(r, true_worst=true))
    return out


def commissioned_job(rig_changes: dict, seed: int, label: str = '',
                     loop: dict | None = None) -> dict | str:
    """
    Identify a rig through the motor, then run ``two_mass`` commissioned from that file alone.

    The identification's outcome (:func:`~.identification_study.belt_run`, without the file)
    and ``moves``: the :class:`MoveResult` of each move; or why the identification stopped.
    ``loop``: :func:`commissioned_moves`'s closed-loop options.
    """
    from .identification_study import belt_run   # it imports this module's rigs
    run = belt_run(rig_changes, seed, label)
    if isinstance(run, str):
        return run
    identified = run.pop('identified')
    return {**run, 'moves': commissioned_moves(rig_changes, identified, seed, **(loop or {}))}


# the friction sets pid_ff is loaded with on each identified rig: the identification's file, the
# rig's own values, and none (the controller's defaults: the default rig's friction, 5 kg)
FF_SETS = ('identified', 'true', 'default')


def true_set(rig: RigConfig) -> dict:
    """Return the controller's ``mass`` and ``friction.*`` parameters of the rig's truth."""
    return {'mass': rig.carriage.mass,
            **{f'friction.{k}': v for k, v in dataclasses.asdict(rig.friction).items()}}


def identified_ff_job(changes: dict, seed: int, label: str = '') -> dict | str:
    """
    Identify a carriage rig, then move it with ``pid_ff`` on each of :data:`FF_SETS`.

    ``changes``: a rig of the identification study's population (its actuator and experiment
    force limit, :data:`~.identification_study.POPULATION_EFFORT`), positioned as the study's
    carriage rig (:data:`RIGS`, the drive a free mass) with the controller's effort limit at the
    rig's actuator limit and the study's carriage settings. The identification's outcome
    (:func:`~.identification_study.one_run`, without the file) and ``moves``: per set, the
    :class:`MoveResult` of each move; or why the identification stopped.
    """
    from .identification_study import POPULATION_EFFORT, one_run   # it imports this module
    run = one_run(changes, seed, label, POPULATION_EFFORT)
    if isinstance(run, str):
        return run
    rig = RigConfig().with_changes({**changes, **RIGS['carriage'], 'sim.seed': seed})
    sets = {'identified': run.pop('identified'), 'true': true_set(rig), 'default': {}}
    base = {**SETTINGS['carriage'], 'mode': 'pid_ff', 'effort_limit': rig.limits.max_effort}
    return {**run, 'moves': {name: own_rig_moves(rig, ControllerConfig().with_changes(
        {**base, **values})) for name, values in sets.items()}}


def identified_ff_table(rigs: int, seeds: int, draw: int = 0, **cluster) -> str:
    """
    Return ``pid_ff`` with each friction set over the identification study's population.

    :data:`~.identification_study.POPULATION` (``draw`` its seed), ``seeds`` noise seeds each;
    the runs whose identification gave vs apart from those where it is only a bound or not
    resolved. Per set: the (run, move) pairs and the runs with every move within 1 count, the
    largest error, and the runs in which the set held a move worse than the true set did (its
    worst error more than a count above the true set's). A run whose identification stopped has
    no moves and is named. ``cluster`` goes to :func:`~.cluster.run_jobs`.
    """
    from .identification_study import draw_population
    jobs = [(c, s, f'rig {i}') for i, c in enumerate(draw_population(rigs, draw))
            for s in range(seeds)]
    runs = run_jobs(identified_ff_job, jobs, label='identified pid_ff', **cluster)
    done = [r for r in runs if isinstance(r, dict)]
    fitted = [not (r['vs_bound'] or r['u.friction.stribeck_velocity']) for r in done]
    rows = []
    for group, keep in (('vs identified', True), ('vs a bound or not resolved', False)):
        these = [r for r, f in zip(done, fitted) if f == keep]
        if not these:
            continue
        true = np.array([[m.worst for m in r['moves']['true']] for r in these]).max(axis=1)
        for name in FF_SETS:
            worst = np.array([[m.worst for m in r['moves'][name]] for r in these])
            rows.append([f'{group} ({len(these)} runs)', name,
                         f'{np.mean(worst <= 1 + 1e-6) * 100:.1f} %',
                         f'{int(np.sum(worst.max(axis=1) <= 1 + 1e-6))}/{len(these)}',
                         f'{worst.max():.1f}',
                         f'{int(np.sum(worst.max(axis=1) > true + 1.0))}/{len(these)}'])
    return _table(
        f'pid_ff with the identified set: {rigs} rigs of the identification population (draw '
        f'{draw}) x {seeds} noise seeds, identified ({len(done)}/{len(runs)}), then 8 moves each '
        'with each friction set', ['runs', 'friction set', '(run, move) within 1 count',
                                   'runs within 1 count', 'max |e| [counts]',
                                   'runs worse than the true set by > 1 count'], rows) + ''.join(
        f'\n  stopped: {r}' for r in runs if isinstance(r, str))


def monte_carlo(
    mode: dict, rig: str = 'carriage', machines: int = 100, steps=None, seed: int = 0, **kw
):
    """
    Per machine: (all moves within 1 count?, largest last-second |error| in counts).

    See population_moves.
    """
    p = population_moves(mode, rig, machines, steps, seed, **kw)
    return p.ok, p.worst


@dataclass(frozen=True)
class DampingResult:
    velocity: float            # drive speed, m/s
    jump_exact: float          # theory, m
    jump_uncontrolled: float   # measured without control, m
    gain_theory: float         # least added damping from the theory (margin 0), N s/m
    gain_bisection: float      # least gain without sticking found by simulation, N s/m
    gain_optimum: float        # the controller's gain with its margin, N s/m
    sticks_after_2s: int       # stick phases after 2 s with the optimum gain


def _sticks(
    cfg: RigConfig, ctrl: ControllerConfig | None, v: float, duration: float
) -> tuple[int, object]:
    """Stick phases of the true carriage speed after 2 s (None: no control), and the run."""
    run = simulate(cfg, ctrl, duration, drive_velocity=v)
    late = run.t > 2.0
    return len(metrics.stick_phases(run.velocity[late], 0.05 * v)), run


def active_damping(rig: dict | None = None, fraction: float = 0.5, duration: float = 6.0,
                   tolerance: float = 0.01) -> DampingResult:
    """
    Stick-slip at ``fraction`` of v_c without control, with the optimum gain, and the least gain.

    ``rig``: changes to the default rig (whose drive is a velocity source, actuator on the
    carriage).
    """
    cfg = RigConfig().with_changes(rig or {})
    op = operating_point(cfg, 1e-3)
    v = fraction * op.critical_velocity
    op = operating_point(cfg, v)
    _, free = _sticks(cfg, None, v, duration)
    late = free.t > 1.0
    st = metrics.stick_slip_stats(free.t[late], free.true_position[late], free.velocity[late], v)
    base = {
        'mode': 'active_damping',
        **{k: v for k, v in (rig or {}).items() if k.startswith('friction.')},
    }
    ctrl = ControllerConfig().with_changes(base)
    sticks, _ = _sticks(cfg, ctrl, v, duration)
    k, m = cfg.belt.stiffness, cfg.carriage.mass
    g_theory = theory.least_added_damping(stiction_drop(cfg.friction), v, k, m, cfg.belt.damping,
                                          -cfg.friction.viscous, 0.0, exact=True)
    lo, hi = 0.0, 2.0 * g_theory
    while hi - lo > tolerance * g_theory:   # least gain with no stick phase after 2 s
        mid = 0.5 * (lo + hi)
        n, _ = _sticks(
            cfg, ControllerConfig().with_changes({**base, 'active_damping.gain': mid}), v, duration
        )
        lo, hi = (mid, hi) if n else (lo, mid)
    gain = optimum_gain(ctrl.active_damping, ctrl.friction, ctrl.belt, ctrl.mass, v)
    return DampingResult(v, op.jump, st.jump, g_theory, hi, gain, sticks)


def slow_tracking(mode: dict, speed: float, rig: str = 'carriage', duration: float = 3.0):
    """RMS tracking error (m) and stick phases while following a ramp at ``speed`` (m/s)."""
    params = {**SETTINGS[rig], **mode, 'trajectory.max_velocity': speed,
              'trajectory.max_acceleration': max(speed * 20.0, 1e-5)}
    ctrl = ControllerConfig().with_changes(params)
    run = simulate(RigConfig().with_changes(RIGS[rig]), ctrl, duration + 0.5, [(0.0, 1.0)])
    w = run.t > 0.5    # after the start-up transient
    rms = float(np.sqrt(np.mean((run.desired[w] - run.position[w]) ** 2)))
    return rms, len(metrics.stick_phases(run.velocity[w], 0.1 * speed, min_samples=5))


# --- the tables --------------------------------------------------------------------------
def _table(title: str, header: list[str], rows: list[list[str]]) -> str:
    return markdown_table(header, rows, title, align=True)


def p2p_table(results: dict) -> str:
    rows = []
    for (rig, name), res in results.items():
        final = np.array([abs(r.final) for r in res])
        worst = np.array([r.worst for r in res])
        settle = np.array([r.settle for r in res])
        hunt = np.array([r.hunting for r in res])
        ok = sum(r.ok for r in res)
        rows.append(
            [
                rig,
                name,
                f'{ok}/{len(res)}',
                f'{final.max():.0f}',
                f'{worst.max():.0f}',
                f'{hunt.max():.0f}',
                f'{np.median(settle):.3f}' if np.isfinite(np.median(settle)) else 'never',
            ]
        )
    return _table('Point-to-point moves, 10 um to 20 mm both ways (through the topics)',
                  ['rig', 'mode', 'within 1 count', 'max final |e| [counts]', 'max |e| last 1 s',
                   'max hunting p-p [counts]', 'median settle [s]'], rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--machines', type=int, default=100)
    ap.add_argument('--quick', action='store_true', help='fewer moves and machines (a smoke run)')
    ap.add_argument('--only', nargs='+', choices=PARTS + [COMMISSIONED, IDENTIFIED_FF],
                    default=PARTS,
                    help='which studies to run (default: all but commissioned, identified_ff)')
    ap.add_argument('--rigs', type=int, default=20,
                    help='commissioned, identified_ff: rigs of the population (belt, carriage)')
    ap.add_argument('--seeds', type=int, default=3,
                    help='commissioned, identified_ff: noise seeds per rig')
    ap.add_argument('--draw', type=int, default=0,
                    help='commissioned, identified_ff: seed of the rigs drawn (a fresh draw '
                    'checks the figures)')
    ap.add_argument('--sensitivity-machines', type=int, default=5,
                    help='commissioned: machines per row of the sensitivity rows')
    ap.add_argument('--scheduler', help='address of a running Dask scheduler for the population '
                    'studies (default: a local cluster, one worker per core)')
    ap.add_argument('--serial', action='store_true', help='no Dask: one job after another')
    args = ap.parse_args(argv)
    cluster = {'scheduler': args.scheduler, 'serial': args.serial}
    try:
        return _run(args, cluster)
    except ClusterError as e:
        print(f'control_study: {e}', file=sys.stderr)
        return 2


def _run(args, cluster: dict) -> int:
    """Run the parts of the study ``args.only`` names, their tables on stdout."""
    steps = moves(6) if args.quick else moves()
    machines = 10 if args.quick else args.machines
    t0 = time.monotonic()
    rig_eq8 = RigConfig()
    print(
        f'Default rig: 1 count = {COUNT * 1e6:g} um; eq. (8) worst-case error through the belt '
        f'2 dF/k = {2 * stiction_drop(rig_eq8.friction) / rig_eq8.belt.stiffness / COUNT:.0f} '
        'counts'
    )
    if 'p2p' in args.only:
        results = {}
        for rig in RIGS:
            for name, mode in RIG_MODES[rig].items():
                results[(rig, name)] = point_to_point(mode, rig, steps)
                print(f'  p2p {rig} {name}: done ({time.monotonic() - t0:.0f} s)', file=sys.stderr)
        print(p2p_table(results))
    if 'machines' in args.only:
        rows = []
        pairs = [(rig, name, mode) for rig in RIGS for name, mode in RIG_MODES[rig].items()]
        pops = run_jobs(population_moves, [(mode, rig, machines) for rig, _, mode in pairs],
                        label='machines', **cluster)
        for (rig, name, _), p in zip(pairs, pops):
            rows.append(
                [
                    rig,
                    name,
                    f'{p.ok.mean() * 100:.0f} %',
                    f'{np.median(p.worst):.1f}',
                    f'{p.worst.max():.0f}',
                    f'{p.true_worst.max():.2f}',
                    f'{np.median(p.force_spread):.2f}',
                ]
            )
        print(f'  machines: done ({time.monotonic() - t0:.0f} s)', file=sys.stderr)
        print(
            _table(
                f'{machines} machines, +-30 % in m, Fc, Fs, vs, sigma0, k (through the belt also '
                'drive mass '
                f'and belt damping); 8 moves each (batched core sim)',
                [
                    'rig',
                    'mode',
                    'machines within 1 count',
                    'median worst |e| [counts]',
                    'max [counts]',
                    'max true |e| [counts]',
                    'median force p-p at hold [N]',
                ],
                rows,
            )
        )
    if 'sensitivity' in args.only:
        print(sensitivity_table(machines, **cluster))
    if 'damping' in args.only:
        print(damping_table())
    if 'tracking' in args.only:
        print(tracking_table())
    rigs, seeds = (4, 1) if args.quick else (args.rigs, args.seeds)
    if COMMISSIONED in args.only:
        print(commissioned_table(rigs, seeds, args.draw, **cluster))
        print(commissioned_sensitivity_table(2 if args.quick else args.sensitivity_machines,
                                             **cluster))
    if IDENTIFIED_FF in args.only:
        print(identified_ff_table(rigs, seeds, args.draw, **cluster))
    print(f'\n({time.monotonic() - t0:.0f} s)')
    return 0


# one change each: rig parameters, or how the loop runs (closed_loop.simulate's delay and
# accelerometer)
SENSITIVITY = {
    'nominal': {},
    'drive encoder 1 um': {'sensor.drive_resolution': 1e-6},
    'drive encoder 20 um': {'sensor.drive_resolution': 2e-5},
    'drive encoder 50 um': {'sensor.drive_resolution': 5e-5},
    'belt 10 kN/m': {'belt.stiffness': 1e4},
    'belt 5 kN/m': {'belt.stiffness': 5e3},
    'motor limit 25 N': {'limits.max_effort': 25.0},
    'one more sample of delay': {'delay': 1},
    'no accelerometer': {'accelerometer': False},
}


def _split(changes: dict) -> tuple[dict, dict]:
    """Split a SENSITIVITY row's changes: (rig parameters, closed_loop.simulate's options)."""
    loop = {k: v for k, v in changes.items() if k in ('delay', 'accelerometer')}
    return {k: v for k, v in changes.items() if k not in loop}, loop


def sensitivity_job(changes: dict, machines: int) -> Population:
    """two_mass through the belt on a population whose rig has ``changes`` (SENSITIVITY)."""
    rig_changes, loop = _split(changes)
    ctrl_changes = (
        {'belt.stiffness': changes['belt.stiffness']} if 'belt.stiffness' in changes else {}
    )
    if 'limits.max_effort' in changes:
        ctrl_changes['effort_limit'] = changes['limits.max_effort']
    return population_moves({'mode': 'two_mass', **ctrl_changes}, 'belt drive', machines,
                            rig_changes=rig_changes, **loop)


def sensitivity_table(machines: int, **cluster) -> str:
    """
    two_mass through the belt on rigs that differ from the paper's in one respect each.

    ``cluster`` goes to :func:`~.cluster.run_jobs` (``scheduler``, ``serial``).
    """
    rows = []
    pops = run_jobs(sensitivity_job, [(c, machines) for c in SENSITIVITY.values()],
                    label='sensitivity', **cluster)
    for name, p in zip(SENSITIVITY, pops):
        rows.append([name, f'{p.ok.mean() * 100:.0f} %', f'{np.median(p.worst):.1f}',
                     f'{p.worst.max():.0f}'])
    return _table(
        f'two_mass through the belt: {machines} machines, +-30 %, 8 moves each, one change at a '
        'time',
        ['rig', 'machines within 1 count', 'median worst |e| [counts]', 'max [counts]'],
        rows,
    )


def _commissioned_row(name: str, runs: list) -> list[str]:
    """Return a table row over runs of :func:`commissioned_job`: outcomes, the moves' figures."""
    done = [r for r in runs if isinstance(r, dict)]
    ms = [m for r in done for m in r['moves']]
    if not ms:
        return [name, f'{len(done)}/{len(runs)}', '-', '-', '-', '-', '-']
    worst = np.array([m.worst for m in ms])
    small = [m.settle for m in ms if abs(m.step) <= 1e-3 + 1e-12]
    machines = np.mean([max(m.worst for m in r['moves']) <= 1 + 1e-6 for r in done])
    return [name, f'{len(done)}/{len(runs)}', f'{np.mean(worst <= 1 + 1e-6) * 100:.1f} %',
            f'{machines * 100:.0f} %', f'{worst.max():.0f}',
            f'{max(m.true_worst for m in ms):.2f}',
            f'{np.median(small):.3f}' if small else '-']


COMMISSIONED_HEADER = ['rigs', 'identified', '(machine, move) within 1 count',
                       'machines within 1 count', 'max |e| [counts]', 'max true |e| [counts]',
                       'median settle, moves <= 1 mm [s]']


def commissioned_table(rigs: int, seeds: int, draw: int = 0, **cluster) -> str:
    """
    Return two_mass commissioned from an identification through the motor, over the population.

    The identification study's population (:data:`~.identification_study.BELT_POPULATION`,
    ``draw`` its seed), ``seeds`` noise seeds each; rows for the whole and for its soft belts and
    coarse drive encoders. A run whose identification stopped counts as not identified and has
    no moves. ``cluster`` goes to :func:`~.cluster.run_jobs`.
    """
    from .identification_study import BELT_CHECKED, draw_belt_population, population_table
    population = draw_belt_population(rigs, draw)
    jobs = [(c, s, f'rig {i}') for i, c in enumerate(population) for s in range(seeds)]
    runs = run_jobs(commissioned_job, jobs, label='commissioned', **cluster)
    groups = [('all', lambda c: True),
              ('belt 5-10 kN/m', lambda c: c['belt.stiffness'] <= 1e4),
              ('drive encoder 10-20 um', lambda c: c['sensor.drive_resolution'] >= 1e-5)]
    rows = [_commissioned_row(f'{name} ({sum(map(keep, population))} rigs)',
                              [r for r, (c, _, _) in zip(runs, jobs) if keep(c)])
            for name, keep in groups]
    failed = [r for r in runs if isinstance(r, str)]
    identified = [r if isinstance(r, str) else {k: v for k, v in r.items() if k != 'moves'}
                  for r in runs]
    return (_table(
        f'two_mass commissioned through the motor: {rigs} rigs of the belt population (draw '
        f'{draw}) x {seeds} noise seeds, identified, then 8 moves each with the identified file '
        'alone', COMMISSIONED_HEADER, rows) + ''.join(f'\n  stopped: {r}' for r in failed)
        + '\n\nThe identifications of those runs:\n\n'
        + population_table(identified, BELT_CHECKED))


def commissioned_sensitivity_table(machines: int, **cluster) -> str:
    """
    Return the sensitivity rows commissioned: each machine identified, two_mass on its own file.

    ``machines`` per row, drawn +-30 % around the paper's rig with the row's one change.
    """
    jobs, names = [], []
    for name, changes in SENSITIVITY.items():
        rig_changes, loop = _split(changes)
        rig = {**RIGS['belt drive'], **rig_changes}
        drawn = population_changes(machines, 0.3, 0, RigConfig().with_changes(rig),
                                   SPREAD_ALSO['belt drive'])
        for i in range(machines):
            jobs.append(({**rig, **{k: float(v[i]) for k, v in drawn.items()}}, 0,
                         f'{name} machine {i}', loop))
            names.append(name)
    runs = run_jobs(commissioned_job, jobs, label='sensitivity commissioned', **cluster)
    rows = [_commissioned_row(name, [r for r, n in zip(runs, names) if n == name])
            for name in SENSITIVITY]
    return _table(f'two_mass commissioned through the motor, {machines} machines per row, '
                  '+-30 %, one change at a time', COMMISSIONED_HEADER, rows)


def damping_table() -> str:
    rows = []
    for model in ('lugre', 'coulomb'):
        d = active_damping({'friction.model': model})
        rows.append(
            [
                model,
                f'{d.velocity * 1e3:.2f}',
                f'{d.jump_uncontrolled * 1e6:.1f} / {d.jump_exact * 1e6:.1f} '
                f'({(d.jump_uncontrolled / d.jump_exact - 1) * 100:+.1f} %)',
                f'{d.gain_theory:.1f} ({(d.gain_theory / d.gain_bisection - 1) * 100:+.1f} %)',
                f'{d.gain_bisection:.1f}',
                f'{d.gain_optimum:.1f} ({(d.gain_optimum / d.gain_bisection - 1) * 100:+.1f} %)',
                str(d.sticks_after_2s),
            ]
        )
    return _table(
        'Optimum active damping at 0.5 v_c (drive as velocity source, actuator on the carriage)',
        [
            'friction',
            'v [mm/s]',
            'jump without control: measured / exact [um]',
            'least gain, theory margin 0 [N s/m]',
            'least gain, bisection in sim',
            'controller gain, margin 20 %',
            'stick phases after 2 s',
        ],
        rows,
    )


def tracking_table() -> str:
    speeds_mm_min = [0.18, 1.8, 18.0, 180.0]
    rows = []
    for name, mode in MODES.items():
        cells = [name]
        for s in speeds_mm_min:
            rms, sticks = slow_tracking(mode, s / 60e3)
            cells.append(f'{rms / COUNT:.2f} / {sticks}')
        rows.append(cells)
    return _table('Slow tracking, carriage actuator: RMS error [counts] / stick phases, per speed',
                  ['mode'] + [f'{s:g} mm/min' for s in speeds_mm_min], rows)


if __name__ == '__main__':
    sys.exit(main())
