"""
Accuracy of the identification on the simulated rig: 3 true parameter sets x 10 noise seeds.

Each run is the full experiment suite of :mod:`stickslip_ros.identification.experiments`
on the default rig (1 um position noise, 5 um quantisation, accelerometer
noise), with the truth changed to the set's values and the sensor seed
changed per run; the estimates come from :func:`~stickslip_ros.core.identification.identify`
on the samples alone. ``main()`` prints, per parameter and set, the worst
relative error over the seeds against the tolerance of each parameter (TOLERANCE).
``python -m stickslip_ros.tools.identification_study [--seeds N]``.

``--population N`` draws N rigs across the ranges of :data:`POPULATION` instead (3 seeds each
unless ``--seeds`` says otherwise; ``--draw SEED`` another draw of rigs) and prints how many runs
completed, stopped at a stated limit (``experiment.max_effort`` and the like, named by the suite)
or failed, and per parameter the worst and mean error, the runs within tolerance, the runs that
do not resolve it and, for vs and sigma0, the runs that only bound it.

``--rig belt`` does the same for the paper's own rig, identified through the motor alone
(:mod:`~stickslip_ros.identification.motor_suite`): the population of
:data:`BELT_POPULATION` around config/rig_belt.yaml, the two-mass model checked besides the
friction (:data:`BELT_CHECKED`).
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import time

import numpy as np

from ..identification.data import Knowns
from ..identification.detection import identify
from ..identification.experiments import ExperimentParams, simulate_suite
from ..identification.motor_detection import identify_motor
from ..identification.motor_suite import simulate_motor_suite
from ..identification.result import RESOLVED
from ..identification.stribeck_fit import StribeckFit
from ..params import iter_specs
from .control_study import RIGS
from ..rig.config import RigConfig
from .cluster import ClusterError, run_jobs
from .tables import markdown_table

# Three machines: the default rig, a heavier carriage with more friction, a light one with less.
TRUTHS = {
    'default': {},
    'heavy': {
        'carriage.mass': 8.0,
        'friction.coulomb': 12.0,
        'friction.static': 16.0,
        'friction.stribeck_velocity': 3e-4,
        'friction.viscous': 5.0,
        'friction.sigma0': 5e7,
        'friction.sigma1': 4000.0,
    },
    'light': {
        'carriage.mass': 3.0,
        'friction.coulomb': 5.0,
        'friction.static': 6.0,
        'friction.stribeck_velocity': 1.5e-4,
        'friction.viscous': 1.5,
        'friction.sigma0': 1.5e7,
        'friction.sigma1': 1300.0,
    },
}
# name in the result, rig parameter of the truth, tolerance (relative)
CHECKED = [
    ('mass', 'carriage.mass', 0.03),
    ('friction.coulomb', 'friction.coulomb', 0.03),
    ('friction.static', 'friction.static', 0.03),
    ('friction.viscous', 'friction.viscous', 0.03),
    ('friction.stribeck_velocity', 'friction.stribeck_velocity', 0.15),
    ('friction.sigma0', 'friction.sigma0', 0.25),
    ('friction.sigma1', 'friction.sigma1', 0.30),
]


# (low, high, log-spaced?) of the population's true values; sigma0, sigma1 and the belt damping
# follow from them as on the default rig (bristles 3.75e6 N/m per N of Fc, damping ratio 0.1 for
# the bristles and 0.095 for the belt)
POPULATION = {
    'carriage.mass': (2.0, 20.0, True),
    'belt.stiffness': (5e3, 2e5, True),
    'friction.coulomb': (2.0, 40.0, True),
    'static_ratio': (1.05, 1.6, False),
    'friction.stribeck_velocity': (5e-5, 2e-3, True),
    'friction.viscous': (0.5, 30.0, True),
}
# what a suite's abort names when the rig is beyond a limit the user set
STATED_LIMITS = ('experiment.max_effort', 'experiment.max_speed')
# N: the population's actuator (its guard's limits.max_effort) and the experiments' force limit
# (experiment.max_effort): Fs reaches 64 N across POPULATION, so the defaults of the 8 N rig (50
# and 30 N) would stop a fifth of the runs at the limit, as a user with such a rig would not
POPULATION_ACTUATOR = 120.0
POPULATION_EFFORT = 100.0
# the parameters a run may give only as a bound: its flag, where an honest bound has the truth,
# and the sign of the error there (vs from above, sigma0 from below)
BOUNDS = {'friction.stribeck_velocity': ('vs_bound', 'below', 1.0),
          'friction.sigma0': ('sigma0_bound', 'above', -1.0)}


def draw_population(n: int, seed: int = 0) -> list[dict]:
    """``n`` rigs' changes to the default rig, drawn uniformly (log-uniformly) in POPULATION."""
    rng = np.random.default_rng(seed)
    return [_scaled(_draw(rng, POPULATION)) for _ in range(n)]


