"""What the simulated rig does at drive speeds across the paper's range, against the theory.

Runs the default rig (``config/rig.yaml`` defaults) in the launch-free
harness, through its topics, at several drive speeds, and prints for each:
the regime the exact theory predicts, the stick phases seen on
``joint_states``, the measured jump and period against the exact ones, and a
text trace of the carriage speed. ``make demo`` runs this until the full
demo (identification, controllers, report) lands.
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np

from ..core import metrics, theory
from ..core.rig import RigConfig, operating_point

BARS = ' .:-=+*#%@'


def sparkline(v: np.ndarray, width: int = 60) -> str:
    chunks = np.array_split(np.asarray(v), width)
    peak = max(1e-12, float(np.max(v)))
    return ''.join(BARS[min(len(BARS) - 1, int(len(BARS) * max(0.0, c.mean()) / peak))] for c in chunks)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--seconds', type=float, default=3.0, help='simulated seconds per speed (default 3)')
    ap.add_argument('--speeds', type=float, nargs='+', default=[0.1, 0.25, 0.5, 0.8, 1.3],
                    help='drive speeds as fractions of the exact critical speed v_c')
    args = ap.parse_args(argv)
    from ..harness import Harness   # rclpy only when it runs

    cfg = RigConfig()
    vc = operating_point(cfg, 1e-3).critical_velocity
    op0 = operating_point(cfg, vc)
    print(f'default rig: m = {cfg.carriage.mass} kg, k = {cfg.belt.stiffness:g} N/m, '
          f'dF = {op0.delta_f:g} N, alpha = {op0.alpha:.4f}')
    print(f'critical speed v_c = {vc * 1e3:.3f} mm/s = {vc * 6e4:.0f} mm/min exact, '
          f'{theory.critical_velocity(op0.delta_f, op0.alpha, cfg.belt.stiffness, cfg.carriage.mass) * 6e4:.0f}'
          f' mm/min by eq. (4)-(5) as published; eq. (7) jump {theory.jump_published(op0.delta_f, cfg.belt.stiffness, op0.alpha) * 1e6:.0f} um')
    print(f'{"v/v_c":>6} {"mm/min":>8} {"theory":>10} {"cycles":>6} {"jump um":>8} {"exact":>7} '
          f'{"period ms":>9} {"exact":>7}  carriage speed')
    for frac in args.speeds:
        v = frac * vc
        op = operating_point(cfg, v)
        t0 = time.perf_counter()
        with Harness() as h:
            h.drive_velocity(v)
            h.run(args.seconds)
            rec = h.record()
        wall = time.perf_counter() - t0
        late = rec.t > min(1.0, args.seconds / 3)
        # break-away seen when the speed passes 30% of the slip speed scale dF/sqrt(km),
        # far above the speed estimate's noise at the slowest drive speeds
        slip = 0.3 * op.delta_f / math.sqrt(cfg.belt.stiffness * cfg.carriage.mass)
        slip = max(slip, v)
        st = metrics.stick_slip_stats(rec.t[late], rec.position[late], rec.velocity[late], v,
                                      slip_speed=slip, stick_speed=min(0.1 * slip, 0.5 * v)
                                      if op.jump is None else 0.1 * slip)
        regime = 'stick-slip' if op.jump is not None else 'sliding'
        exact_jump = f'{op.jump * 1e6:7.1f}' if op.jump else '      -'
        exact_period = f'{op.jump / v * 1e3:7.1f}' if op.jump else '      -'
        jump = f'{st.jump * 1e6:8.1f}' if not math.isnan(st.jump) else '       -'
        period = f'{st.period * 1e3:9.1f}' if not math.isnan(st.period) else '        -'
        print(f'{frac:6.2f} {v * 6e4:8.1f} {regime:>10} {st.cycles:6d} {jump} {exact_jump} {period} '
              f'{exact_period}  |{sparkline(rec.velocity[late][:1000])}|  ({len(rec.t) / wall:.0f} samples/s)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
