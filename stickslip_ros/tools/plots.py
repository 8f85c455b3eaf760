"""
Plot helpers shared by the demo's report and ``stickslip-identify``.

Agg backend, labels, the friction map.

Matplotlib on the non-interactive Agg backend; no display needed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..identification.result import Identification
from ..model.friction import steady_state


def pyplot():
    """matplotlib.pyplot on the non-interactive Agg backend."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def label(ax, xlabel: str, ylabel: str, title: str, legend: int = 8) -> None:
    """Axis labels, title, legend and a light grid."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=legend)
    ax.grid(True, which='both', alpha=0.3)


def save(fig, path, dpi: int = 110) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)


def friction_map(result: Identification, path: str | Path, truth=None) -> None:
    """
    PNG of the friction-velocity points and the fitted map.

    Given ``truth`` (FrictionParams), the truth too.
    """
    fig, ax = pyplot().subplots(figsize=(7, 4.5))
    v = np.abs(result.speeds)
    ax.semilogx(
        v[result.speeds > 0], result.forces[result.speeds > 0], 'o', label='measured, + direction'
    )
    ax.semilogx(v[result.speeds < 0], -result.forces[result.speeds < 0], 's', mfc='none',
                label='measured, - direction')
    grid = np.geomspace(min(v.min(), result.friction.stribeck_velocity) / 10, v.max() * 1.5, 300)
    f = result.friction
    fitted = f.force(grid) - f.offset
    # the fit as a line only where there are points
    measured = (grid >= v.min()) & (grid <= v.max())
    ax.semilogx(
        grid[measured],
        fitted[measured],
        '-',
        color='C2',
        label=f'fit: Fc {f.coulomb:.3g} N, Fs {f.static:.3g} N, vs '
        f'{f.stribeck_velocity * 1e3:.2g} mm/s'
        + (' (bound)' if result.stribeck_bound else '')
        + f', sigma2 {f.viscous:.3g} N s/m',
    )
    ax.semilogx(grid[grid <= v.min()], fitted[grid <= v.min()], ':', color='C2',
                label='fit beyond the measured speeds (no data)')
    ax.semilogx(grid[grid >= v.max()], fitted[grid >= v.max()], ':', color='C2')
    if truth is not None:
        ax.semilogx(grid, steady_state(truth, grid), 'k--', lw=1, label='truth (simulated rig)')
    ax.axhline(result.breakaway[0], color='gray', lw=0.8, ls=':', label='break-away, + and -')
    ax.axhline(result.breakaway[1], color='gray', lw=0.8, ls=':')
    label(ax, 'sliding speed |v| [m/s]', 'friction force |F| [N]', 'Friction-velocity map')
    save(fig, path, dpi=120)