def _draw(rng: np.random.Generator, ranges: dict) -> dict:
    """Draw one value per name of ``ranges`` ((low, high, log-uniform?)), in their order."""
    return {k: float(np.exp(rng.uniform(np.log(lo), np.log(hi))) if log else rng.uniform(lo, hi))
            for k, (lo, hi, log) in ranges.items()}


def _scaled(v: dict) -> dict:
    """
    Return the rig changes of drawn values ``v``: belt, friction, bristles as on the default rig.

    The belt damping at a carriage-side damping ratio of 0.095, sigma0 3.75e6 per N of Fc (0.27 um
    of pre-sliding), sigma1 at 0.1 of its critical damping; the population's actuator.
    """
    m, k, fc = v['carriage.mass'], v['belt.stiffness'], v['friction.coulomb']
    sigma0 = 3.75e6 * fc
    return {'carriage.mass': m, 'belt.stiffness': k, 'belt.damping': 0.19 * np.sqrt(k * m),
            'friction.coulomb': fc, 'friction.static': fc * v['static_ratio'],
            'friction.stribeck_velocity': v['friction.stribeck_velocity'],
            'friction.viscous': v['friction.viscous'], 'friction.sigma0': sigma0,
            'friction.sigma1': 0.2 * np.sqrt(sigma0 * m),
            'limits.max_effort': POPULATION_ACTUATOR}


# The paper's rig through the motor: carriage, drive, belt (its damping as on the default rig,
# carriage-side damping ratio 0.095), friction and the drive encoder, log-uniform but the ratio;
# the drive's damping 5 N s/m per kg of it, the bristles as POPULATION's; the motor limit as above
BELT_POPULATION = {
    'carriage.mass': (2.0, 20.0, True),
    'drive.mass': (0.3, 3.0, True),
    'belt.stiffness': (5e3, 2e5, True),
    'friction.coulomb': (2.0, 25.0, True),
    'static_ratio': (1.05, 1.6, False),
    'friction.stribeck_velocity': (5e-5, 2e-3, True),
    'friction.viscous': (0.5, 30.0, True),
    'sensor.drive_resolution': (1e-6, 2e-5, True),
}
# name in the result, rig parameter of the truth (None: the carriage mass, mass less the drive's),
# tolerance
BELT_CHECKED = [
    ('mass', 'moved', 0.03),
    ('carriage', 'carriage.mass', 0.03),
    ('two_mass.drive_mass', 'drive.mass', 0.03),
    ('belt.stiffness', 'belt.stiffness', 0.03),
    ('friction.coulomb', 'friction.coulomb', 0.03),
    ('friction.static', 'friction.static', 0.03),
    ('friction.viscous', 'friction.viscous', 0.05),
    ('friction.stribeck_velocity', 'friction.stribeck_velocity', 0.15),
]


def draw_belt_population(n: int, seed: int = 0) -> list[dict]:
    """``n`` rigs' changes to the default rig, the motor the only actuator (as rig_belt.yaml)."""
    rng = np.random.default_rng(seed)
    rigs = []
    for _ in range(n):
        v = _draw(rng, BELT_POPULATION)
        rigs.append({**RIGS['belt drive'], **_scaled(v), 'drive.mass': v['drive.mass'],
                     'drive.damping': 5.0 * v['drive.mass'],
                     'sensor.drive_resolution': v['sensor.drive_resolution']})
    return rigs


def truth(changes: dict, seed: int) -> RigConfig:
    return RigConfig().with_changes({**changes, 'sim.seed': seed})


