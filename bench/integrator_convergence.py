"""
Fixed-step plant against scipy's Radau on the default rig's LuGre stick-slip at 0.5 v_c.

Prints the period and peak-speed errors per sub-step and the cost per sample.
Run: python bench/integrator_convergence.py
"""

import time

import numpy as np
from scipy.integrate import solve_ivp

from stickslip_ros.model.plant import Mechanics, Plant
from stickslip_ros.rig.config import RigConfig
from stickslip_ros.rig.operating_point import operating_point

T = 1.2
mech = Mechanics()
v = 0.5 * operating_point(RigConfig(), 1e-3).critical_velocity


def period_and_peak(t, vv):
    i = np.flatnonzero((vv[:-1] < 0.5 * v) & (vv[1:] >= 0.5 * v))
    tc = t[i] + (0.5 * v - vv[i]) / (vv[i + 1] - vv[i]) * (t[i + 1] - t[i])
    return np.diff(tc)[1:].mean(), vv[t > 0.3].max()


def main() -> None:
    t0 = time.perf_counter()
    ref = solve_ivp(
        Plant(mech).rhs,
        (0, T),
        [0, 0, 0, 0, 0],
        method='Radau',
        rtol=1e-10,
        atol=[1e-13, 1e-12, 1e-16, 1e-13, 1e-13],
        args=(0.0, v),
        dense_output=True,
        max_step=2e-4,
    )
    t_radau = time.perf_counter() - t0
    tt = np.arange(0, T, 1e-6)
    p_ref, pk_ref = period_and_peak(tt, ref.sol(tt)[1])
    print(f'Radau rtol 1e-10: period {p_ref * 1e3:.4f} ms, peak {pk_ref * 1e3:.4f} mm/s, '
          f'{t_radau / T * 1e3:.1f} ms per simulated s ... wall {t_radau:.2f} s')
    print(
        f'{"substep us":>10} {"period err":>10} {"peak err":>9} {"us/sample":>9} '
        f'{"x Radau speed":>13}'
    )
    for sub in (2e-4, 1e-4, 5e-5, 4e-5, 2e-5):
        p = Plant(mech, 1e-3, sub)
        n = int(T / 1e-3)
        vv = np.zeros(n + 1)
        t0 = time.perf_counter()
        for i in range(n):
            p.step(0.0, v)
            vv[i + 1] = p.state.v
        el = time.perf_counter() - t0
        per, pk = period_and_peak(np.arange(n + 1) * 1e-3, vv)
        print(f'{sub * 1e6:10.0f} {100 * (per / p_ref - 1):9.3f}% {100 * (pk / pk_ref - 1):8.3f}% '
              f'{el / n * 1e6:9.1f} {t_radau / el:13.1f}')


if __name__ == '__main__':
    main()
