"""
The demo's report: ``report.md`` with the measured tables and the PNG plots beside it.

Matplotlib on the non-interactive Agg backend; no display needed.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..theory import equations as theory
from . import plots
from .plots import label, pyplot, save
from .tables import markdown_table

PARAMS = [
    'mass',
    'friction.coulomb',
    'friction.static',
    'friction.stribeck_velocity',
    'friction.viscous',
    'friction.sigma0',
    'friction.sigma1',
]


def _um(x) -> str:
    return '-' if x is None or not np.isfinite(x) else f'{x * 1e6:.1f}'


def stickslip_section(res) -> str:
    rows = []
    for r in res.stickslip:
        op, st = r['op'], r['stats']
        vc_pub = theory.critical_velocity(
            op.delta_f, op.alpha, res.rig.belt.stiffness, res.rig.carriage.mass
        )
        rows.append(
            [
                f'{r["fraction"]:g}',
                f'{r["v"] * 6e4:.0f}',
                'stick-slip' if op.jump else 'sliding',
                str(st.cycles),
                _um(st.jump),
                _um(op.jump),
                _um(r['published']) if op.jump else '-',
                '-' if not np.isfinite(st.period) else f'{st.period * 1e3:.0f}',
                '-' if not op.jump else f'{op.jump / r["v"] * 1e3:.0f}',
                f'{vc_pub * 6e4:.0f}',
                _um(r['live'][0]),
                '-' if not np.isfinite(r['live'][1]) else f'{r["live"][1] * 1e3:.0f}',
                ('OK', 'WARN', 'ERROR')[int(r['live'][-1])],
            ]
        )
    vc = res.stickslip[0]['op'].critical_velocity if res.stickslip else math.nan
    return (
        '## 1. Stick-slip without control\n\nDrive as a velocity source (eq. 1), no control. '
        'Exact '
        f'critical speed v_c = {vc * 6e4:.0f} mm/min; A_c from eq. (4) as published gives the v_c '
        'column. The '
        'last three columns are the rig\'s live monitor (`stick_slip`, the last four cycles) at '
        'the end of '
        f'the run, beside the offline metrics of the record after its first second.\n\n'
        + markdown_table(
            [
                'v / v_c',
                'v [mm/min]',
                'theory (exact)',
                'cycles seen',
                'jump [um]',
                'exact [um]',
                'eq. (7) [um]',
                'period [ms]',
                'exact [ms]',
                'v_c eq. (4)-(5) [mm/min]',
                'live jump [um]',
                'live period [ms]',
                'monitor',
            ],
            rows,
        )
        + '\n\n![stick-slip](stickslip.png)\n'
    )


def identification_section(res, truth: dict) -> str:
    r = res.identification
    got, err, caveats = r.parameters(), r.uncertainties(), r.caveats()
    rows = []
    for name in PARAMS:
        e = err.get(name, math.nan)
        note = f' ({caveats[name]})' if name in caveats else ''
        rows.append(
            [
                name,
                f'{truth[name]:.5g}',
                f'{got[name]:.5g}{note}',
                f'{e:.2g}' if np.isfinite(e) else '-',
                f'{100 * (got[name] / truth[name] - 1):+.1f} %',
            ]
        )
    md = r.mass_desired
    return (
        '## 2. Identification (identification_node against rig_node)\n\n'
        f'{len(r.speeds)} steady speeds in the map, break-away {r.breakaway[0]:.4g} / '
        f'{r.breakaway[1]:.4g} N '
        f'(+/-); mass from the desired acceleration '
        + (f'{md.mass:.4g} +- {md.stderr:.2g} kg' if md else '-')
        + f'. The run took {res.ident_seconds:.0f} s of wall time.\n\n'
        + markdown_table(['parameter', 'true', 'identified', 'std. error', 'error'], rows)
        + '\n\n![friction map](friction_map.png)\n'
    )


def controllers_section(res) -> str:
    rows = [
        [
            name,
            f'{c["ok"]}/{c["moves"]}',
            f'{c["final"]:.0f}',
            f'{c["settle"]:.3f}' if np.isfinite(c['settle']) else 'never',
            f'{c["hunting"]:.0f}',
            f'{c["rms"]:.2f}',
            str(c['sticks']),
        ]
        for name, c in res.controllers.items()
    ]
    mc = [[name, f'{100 * np.mean(w <= 1 + 1e-6):.0f} %', f'{np.median(w):.1f}', f'{w.max():.0f}']
          for name, w in res.monte_carlo.items()]
    return (
        '## 3. Controllers\n\nCarriage actuator, drive as a free mass on the belt. Point-to-point '
        'moves '
        'from 10 um to 20 mm both ways through the topics; errors are transducer readings minus '
        'target, '
        'in counts (5 um); "within 1 count" is every reading of the last second of a 1.5 s hold. '
        'Slow tracking at 18 mm/min.\n\n'
        + markdown_table(
            [
                'mode',
                'within 1 count',
                'max final |e|',
                'median settle [s]',
                'max hunting p-p',
                'RMS tracking [counts]',
                'stick phases',
            ],
            rows,
        )
        + '\n\nMachines with +-30 % spread in m, Fc, Fs, vs, sigma0, k (batched core simulation, '
        '4 moves '
        'each):\n\n'
        + markdown_table(
            ['mode', 'machines within 1 count', 'median worst |e| [counts]', 'max'], mc
        )
        + '\n\n![controllers](controllers.png)\n\n![Monte Carlo](monte_carlo.png)\n'
    )


# the two-mass model identified through the motor: name in the parameter file, the rig's truth
BELT_TRUTH = [
    ('mass', 'moved mass m + md [kg]', lambda r: r.carriage.mass + r.drive.mass),
    ('two_mass.drive_mass', 'drive mass md [kg]', lambda r: r.drive.mass),
    ('two_mass.drive_damping', 'drive damping bd [N s/m]', lambda r: r.drive.damping),
    ('belt.stiffness', 'belt stiffness k [N/m]', lambda r: r.belt.stiffness),
    ('belt.damping', 'belt damping c1 [N s/m]', lambda r: r.belt.damping),
    ('friction.coulomb', 'Fc [N]', lambda r: r.friction.coulomb),
    ('friction.static', 'Fs [N]', lambda r: r.friction.static),
    ('friction.viscous', 'sigma2 [N s/m]', lambda r: r.friction.viscous),
    ('friction.stribeck_velocity', 'vs [m/s]', lambda r: r.friction.stribeck_velocity),
]


def belt_identification_table(res) -> str:
    """Return the two-mass model of the belt rig (part 4a), identified against true."""
    r = res.belt_identification
    got, err, bounds, loose = r.parameters(), r.uncertainties(), r.bounds(), r.unresolved()
    rows = []
    for name, text, true in BELT_TRUTH:
        t, e = true(res.rig), err.get(name, math.nan)
        note = (' (upper bound)' if name in bounds else ' (not resolved)' if name in loose
                else '')
        rows.append([text, f'{t:.5g}', f'{got[name]:.5g}{note}',
                     f'{e:.2g}' if np.isfinite(e) else '-', f'{100 * (got[name] / t - 1):+.1f} %'])
    model = {n for n, _, _ in BELT_TRUTH}
    derived = ', '.join(f'`{k}` {v:.4g}' for k, v in got.items()
                        if k.startswith('two_mass.') and k not in model)
    return (
        f'Identified through the motor alone (`identification_node`, the drive encoder, the '
        f'carriage transducer and the accelerometer; nothing from a data sheet) in '
        f'{res.belt_ident_rig_time:.0f} s of rig time, {res.belt_ident_seconds:.0f} s of wall '
        f'time; the file is `identified_belt.yaml` beside this report. Carriage mass '
        f'{r.carriage_mass:.4g} kg (true {res.rig.carriage.mass:.4g}).\n\n'
        + markdown_table(['parameter', 'true', 'identified', 'std. error', 'error'], rows)
        + f'\n\nGains derived from it by the commissioning rules: {derived}.\n\n'
    )


def belt_section(res) -> str:
    rows = [
        [
            name,
            f'{b["ok"]}/{b["moves"]}',
            f'{b["worst"]:.0f}',
            f'{b["settle"]:.3f}' if np.isfinite(b['settle']) else 'never',
        ]
        for name, b in res.belt.items()
    ]
    w = res.belt_machines
    return (
        '## 4. The paper\'s own rig: positioning through the belt\n\nThe DC motor drives the '
        'carriage '
        'through the belt and is the only actuator (`config/rig_belt.yaml`, '
        '`config/controller_belt.yaml`), '
        'as in the paper\'s Fig. 5; the paper\'s Fig. 7 is positioning on it without and with the '
        'controller. pid_ff through the belt meets the eq. (8) slip at every break-away; two_mass '
        'sets the '
        'belt tension from the motor and finishes each move with its break-away endgame. '
        'two_mass runs on the hand-written model of config/controller_belt.yaml and, '
        '"commissioned", on that file with the identified one over it, nothing else.\n\n'
        + (belt_identification_table(res) if res.belt_identification is not None else '')
        + markdown_table(
            ['mode', 'within 1 count', 'max |e| last 1 s [counts]', 'median settle [s]'], rows
        )
        + (
            f'\n\ntwo_mass (hand-written model) on {w.size} machines with +-30 % spread (4 moves '
            f'each): {100 * np.mean(w <= 1 + 1e-6):.0f} % within 1 count, worst {w.max():.0f} '
            'counts.'
            if w is not None
            else ''
        )
        + '\n\n![belt drive](belt_drive.png)\n'
    )


def plot_belt(res, path: Path) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for name, (t, x) in res.belt_traces.items():
        ax.plot(t, x * 1e6, lw=0.8, label=name)
    ax.axhspan(500 - 5, 500 + 5, color='0.85', label='target +- 1 count')
    ax.set_xlabel('time [s]')
    ax.set_ylabel('carriage reading [um]')
    ax.set_title(
        'A 0.5 mm move through the belt, the motor the only actuator (the paper\'s Fig. 7 on its '
        'rig)',
        fontsize=9,
    )
    ax.legend(fontsize=8)
    save(fig, path)


def damping_section(res) -> str:
    d = res.damping
    without, with_ = res.sticks('no control'), res.sticks('active damping')
    return (
        '## 5. Optimum active damping at 0.5 v_c\n\n'
        + markdown_table(
            ['quantity', 'value'],
            [
                ['drive speed', f'{d.velocity * 6e4:.0f} mm/min'],
                [
                    'jump without control: measured / exact',
                    f'{_um(d.jump_uncontrolled)} / {_um(d.jump_exact)} um',
                ],
                ['least gain, exact theory (margin 0)', f'{d.gain_theory:.1f} N s/m'],
                ['least gain, bisection in simulation', f'{d.gain_bisection:.1f} N s/m'],
                [
                    'controller gain (margin 20 %)',
                    f'{res.damping_gain:.1f} N s/m '
                    f'({100 * (res.damping_gain / d.gain_bisection - 1):+.1f} % over the least)',
                ],
                [
                    'stick phases after 1 s through the topics: without / with',
                    f'{"-" if without is None else without} / {with_}',
                ],
            ],
        )
        + '\n\n![A_c chart](stability_chart.png)\n'
    )


def bag_section(res) -> str:
    on, off = res.identification, res.offline
    err = on.uncertainties()
    rows = []
    for name in PARAMS:
        a, b = on.parameters()[name], off.parameters()[name]
        e = err.get(name, math.nan)
        rows.append(
            [
                name,
                f'{a:.6g}',
                f'{b:.6g}',
                f'{abs(b - a):.2g}',
                f'{e:.2g}' if np.isfinite(e) else '-',
            ]
        )
    return (
        '## 6. The bag of the identification, offline\n\n'
        f'`stickslip-identify {res.bag}` uses the same estimators on the recorded topics.\n\n'
        + markdown_table(
            ['parameter', 'online', 'from the bag', '|difference|', 'std. error'], rows
        )
        + '\n'
    )


def plot_stickslip(res, path: Path) -> None:
    plt = pyplot()
    # one speed scale to compare
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True, sharey=True)
    for ax, name in zip(axes, ('no control', 'active damping')):
        if name not in res.traces:
            ax.set_visible(False)
            continue
        t, v, vd = res.traces[name]
        w = (t > 1.0) & (t < 2.5)
        ax.plot(t[w], v[w] * 1e3, lw=0.8, label='carriage speed (joint_states)')
        ax.axhline(vd * 1e3, color='k', ls='--', lw=0.8, label='drive speed')
        ax.set_ylabel('speed [mm/s]')
        ax.set_title(f'0.5 v_c, {name}', fontsize=10)
        ax.legend(fontsize=8, loc='upper right')
    axes[-1].set_xlabel('time [s]')
    fig.suptitle(
        'Stick-slip (cf. the paper\'s Fig. 4) without and with optimum active damping', fontsize=10
    )
    save(fig, path)


def plot_chart(res, path: Path) -> None:
    plt = pyplot()
    al = np.linspace(0.005, 0.9, 200)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.semilogy(
        al, [theory.critical_a(a, exact=True) for a in al], 'k-', label='A_c(alpha), exact'
    )
    ax.semilogy(
        al,
        [theory.critical_a_published(a) for a in al],
        'k:',
        label='A_c(alpha), eq. (4) as published',
    )
    for a, A, stick, name in res.chart_points:
        ax.semilogy(
            [a],
            [A],
            'rx' if stick else 'go',
            ms=8,
            label=f'{name}: ' + ('stick-slip' if stick else 'sliding'),
        )
    label(ax, 'alpha = (c1 - c2) / (2 sqrt(k m))', 'A = dF / (v sqrt(k m))',
          'Stability chart: stick-slip above the curve', legend=7)
    save(fig, path)


def plot_controllers(res, path: Path) -> None:
    plt = pyplot()
    names = list(res.controllers)
    fig, axes = plt.subplots(1, 3, figsize=(10, 3.5))
    moves = max(res.controllers[n]['moves'] for n in names)
    for ax, key, title, unit in zip(
        axes,
        ('ok', 'hunting', 'rms'),
        (
            f'moves within 1 count (of {moves})',
            'max hunting at hold',
            'RMS tracking error at 18 mm/min',
        ),
        (f'moves (of {moves})', 'peak-to-peak [counts of 5 um]', 'RMS [counts of 5 um]'),
    ):
        ax.bar(range(len(names)), [res.controllers[n][key] for n in names])
        ax.set_xticks(
            range(len(names)),
            [n.replace(' (identified)', '\n(identified)') for n in names],
            fontsize=7,
        )
        ax.set_ylabel(unit, fontsize=8)
        ax.set_title(title, fontsize=9)
    axes[0].set_ylim(0, moves)
    fig.suptitle(
        'Point-to-point moves and slow tracking through the topics, per controller', fontsize=10
    )
    save(fig, path)


def plot_monte_carlo(res, path: Path) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    top = max(int(np.ceil(max(w.max() for w in res.monte_carlo.values()))), 1)
    bins = np.arange(-0.5, top + 1.5)
    for name, w in res.monte_carlo.items():
        ax.hist(np.round(w), bins=bins, alpha=0.6, label=name)
    label(ax, 'worst |error| in the last second of a move [counts]', 'machines',
          'Final errors across machines (+-30 % spread)')
    save(fig, path)


def write_report(res, folder: Path, truth: dict) -> Path:
    """Write the plots and ``report.md`` for the parts that ran; return the Markdown's path."""
    parts = [
        '# stickslip_ros demo report\n',
        f'Default simulated rig (`config/rig.yaml`), sensor seed {res.seed}; every number below '
        'was measured '
        f'in this run. Wall time per step: '
        + ', '.join(f'{k} {v:.0f} s' for k, v in res.timings.items())
        + f'; {res.wall:.0f} s in all on {res.processes} process'
        + ('es' if res.processes > 1 else '') + '.\n',
    ]
    if res.stickslip:
        plot_stickslip(res, folder / 'stickslip.png')
        parts.append(stickslip_section(res))
    if res.identification is not None:
        plots.friction_map(res.identification, folder / 'friction_map.png', res.rig.friction)
        parts.append(identification_section(res, truth))
    if res.controllers:
        plot_controllers(res, folder / 'controllers.png')
        plot_monte_carlo(res, folder / 'monte_carlo.png')
        parts.append(controllers_section(res))
    if res.belt:
        plot_belt(res, folder / 'belt_drive.png')
        parts.append(belt_section(res))
    if res.damping is not None:
        if 'no control' in res.traces or 'active damping' in res.traces:
            plot_stickslip(res, folder / 'stickslip.png')
        plot_chart(res, folder / 'stability_chart.png')
        parts.append(damping_section(res))
    if res.offline is not None:
        parts.append(bag_section(res))
    path = folder / 'report.md'
    path.write_text('\n'.join(parts))
    return path
