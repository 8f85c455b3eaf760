"""
Accuracy of the identification on the simulated rig: 3 true parameter sets x 10 noise seeds.

Each run is the full experiment suite of :mod:`stickslip_ros.identification.experiments`
on the default rig (1 um position noise, 5 um quantisation, accelerometer
noise), with the truth changed to the set's values and the sensor seed
changed per run; the estimates come from :func:`~stickslip_ros.core.identification.identify`
on the samples alone. ``main()`` prints, per parameter and set, the worst
relative error over the seeds against the tolerance of each parameter (TOLERANCE).
``python -m stickslip_ros.tools.identification_study [--seeds N]``.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from ..identification.data import Knowns
from ..identification.detection import identify
from ..identification.experiments import simulate_suite
from ..params import iter_specs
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
    ('friction.sigma1', 'friction.sigma1', None),
]


def truth(name: str, seed: int) -> RigConfig:
    return RigConfig().with_changes({**TRUTHS[name], 'sim.seed': seed})


def one_run(name: str, seed: int) -> dict | str:
    """Relative errors of one (set, seed) run by parameter name, or why it failed."""
    rig = truth(name, seed)
    data, end = simulate_suite(rig)
    if end != 'done':
        return f'{name} seed {seed}: the suite aborted: {end}'
    try:
        got = identify(data, Knowns(rig.belt.stiffness, rig.belt.damping,
                                    rig.sensor.position_resolution)).parameters()
    except ValueError as e:
        return f'{name} seed {seed}: {e}'
    flat = {k: v for k, v, _ in iter_specs(rig)}
    return {key: got[key] / flat[src] - 1.0 for key, src, _ in CHECKED}


def table(errors: dict[str, list[dict]]) -> str:
    """Worst and mean relative error per parameter and rig, and the runs within tolerance."""
    rows = []
    for key, _, tol in CHECKED:
        cells, within, total = [], 0, 0
        for runs in errors.values():
            e = np.array([r[key] for r in runs])
            worst = e[np.argmax(np.abs(e))]
            cells.append(f'{100 * worst:+.1f} % / {100 * e.mean():+.1f} %')
            within += int(np.sum(np.abs(e) <= tol)) if tol is not None else 0
            total += e.size
        rows.append([key, '-' if tol is None else f'{100 * tol:.0f} %', *cells,
                     '-' if tol is None else f'{within}/{total}'])
    return markdown_table(['parameter', 'tolerance', *(f'{n}: worst / mean error' for n in errors),
                           'runs within tolerance'], rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        '--seeds', type=int, default=10, help='noise seeds per parameter set (default 10)'
    )
    ap.add_argument('--workers', type=int, help='local Dask workers (default: one per core)')
    ap.add_argument('--scheduler', help='address of a running Dask scheduler')
    ap.add_argument('--serial', action='store_true', help='no Dask: one run after another')
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    jobs = [(name, seed) for name in TRUTHS for seed in range(args.seeds)]
    try:
        results = run_jobs(one_run, jobs, args.scheduler, args.workers, 'runs', args.serial)
    except ClusterError as e:
        print(f'identification_study: {e}', file=sys.stderr)
        return 2
    errors = {name: [r for (n, _), r in zip(jobs, results) if n == name and isinstance(r, dict)]
              for name in TRUTHS}
    failed = [r for r in results if isinstance(r, str)]
    print(f'Identification accuracy: {len(TRUTHS)} true sets x {args.seeds} seeds, '
          f'relative error of the estimate (worst over the seeds, and the mean)\n')
    print(table(errors))
    print(
        f'\n{len(results) - len(failed)} of {len(results)} runs identified'
        + ''.join(f'\n  failed: {f}' for f in failed)
    )
    print(f'\n({time.perf_counter() - t0:.0f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
