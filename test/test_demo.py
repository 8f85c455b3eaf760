"""
stickslip-demo writes a report whose numbers are the ones it measured.

Two of its parts, for time.
"""

import re

import pytest

from stickslip_ros.rig.config import RigConfig
from stickslip_ros.rig.operating_point import operating_point
from stickslip_ros.tools import demo


def test_demo_report_of_stick_slip_and_active_damping(tmp_path):
    assert demo.main(['--parts', 'stickslip', 'damping', '-o', str(tmp_path)]) == 0
    report = (tmp_path / 'report.md').read_text()
    for png in ('stickslip.png', 'stability_chart.png'):
        assert (tmp_path / png).stat().st_size > 10000 and png in report
    # the 0.5 v_c row: cycles seen, the measured jump close to the exact one the theory gives
    row = re.search(
        r'^\| 0\.5 \| (\d+) \| stick-slip \| (\d+) \| ([\d.]+) \| ([\d.]+) \|', report, re.M
    )
    assert row, report
    cycles, jump, exact = int(row.group(2)), float(row.group(3)), float(row.group(4))
    cfg = RigConfig()
    assert exact == pytest.approx(
        operating_point(cfg, 0.5 * operating_point(cfg, 1e-3).critical_velocity).jump * 1e6,
        abs=0.06,
    )
    assert cycles >= 5 and jump == pytest.approx(exact, rel=0.05)
    # with the optimum active damping the stick phases are gone
    damp = re.search(r'without / with \| (\d+) / (\d+) \|', report)
    assert int(damp.group(1)) > 5 and int(damp.group(2)) == 0
