"""The closed-loop studies on smaller sets: the spec-level outcomes the full study prints."""
import numpy as np
import pytest

from stickslip_ros.tools import control_study as study


def test_smc_meets_one_count_on_a_spread_population():
    ok, worst = study.monte_carlo({'mode': 'smc'}, 'carriage', machines=20, steps=study.moves(3))
    assert ok.mean() >= 0.95, worst


def test_optimum_active_damping_ends_stick_slip_near_the_least_gain():
    d = study.active_damping(tolerance=0.03)
    # stick-slip as the theory says
    assert d.jump_uncontrolled == pytest.approx(d.jump_exact, rel=0.05)
    assert d.sticks_after_2s == 0  # gone with the optimum gain
    # and it is near the least one
    assert d.gain_bisection <= d.gain_optimum <= 1.1 * d.gain_bisection


def test_smc_tracks_slowly_without_the_stick_phases_of_pid():
    speed = 18.0 / 60e3                                                   # 18 mm/min
    _, pid_sticks = study.slow_tracking(study.PID_BASELINE, speed)
    _, smc_sticks = study.slow_tracking({'mode': 'smc'}, speed)
    assert pid_sticks >= 10 and smc_sticks < pid_sticks / 5


def test_population_jobs_on_a_local_dask_cluster_equal_the_serial_run(capsys, monkeypatch):
    """Two populations on a local cluster of two workers, against one after another."""
    pytest.importorskip('distributed', reason='dask.distributed is not installed')
    from stickslip_ros.tools import cluster
    jobs = [({'mode': 'smc'}, 'carriage', 6, study.moves(2)),
            ({'mode': 'two_mass'}, 'belt drive', 4, study.moves(2))]
    serial = cluster.run_jobs(study.population_moves, jobs, serial=True)
    spread = cluster.run_jobs(study.population_moves, jobs, workers=2, label='populations')
    for a, b in zip(serial, spread):
        assert a.worst.size in (6, 4)
        for field in ('worst', 'true_worst', 'force_spread'):
            assert np.array_equal(getattr(a, field), getattr(b, field)), field
    assert 'populations: 2/2' in capsys.readouterr().err
    # without Dask: serially, said once
    monkeypatch.setattr(cluster, 'available', lambda: False)
    monkeypatch.setattr(cluster, '_SAID', False)
    again = [cluster.run_jobs(study.population_moves, jobs[:1]) for _ in range(2)]
    assert np.array_equal(again[0][0].worst, serial[0].worst)
    assert capsys.readouterr().err.count('not installed') == 1


def test_a_scheduler_that_is_not_there_is_named_and_the_study_exits_2(capsys, monkeypatch):
    pytest.importorskip('distributed', reason='dask.distributed is not installed')
    from stickslip_ros.tools import cluster
    monkeypatch.setattr(cluster, 'CONNECT_TIMEOUT', 1.0)
    code = study.main(['--quick', '--only', 'sensitivity', '--scheduler', 'tcp://127.0.0.1:9'])
    assert code == 2
    assert "no Dask scheduler at 'tcp://127.0.0.1:9'" in capsys.readouterr().err


def test_the_true_set_is_the_rigs_friction_and_pid_ff_holds_a_population_rig_with_it():
    """The reference row of the identified pid_ff study: a rig's own values position it."""
    from stickslip_ros.control.controller import ControllerConfig
    from stickslip_ros.rig.config import RigConfig
    from stickslip_ros.tools.identification_study import draw_population
    changes = draw_population(20, 0)[0]   # 8.7 kg, Fc 2.3 N, sigma2 21 N s/m: not the defaults
    rig = RigConfig().with_changes({**changes, **study.RIGS['carriage']})
    ctrl = ControllerConfig().with_changes({**study.SETTINGS['carriage'], 'mode': 'pid_ff',
                                            'effort_limit': rig.limits.max_effort,
                                            **study.true_set(rig)})
    assert ctrl.friction == rig.friction and ctrl.mass == rig.carriage.mass
    result = study.own_rig_moves(rig, ctrl, study.moves(3))
    assert [abs(m.step) for m in result] == pytest.approx(np.abs(study.moves(3)))
    assert max(m.worst for m in result) <= 1.0 + 1e-6, result