def belt_run(changes: dict, seed: int, label: str = '',
             max_effort: float = POPULATION_EFFORT) -> dict | str:
    """
    Return one identification through the motor: errors by name, as :func:`one_run`, or why not.

    Besides them ``identified``: the parameter file's values (the control study commissions
    ``two_mass`` with them).
    """
    rig = truth(changes, seed)
    label = f'{label} seed {seed}'
    data, end, _ = simulate_motor_suite(rig, ExperimentParams(max_effort=max_effort))
    if end != 'done':
        return f'{label}: the suite stopped: {end}'
    s = rig.sensor
    try:
        result = identify_motor(data, Knowns(resolution=s.position_resolution,
                                             drive_resolution=s.drive_resolution,
                                             position_noise=s.position_noise),
                                rig.limits.max_effort)
    except ValueError as e:
        return f'{label}: {e}'
    got, stderr, loose = result.parameters(), result.uncertainties(), result.unresolved()
    got['carriage'] = result.carriage_mass
    stderr['carriage'] = result.model.stderr['carriage_mass']
    flat = {k: v for k, v, _ in iter_specs(rig)}
    flat['moved'] = rig.carriage.mass + rig.drive.mass
    return {**{key: got[key] / flat[src] - 1.0 for key, src, _ in BELT_CHECKED},
            **{'z.' + key: (got[key] - flat[src]) / stderr.get(key, math.nan)
               for key, src, _ in BELT_CHECKED},
            **{'u.' + key: key in loose for key, _, _ in BELT_CHECKED},
            'vs_bound': bool(result.stribeck_bound), 'sigma0_bound': False,
            'rig_time': float(data.t[-1]), 'identified': result.parameters()}


def one_run(changes: dict, seed: int, label: str = '',
            max_effort: float = ExperimentParams().max_effort) -> dict | str:
    """
    Return the relative errors of one run by parameter name, or why it failed.

    ``max_effort``: the experiments' force limit, N (``experiment.max_effort``).

    ``vs_bound`` and ``sigma0_bound`` among them: whether vs came out only as an upper bound,
    sigma0 only as a lower one; ``z.<name>``: the error over the standard error the result states
    (NaN where it states none); ``u.<name>``: whether the result says the data do not resolve it
    (:meth:`~stickslip_ros.identification.result.Identification.unresolved`); ``identified``: the
    parameter file's values (the control study loads ``pid_ff`` with them).
    """
    rig = truth(changes, seed)
    label = f'{label} seed {seed}'
    data, end = simulate_suite(rig, ExperimentParams(max_effort=max_effort))
    if end != 'done':
        return f'{label}: the suite aborted: {end}'
    try:
        result = identify(data, Knowns(rig.belt.stiffness, rig.belt.damping,
                                       rig.sensor.position_resolution))
    except ValueError as e:
        return f'{label}: {e}'
    got, stderr, loose = result.parameters(), result.uncertainties(), result.unresolved()
    flat = {k: v for k, v, _ in iter_specs(rig)}
    return {**{key: got[key] / flat[src] - 1.0 for key, src, _ in CHECKED},
            **{'z.' + key: (got[key] - flat[src]) / stderr.get(key, math.nan)
               for key, src, _ in CHECKED},
            **{'u.' + key: key in loose for key, _, _ in CHECKED},
            'vs_bound': bool(result.stribeck_bound), 'sigma0_bound': bool(result.sigma0_bound),
            'vs_outcome': vs_outcome(result.stribeck, 'friction.stribeck_velocity' in loose),
            'drop_over_vs': drop_over_vs(rig), 'label': label,
            'vs_chi2': result.stribeck.chi2 if isinstance(result.stribeck, StribeckFit)
            else math.nan, 'identified': result.parameters()}


def drop_over_vs(rig: RigConfig) -> float:
    """
    Return how fast the stiction drop flings the carriage on its belt, in vs.

    (Fs - Fc) / sqrt(k m) (m/s) is the peak speed of a mass on a spring whose force drops by Fs -
    Fc at once: the break-away's slip where vs is small. Friction falls through the Stribeck curve
    within it only where this is several vs.
    """
    f, k, m = rig.friction, rig.belt.stiffness, rig.carriage.mass
    return (f.static - f.coulomb) / math.sqrt(k * m) / f.stribeck_velocity


def vs_outcome(stribeck: StribeckFit | str, loose: bool) -> str:
    """Return what the transients' fit gave, its run's own figures left out (the reason's kind)."""
    if isinstance(stribeck, StribeckFit):
        return f'given with a standard error over {100 * RESOLVED:.0f} %' if loose else 'given'
    text = re.sub(r'\s*\([^()]*\)', '', stribeck)
    return re.sub(r'(?<![\w.])[-+]?\d[\d.]*(e[-+]?\d+)?', '#', text)   # not sigma0's 0


def outside(results: list, checked: list = CHECKED) -> list[str]:
    """Return a line per value given (not a bound, resolved) outside its tolerance: which run."""
    lines = []
    for r in results:
        if not isinstance(r, dict):
            continue
        for key, _, tol in checked:
            bounded = r.get(BOUNDS.get(key, ('',))[0], False)
            if not bounded and not r['u.' + key] and abs(r[key]) > tol:
                lines.append(f'{r.get("label", "a run")}: {key} {100 * r[key]:+.1f} % '
                             f'({r["z." + key]:+.1f} stated errors)')
    return lines


