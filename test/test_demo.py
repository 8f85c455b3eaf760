"""
stickslip-demo writes a report whose numbers are the ones it measured.

Two of its parts, for time, shared between two processes and then run in one.
"""

import os
import re
import time

import pytest

from stickslip_ros.rig.config import RigConfig
from stickslip_ros.rig.operating_point import operating_point
from stickslip_ros.tools import demo


def test_demo_report_of_stick_slip_and_active_damping(tmp_path):
    env = dict(os.environ)
    assert demo.main(['--parts', 'stickslip', 'damping', '--jobs', '2', '-o', str(tmp_path)]) == 0
    assert dict(os.environ) == env   # the harnesses' isolation is undone for what runs next
    report = (tmp_path / 'report.md').read_text()
    assert 'on 2 processes' in report
    # in one process, the same report: the two harnesses, at once, did not hear each other
    assert demo.main(['--parts', 'stickslip', 'damping', '--jobs', '1',
                      '-o', str(tmp_path / 'serial')]) == 0
    serial = (tmp_path / 'serial' / 'report.md').read_text()
    assert serial.splitlines()[3:] == report.splitlines()[3:]   # all but the wall times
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


def test_the_identification_and_what_needs_it_run_on_one_process_the_rest_beside_it():
    lanes = demo.share(demo.chains(demo.PARTS), 2)
    chains = [c for lane in lanes for c in lane]
    # what needs the identification after it in one chain, and the belt rig's commissioned
    # two_mass after its own identification; the two longest chains on the two processes
    assert sorted(chains) == sorted([['identification', 'controllers (identified)', 'bag'],
                                     ['belt identification', 'belt'], ['controllers'],
                                     ['damping'], ['stickslip']])
    assert sorted(lane[0][0] for lane in lanes) == ['belt identification', 'identification']
    assert demo.share(demo.chains(['controllers', 'belt']), 1) == [
        [['belt identification', 'belt'], ['controllers'], ['controllers (identified)']]]


def test_a_process_of_the_demo_that_dies_is_a_failed_part_not_a_hang(tmp_path):
    proc, results = demo._start([['belt']], (0, tmp_path, 40, time.monotonic()))
    proc.kill()
    with pytest.raises(demo.PartFailed, match=r'exit code -9\) before it sent its results'):
        demo._collect(proc, results)
