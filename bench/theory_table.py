"""
How far the paper's eqs. (4), (5) and (7) as published are from the exact results.

For alpha in {0.02, 0.05, 0.1, 0.2, 0.3} on the default rig's m, k, dF: A_c by
eq. (4) and exact, the onset speed of stick-slip found by simulating eq. (1)
(event-driven, scipy) against the exact v_c, and the jump of eq. (7) against
the exact jump at 0.5 v_c and at 0.01 v_c. Run: python bench/theory_table.py
"""

import math

from stickslip_ros.rig.config import RigConfig
from stickslip_ros.theory import equations as theory
from stickslip_ros.theory import reference


def main() -> None:
    cfg = RigConfig()
    m, k = cfg.carriage.mass, cfg.belt.stiffness
    fs, fc = cfg.friction.static, cfg.friction.coulomb
    df = fs - fc
    print(f'm = {m} kg, k = {k:g} N/m, dF = {df} N')
    print(
        f'{"alpha":>6} {"Ac eq4":>8} {"Ac exact":>8} {"eq4 err":>8} {"vc sim mm/s":>11} '
        f'{"vc exact":>9} '
        f'{"sim err":>8} {"vc eq5 err":>10} {"s eq7 um":>8} {"s 0.5vc":>8} {"eq7 err":>8} '
        f'{"s 0.01vc":>8} {"eq7 err":>8}'
    )
    for al in (0.02, 0.05, 0.1, 0.2, 0.3):
        c1 = al * 2 * math.sqrt(k * m)
        a_pub, a_ex = theory.critical_a(al), theory.critical_a(al, exact=True)
        vc = theory.critical_velocity(df, al, k, m, exact=True)
        v_sim = reference.onset_velocity(reference.Eq1(m, k, c1, fs, fc))
        s7 = theory.jump_published(df, k, al)
        s_half, s_slow = theory.jump(df, k, m, al, 0.5 * vc), theory.jump(df, k, m, al, 0.01 * vc)
        print(
            f'{al:6.2f} {a_pub:8.4f} {a_ex:8.4f} {100 * (a_pub / a_ex - 1):7.2f}% '
            f'{v_sim * 1e3:11.5f} '
            f'{vc * 1e3:9.5f} {100 * (v_sim / vc - 1):7.1e}% {100 * (a_ex / a_pub - 1):9.2f}% '
            f'{s7 * 1e6:8.1f} '
            f'{s_half * 1e6:8.1f} {100 * (s7 / s_half - 1):7.1f}% {s_slow * 1e6:8.1f} '
            f'{100 * (s7 / s_slow - 1):7.2f}%'
        )


if __name__ == '__main__':
    main()