def vs_outcome_table(results: list, tolerance: float = 0.15) -> str:
    """
    Return the completed runs by what the transients' fit gave for vs, and their drop's speed.

    The drop's speed in vs (:func:`drop_over_vs`) says which rigs the break-away can tell vs on.
    """
    done = [r for r in results if isinstance(r, dict) and 'vs_outcome' in r]
    rows = []
    for kind in sorted({r['vs_outcome'] for r in done},
                       key=lambda k: (not k.startswith('given'), k)):
        runs = [r for r in done if r['vs_outcome'] == kind]
        e = np.array([r['friction.stribeck_velocity'] for r in runs])
        drop = np.array([r['drop_over_vs'] for r in runs])
        rows.append([kind, str(len(runs)), f'{int(np.sum(np.abs(e) <= tolerance))}/{len(runs)}',
                     f'{drop.min():.2g} / {np.median(drop):.2g} / {drop.max():.2g}'])
    given = np.array([r['vs_chi2'] for r in done if np.isfinite(r.get('vs_chi2', math.nan))])
    if given.size:
        rows.append(['(the fits given: misfit per sample over its noise)', str(given.size), '',
                     f'{given.min():.2f} / {np.median(given):.2f} / {given.max():.2f}'])
    return markdown_table(['vs from the transients', 'runs',
                           f'the file\'s vs within {100 * tolerance:.0f} %',
                           '(Fs - Fc) / (vs sqrt(k m)): least / median / most'], rows)


def population_table(results: list, checked: list = CHECKED) -> str:
    """
    Return the population's outcome counts and, per parameter, the completed runs' errors.

    The errors and counts are over the runs that resolve the parameter; those the result says it
    does not resolve (a standard error over RESOLVED of the value) and those it only bounds are
    counted on their own.
    """
    done = [r for r in results if isinstance(r, dict)]
    limit = [r for r in results if isinstance(r, str) and any(s in r for s in STATED_LIMITS)]
    failed = [r for r in results if isinstance(r, str) and r not in limit]
    rows = []
    for key, _, tol in checked:
        flag, side, sign = BOUNDS.get(key, (None, '', 0.0))
        e = np.array([r[key] for r in done])
        bound = np.array([bool(flag and r.get(flag, False)) for r in done], bool)
        loose = np.array([r['u.' + key] for r in done], bool) & ~bound
        fit = e[~bound & ~loose]
        z = np.array([r['z.' + key] for r in done])[~bound & ~loose]
        z = z[np.isfinite(z)]
        rows.append([
            key, f'{100 * tol:.0f} %',
            f'{100 * fit[np.argmax(np.abs(fit))]:+.1f} %' if fit.size else '-',
            f'{100 * fit.mean():+.1f} %' if fit.size else '-',
            f'{int(np.sum(np.abs(fit) <= tol))}/{fit.size}',
            f'{int(np.sum(np.abs(z) <= 2.0))}/{z.size}' if z.size else '-',
            f'{loose.sum()} ({int(np.sum(np.abs(e[loose]) <= tol))} within tolerance)'
            if loose.any() else '-',
            # a bound is honest when the truth is on its side of it
            f'{bound.sum()} (truth {side} the bound in {int(np.sum(sign * e[bound] > 0))})'
            if flag else '-'])
    head = (f'{len(results)} runs: {len(done)} completed, {len(limit)} stopped at a stated limit, '
            f'{len(failed)} failed\n\n')
    return head + markdown_table(['parameter', 'tolerance', 'worst error', 'mean error',
                                  'within tolerance', 'within 2 stated std errors',
                                  f'not resolved (std error > {100 * RESOLVED:.0f} %)',
                                  'only bounded'], rows)


def table(errors: dict[str, list[dict]]) -> str:
    """Worst and mean relative error per parameter and rig, and the runs within tolerance."""
    rows = []
    for key, _, tol in CHECKED:
        cells, within, total = [], 0, 0
        for runs in errors.values():
            e = np.array([r[key] for r in runs])
            worst = e[np.argmax(np.abs(e))]
            cells.append(f'{100 * worst:+.1f} % / {100 * e.mean():+.1f} %')
            within += int(np.sum(np.abs(e) <= tol))
            total += e.size
        rows.append([key, f'{100 * tol:.0f} %', *cells, f'{within}/{total}'])
    return markdown_table(['parameter', 'tolerance', *(f'{n}: worst / mean error' for n in errors),
                           'runs within tolerance'], rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        '--seeds', type=int, help='noise seeds per parameter set (default 10; 3 for --population)'
    )
    ap.add_argument('--population', type=int, metavar='N',
                    help='N rigs drawn across POPULATION instead of the 3 sets (3 seeds each)')
    ap.add_argument('--draw', type=int, default=0, metavar='SEED',
                    help='seed of the population draw (default 0: the rigs of the docs)')
    ap.add_argument('--rig', choices=('carriage', 'belt'), default='carriage',
                    help="belt: the paper's rig identified through the motor (BELT_POPULATION)")
    ap.add_argument('--workers', type=int, help='local Dask workers (default: one per core)')
    ap.add_argument('--scheduler', help='address of a running Dask scheduler')
    ap.add_argument('--serial', action='store_true', help='no Dask: one run after another')
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    if args.rig == 'belt':
        return belt_main(args, t0)
    seeds = args.seeds or (3 if args.population else 10)
    sets = ({f'rig {i} (m {c["carriage.mass"]:.1f} kg, k {c["belt.stiffness"] / 1e3:.0f} kN/m, '
             f'Fc {c["friction.coulomb"]:.1f} N, Fs {c["friction.static"]:.1f} N)': c
             for i, c in enumerate(draw_population(args.population, args.draw))}
            if args.population else TRUTHS)
    effort = POPULATION_EFFORT if args.population else ExperimentParams().max_effort
    jobs = [(changes, seed, name, effort) for name, changes in sets.items()
            for seed in range(seeds)]
    try:
        results = run_jobs(one_run, jobs, args.scheduler, args.workers, 'runs', args.serial)
    except ClusterError as e:
        print(f'identification_study: {e}', file=sys.stderr)
        return 2
    if args.population:
        print(f'Identification across {args.population} rigs (draw {args.draw}) drawn in '
              + ', '.join(f'{k} {lo:g}..{hi:g}' for k, (lo, hi, _) in POPULATION.items())
              + f', {seeds} seeds each\n')
        print(population_table(results))
        print('\n' + vs_outcome_table(results))
        print(''.join(f'\n  outside its tolerance: {line}' for line in outside(results)))
        for r in results:
            if isinstance(r, str):
                print(f'  {r}')
        print(f'\n({time.perf_counter() - t0:.0f} s)')
        return 0
    errors = {name: [r for job, r in zip(jobs, results) if job[2] == name and isinstance(r, dict)]
              for name in TRUTHS}
    failed = [r for r in results if isinstance(r, str)]
    print(f'Identification accuracy: {len(TRUTHS)} true sets x {seeds} seeds, '
          f'relative error of the estimate (worst over the seeds, and the mean)\n')
    print(table(errors))
    print(
        f'\n{len(results) - len(failed)} of {len(results)} runs identified'
        + ''.join(f'\n  failed: {f}' for f in failed)
    )
    print(f'\n({time.perf_counter() - t0:.0f} s)')
    return 0


def belt_population(n: int, seeds: int, draw: int = 0, **cluster) -> tuple[list, list]:
    """Return the jobs and results of ``n`` belt rigs x ``seeds`` (:func:`belt_run`)."""
    jobs = [(changes, seed, f'rig {i}') for i, changes in
            enumerate(draw_belt_population(n, draw)) for seed in range(seeds)]
    return jobs, run_jobs(belt_run, jobs, label='runs', **cluster)


def belt_main(args, t0: float) -> int:
    """``--rig belt``: the population through the motor (``--population``, default 20)."""
    n, seeds = args.population or 20, args.seeds or 3
    try:
        jobs, results = belt_population(n, seeds, args.draw, scheduler=args.scheduler,
                                        workers=args.workers, serial=args.serial)
    except ClusterError as e:
        print(f'identification_study: {e}', file=sys.stderr)
        return 2
    print(f"Identification through the motor across {n} rigs of the paper's kind (draw "
          f'{args.draw}) drawn in '
          + ', '.join(f'{k} {lo:g}..{hi:g}' for k, (lo, hi, _) in BELT_POPULATION.items())
          + f', {seeds} seeds each\n')
    print(population_table(results, BELT_CHECKED))
    times = [r['rig_time'] for r in results if isinstance(r, dict)]
    if times:
        print(f'\nrig time of a run: median {np.median(times):.0f} s, longest {max(times):.0f} s')
    for r in results:
        if isinstance(r, str):
            print(f'  {r}')
    print(f'\n({time.perf_counter() - t0:.0f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
