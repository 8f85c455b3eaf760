"""
The identification estimators on data whose answer is known.

The transient fit of vs (seconds of CPU per run) is left out here, ``knowns()``: these tests
are about the other estimates; test_stribeck_fit.py tests it.
"""
import math

import numpy as np
import pytest

from stickslip_ros.identification.data import Knowns
from stickslip_ros.identification.detection import identify
from stickslip_ros.identification.estimators import (
    breakaway_force,
    estimate_mass,
    fit_friction_map,
    steady_segments,
)
from stickslip_ros.identification.experiments import ExperimentParams, simulate_suite
from stickslip_ros.identification.result import parameter_file
from stickslip_ros.identification.stribeck_fit import StribeckFit
from stickslip_ros.model import friction as fr
from stickslip_ros.model.plant import Plant
from stickslip_ros.model.sensors import Sensors
from stickslip_ros.rig.config import RigConfig


def knowns(*args, **kwargs) -> Knowns:
    """Return ``Knowns(*args, **kwargs)`` with the transient fit of vs left out."""
    return Knowns(*args, fit_transients=False, **kwargs)


def suite_result(rig: RigConfig):
    """Return the suite on ``rig`` (simulated, no ROS), identified with its belt as known."""
    data, end = simulate_suite(rig)
    assert end == 'done'
    return identify(data, knowns(rig.belt.stiffness, rig.belt.damping))


def test_friction_map_recovers_its_parameters_with_honest_errors():
    truth = fr.FrictionParams(model='stribeck')
    rng = np.random.default_rng(1)
    v = np.concatenate([s * np.geomspace(2e-5, 0.05, 25) for s in (1, -1)])
    f = fr.steady_state(truth, v) + rng.normal(0, 0.05, v.size)
    fit = fit_friction_map(v, f)
    for name, true in (
        ('coulomb', 8.0),
        ('static', 10.0),
        ('stribeck_velocity', 2e-4),
        ('viscous', 3.0),
    ):
        got, err = getattr(fit, name), fit.stderr[name]
        assert abs(got - true) < 4 * err + 1e-9, (name, got, err)      # within 4 standard errors
    assert fit.coulomb == pytest.approx(8.0, rel=0.03) and fit.static == pytest.approx(
        10.0, rel=0.03
    )
    assert fit.rms == pytest.approx(0.05, rel=0.3)


def test_friction_map_refuses_too_little_excitation():
    with pytest.raises(ValueError, match='too little excitation'):
        fit_friction_map([0.01, 0.01, 0.01, 0.01, 0.01], [8.0] * 5)


def test_steady_segments_split_a_staircase_of_speeds():
    t = np.arange(0, 3, 1e-3)
    v = np.where(t < 1, 0.002, np.where(t < 2, 0.01, 0.03)) + np.random.default_rng(0).normal(
        0, 5e-5, t.size
    )
    segs = steady_segments(t, v, min_duration=0.5)
    assert len(segs) == 3
    assert [round(float(np.median(v[i:j])), 3) for i, j in segs] == [0.002, 0.01, 0.03]


def test_mass_from_force_and_acceleration():
    rng = np.random.default_rng(2)
    a = np.sin(np.linspace(0, 20, 2000)) * 0.5
    u = 5.0 * a + 8.0 + rng.normal(0, 0.1, a.size)
    fit = estimate_mass(u, a)
    assert fit.mass == pytest.approx(5.0, abs=4 * fit.stderr) and fit.offset == pytest.approx(
        8.0, abs=0.05
    )


def test_breakaway_of_the_simulated_rig_is_its_static_friction():
    # a carriage on a slack belt, its force ramped at 2 N/s, read through the 5 um transducer
    rig = RigConfig().with_changes(
        {'drive.mode': 'force', 'belt.stiffness': 1.0, 'belt.damping': 0.0}
    )
    plant, sensors = Plant(rig.mechanics(), rig.dt), Sensors(rig.sensor, rig.dt, 0)
    xs, us = [], []
    for k in range(6000):
        u = 2.0 * k * rig.dt
        s = plant.step(u, 0.0)
        xs.append(sensors.read(s.x, s.accel, s.xd)[0])
        us.append(u)
    assert breakaway_force(us, xs) == pytest.approx(10.0, rel=0.03)


def test_the_suite_on_a_rig_with_friction_ripple_finds_its_amplitude_and_period():
    # 5 % ripple with a 4 mm period along the guide: found in what the speed staircase leaves over;
    # the default soft tracking lets the ripple shake the carriage by counts, a stiff one holds it
    rig = RigConfig().with_changes(
        {'friction.ripple_amplitude': 0.05, 'friction.ripple_period': 0.004}
    )
    data, end = simulate_suite(
        rig, ExperimentParams(tracking_kp=1.5e5, tracking_ki=1.5e6, tracking_kd=1500.0)
    )
    assert end == 'done'
    got = identify(data, knowns()).parameters()
    assert got['friction.ripple_amplitude'] == pytest.approx(0.05, rel=0.15)
    assert got['friction.ripple_period'] == pytest.approx(0.004, rel=0.03)
    assert got['friction.coulomb'] == pytest.approx(8.0, rel=0.03)


def test_late_commands_on_a_breakaway_ramp_do_not_hide_the_breakaway():
    """
    In real time a late command holds the force for some samples, then it catches up.

    It catches up in one step, or the answers run some samples behind for a while and catch up
    later.
    """
    data, end = simulate_suite(RigConfig())
    clean = identify(data, knowns())
    rng = np.random.default_rng(1)
    ramp = np.flatnonzero(
        (np.abs(data.drive_velocity) == 0)
        & (np.abs(np.diff(data.effort, prepend=0.0)) > 0)
        & (np.abs(data.effort) > 0.5)
        & (np.abs(data.effort) < 9.5)
    )
    # 40 stalls of 8 to 15 samples (catch-up steps to 0.06 N)
    for i in rng.choice(ramp, 40, replace=False):
        data.effort[i + 1:i + 1 + rng.integers(8, 16)] = data.effort[i]
    # 20 lags of 5 to 20 samples, for 20 to 100 samples each
    for i in rng.choice(ramp, 20, replace=False):
        lag, length = rng.integers(5, 21), rng.integers(20, 101)
        data.effort[i:i + length] = data.effort[i - lag:i + length - lag].copy()
    late = identify(data, knowns())
    assert end == 'done'
    for got, want in zip(late.breakaway, clean.breakaway):
        assert got == pytest.approx(want, abs=0.05)  # the same break-away, within 5 ramp samples


def test_the_suite_identifies_the_rig_with_every_command_20_ms_late():
    """
    In real time the tracking loop closes through two processes.

    On a busy machine answers come late.
    """
    data, end = simulate_suite(RigConfig(), delay=20)
    assert end == 'done'
    result = identify(data, knowns())
    got, err = result.parameters(), result.uncertainties()
    assert len(result.speeds) >= 10          # of 20: the slowest steps may stick-slip
    for name, true in (('coulomb', 8.0), ('viscous', 3.0)):
        key = f'friction.{name}'
        assert abs(got[key] - true) < 4 * err[key], (name, got[key], err[key])
    assert got['friction.static'] == pytest.approx(10.0, rel=0.02)
    assert got['mass'] == pytest.approx(5.0, rel=0.02)


def test_a_heavy_carriage_with_a_small_stiction_drop_breaks_away_and_is_identified():
    """
    A 13.5 kg carriage, Fs 8.4 N over Fc 8.0 N, on a 22.6 kN/m belt.

    The slip after break-away is too slow to cover 3 counts in 20 ms, so the fast-move criterion
    alone ramped on to 30 N and aborted ("no break-away below experiment.max_effort = 30 N");
    the carriage's move from the ramp's start ends the ramp now.
    """
    rig = RigConfig().with_changes({
        'carriage.mass': 13.5, 'belt.stiffness': 2.26e4, 'belt.damping': 330.0,
        'friction.coulomb': 8.0, 'friction.static': 8.4, 'friction.stribeck_velocity': 8.1e-4,
        'friction.viscous': 4.5, 'friction.sigma0': 2.4e7, 'friction.sigma1': 850.0})
    got = suite_result(rig).parameters()
    for key, true in (('mass', 13.5), ('friction.coulomb', 8.0), ('friction.static', 8.4),
                      ('friction.viscous', 4.5)):
        assert got[key] == pytest.approx(true, rel=0.03), key


def test_a_soft_belt_with_a_large_stiction_drop_is_sized_below_the_speed_limit():
    """
    5.1 kg on 7 kN/m, Fs 42 N over Fc 36 N: the second inertia run leaves room for the release.

    From rest the carriage sticks while the drive goes on, and breaks away with the 6 N excess
    stored in the belt: 6 / sqrt(k m) = 32 mm/s over the profile's. Sized to 67 mm/s without
    it, the run reached experiment.max_speed (0.1 m/s) and the suite aborted.
    """
    from stickslip_ros.tools import identification_study as st
    v = {'carriage.mass': 5.1, 'belt.stiffness': 7e3, 'friction.coulomb': 36.0,
         'static_ratio': 42.0 / 36.0, 'friction.stribeck_velocity': 3e-4,
         'friction.viscous': 5.0}
    rig = RigConfig().with_changes(st._scaled(v))
    data, end = simulate_suite(rig, ExperimentParams(max_effort=100.0))
    assert end == 'done'
    assert np.abs(data.velocity).max() < ExperimentParams().max_speed
    got = identify(data, knowns(rig.belt.stiffness, rig.belt.damping,
                                rig.sensor.position_resolution)).parameters()
    assert got['mass'] == pytest.approx(5.1, rel=0.03)
    assert got['friction.static'] == pytest.approx(42.0, rel=0.03)


def test_a_stiff_belt_gives_fs_from_the_pull_averaged_over_the_window():
    """
    A 6.5 kg carriage on a 166.6 kN/m belt: one count of position is 0.83 N of belt force.

    The largest raw pull over the ramp was the largest of that quantisation noise (Fs 4.93 N
    against 3.45 N); the belt's share averaged over the break-away window gives 3.78 N, within
    the standard error the result states (k * count / sqrt(12) per direction, and the halves'
    difference). The viscous friction is known only to the few tenths of a N s/m that the result
    states: the noise of the mean pull over the staircase's steps (moving the staircase on to
    other samples of the noise turned 2.74 into 3.29 and 3.17 N s/m, with 0.29, 0.30 and 0.17
    stated). It is judged against three stated errors.
    """
    rig = RigConfig().with_changes({
        'carriage.mass': 6.5, 'belt.stiffness': 1.666e5, 'belt.damping': 624.0,
        'friction.coulomb': 2.9, 'friction.static': 3.451, 'friction.stribeck_velocity': 1.6e-4,
        'friction.viscous': 2.8, 'friction.sigma0': 8.7e6, 'friction.sigma1': 307.6})
    result = suite_result(rig)
    got, err = result.parameters(), result.uncertainties()
    for key, true in (('mass', 6.5), ('friction.coulomb', 2.9)):
        assert got[key] == pytest.approx(true, rel=0.03), key
    assert abs(got['friction.static'] - 3.451) < 2 * err['friction.static'], (
        got['friction.static'], err['friction.static'])
    assert abs(got['friction.viscous'] - 2.8) < 3 * err['friction.viscous'], (
        got['friction.viscous'], err['friction.viscous'])


def test_a_creeping_break_away_gives_fs_from_the_pull_at_the_count_steps():
    """
    3.2 kg on a 161.5 kN/m belt, Fs 6.62 N over Fc 5.97 N, 22.3 N s/m of viscous friction.

    A rig of the population study. The carriage creeps out of its start count while the belt
    takes up the ramp, and the pull of the readings is a sawtooth of k * count (0.81 N): its top
    gave Fs 6.886 N (+4.1 %). The pull at the count steps, with the carriage on the boundary, is
    the creeping carriage's friction.
    """
    rig = RigConfig().with_changes({
        'carriage.mass': 3.166, 'belt.stiffness': 1.615e5, 'belt.damping': 135.9,
        'friction.coulomb': 5.971, 'friction.static': 6.616, 'friction.stribeck_velocity': 5.09e-4,
        'friction.viscous': 22.26, 'friction.sigma0': 2.239e7, 'friction.sigma1': 1684.0})
    result = suite_result(rig)
    assert result.parameters()['friction.static'] == pytest.approx(6.616, rel=0.015)


def test_the_population_study_draws_in_its_ranges_and_counts_its_outcomes():
    from stickslip_ros.tools import identification_study as st
    rigs = st.draw_population(50, seed=3)
    for key in ('carriage.mass', 'belt.stiffness', 'friction.coulomb', 'friction.viscous'):
        lo, hi, _ = st.POPULATION[key]
        assert all(lo <= r[key] <= hi for r in rigs), key
    ratio = [r['friction.static'] / r['friction.coulomb'] for r in rigs]
    assert 1.05 <= min(ratio) and max(ratio) <= 1.6
    assert st.draw_population(5, seed=3) == rigs[:5]   # the same rigs for the same seed
    ok = {**{key: 0.01 for key, _, _ in st.CHECKED}, **{'z.' + k: 0.5 for k, _, _ in st.CHECKED},
          **{'u.' + k: False for k, _, _ in st.CHECKED}}
    edge = st.vs_outcome("the best fit lies at the search's edge (below 1.2e-05 m/s)", False)
    results = [{**ok, 'vs_bound': True, 'friction.sigma0': -0.4, 'sigma0_bound': True,
                'friction.viscous': 0.4, 'z.friction.viscous': 1.5, 'u.friction.viscous': True,
                'vs_outcome': edge, 'drop_over_vs': 0.8},
               {**ok, 'friction.stribeck_velocity': 0.5, 'z.friction.stribeck_velocity': 2.5,
                'z.mass': 2.5, 'vs_bound': False, 'drop_over_vs': 40.0, 'vs_chi2': 1.1,
                'label': 'rig 7 seed 1',
                'vs_outcome': st.vs_outcome(StribeckFit(2e-4, 1e-5, 1e-5, 2, 1.0, ()), False)},
               'rig 1 seed 0: the suite aborted: no break-away below experiment.max_effort = 30 N',
               'rig 2 seed 0: too little excitation for break-away: ...']
    text = st.population_table(results)
    assert text.startswith('4 runs: 2 completed, 1 stopped at a stated limit, 1 failed')
    vs_row = next(line for line in text.splitlines() if 'stribeck_velocity' in line)
    assert '| 0/1 | 0/1 |' in vs_row and '1 (truth below the bound in 1)' in vs_row
    mass_row = next(line for line in text.splitlines() if line.startswith('| mass'))
    assert '| 2/2 | 1/2 |' in mass_row   # within 3 %, and within twice the stated error
    sigma0_row = next(line for line in text.splitlines() if 'sigma0' in line)
    assert '| 1/1 |' in sigma0_row and '1 (truth above the bound in 1)' in sigma0_row
    # a value the result says the data do not resolve is counted on its own, not as a miss
    viscous_row = next(line for line in text.splitlines() if 'viscous' in line)
    assert '| 1/1 | 1/1 | 1 (0 within tolerance) |' in viscous_row
    # what the transients gave, by kind, each run's own figures left out; given first
    outcomes = st.vs_outcome_table(results).splitlines()[2:]
    assert outcomes == ['| given | 1 | 0/1 | 40 / 40 / 40 |',
                        "| the best fit lies at the search's edge | 1 | 1/1 | 0.8 / 0.8 / 0.8 |",
                        '| (the fits given: misfit per sample over its noise) | 1 |  | '
                        '1.10 / 1.10 / 1.10 |']
    # which run gave a value outside its tolerance; a bound or an unresolved value is no miss
    assert st.outside(results) == [
        'rig 7 seed 1: friction.stribeck_velocity +50.0 % (+2.5 stated errors)']
    assert st.vs_outcome('vs 0.000301 m/s with a standard error of 60%: the transients do not '
                         'pin it down', False) == ('vs # m/s with a standard error of #%: the '
                                                   'transients do not pin it down')
    assert st.vs_outcome('sigma0 is only a lower bound, and the transients move vs with it',
                         False).startswith('sigma0 is')


def test_the_presliding_wave_takes_the_belts_pull_off_the_contact():
    """
    Population rig 15: 16.9 kg on a 178 kN/m belt, Fs 3.19 N.

    The break-away ramps left the belt pulling 1.8 N on the stuck carriage, and the +-1 N wave on
    top of it slipped the contact (3 counts): "no force square wave below break-away". The wave
    is centred on the force that cancels the belt's pull now.
    """
    from stickslip_ros.tools import identification_study as st
    rig = st.truth(st.draw_population(20)[15], 0)
    result = suite_result(rig)
    assert not result.sigma0_bound
    assert result.parameters()['friction.sigma0'] == pytest.approx(rig.friction.sigma0, rel=0.25)
    # its wave is read in whole counts of the belt's pull (0.89 N a count); the calibration of the
    # linear ring fit did not converge there (sigma1 +73 %), the fit on the plant does
    assert result.presliding_on_plant
    assert result.parameters()['friction.sigma1'] == pytest.approx(rig.friction.sigma1, rel=0.3)
    assert 'fitted on the simulated plant' in parameter_file(result)


def test_a_carriage_that_creeps_when_the_wave_returns_to_rest_keeps_the_wave_before_it():
    """
    Population draw 5 rig 8: 2.1 kg on a 156 kN/m belt, Fs 3.9 N, the belt left pulling 3.7 N.

    The wave stood still, but its return to no force left the belt's pull alone on the contact and
    the carriage crept 3 counts: "no force square wave below break-away". The wave ends before
    its return now.
    """
    from stickslip_ros.tools import identification_study as st
    rig = st.truth(st.draw_population(20, 5)[8], 0)
    result = suite_result(rig)
    got = result.parameters()
    assert got['friction.sigma0'] == pytest.approx(rig.friction.sigma0, rel=0.25)
    assert got['friction.sigma1'] == pytest.approx(rig.friction.sigma1, rel=0.3)


def test_the_presliding_wave_fitted_on_the_simulated_plant_gives_sigma0_and_sigma1_unbiased():
    """
    The default rig: the linear ring fit reads sigma0 3.5 % low and sigma1 23 % high.

    Fitted on the package's plant (the wave's own forces through it with the identified mass and
    friction map, its accelerations matched to the recorded ones): sigma0 within 1 %, sigma1
    within 5 %, each within two of the errors it states.
    """
    from stickslip_ros.identification import detection
    rig = RigConfig()
    data, _ = simulate_suite(rig)
    kn = knowns(rig.belt.stiffness, rig.belt.damping)
    result = identify(data, kn)
    assert result.presliding_on_plant and not result.sigma0_bound
    got, err = result.parameters(), result.uncertainties()
    du = np.diff(data.effort, prepend=data.effort[0])
    raw, _ = detection.presliding(data, du, result.mass.mass, result.friction.viscous, kn, rig.dt)
    for name, within, raw_off in (('sigma0', 0.01, 0.03), ('sigma1', 0.05, 0.15)):
        true = getattr(rig.friction, name)
        assert abs(getattr(raw, name) / true - 1) > raw_off        # the bias it takes off
        assert got[f'friction.{name}'] == pytest.approx(true, rel=within)
        assert abs(got[f'friction.{name}'] - true) <= 2 * err[f'friction.{name}']


def test_a_ring_above_half_the_sample_rate_is_told_from_its_alias_and_near_it_is_a_bound():
    """
    Population rig 18: 2.2 kg on the bristles' 4.7e7 N/m rings at 739 Hz, sampled at 1 kHz.

    Its samples are those of a ring at 261 Hz but for the sign of the damped sine term, and the
    linear fit took that alias (256 Hz: sigma0 -88 %). Fitted on the plant from the alias and
    from its mirror about the Nyquist frequency, the mirror fits closer: sigma0 within 3 %. Rig
    19 rings at 518 Hz, so near the Nyquist frequency that the two fit alike: sigma0 is then the
    lower of the two, a lower bound, below the truth. The default rig's 390 Hz ring is resolved.
    """
    from stickslip_ros.tools import identification_study as st
    above = st.truth(st.draw_population(20)[18], 0)
    result = suite_result(above)
    assert not result.sigma0_bound
    assert result.parameters()['friction.sigma0'] == pytest.approx(above.friction.sigma0,
                                                                   rel=0.03)
    near = st.truth(st.draw_population(20)[19], 0)
    data, end = simulate_suite(near, ExperimentParams(max_effort=100.0))
    assert end == 'done'
    result = identify(data, knowns(near.belt.stiffness, near.belt.damping))
    assert result.sigma0_bound
    got = result.parameters()['friction.sigma0']
    assert 0.5 * near.friction.sigma0 < got < near.friction.sigma0
    assert math.isnan(result.uncertainties()['friction.sigma0'])
    assert 'lower bound' in parameter_file(result)
    assert result.caveats()['friction.sigma0'] == 'lower bound'
    default, _ = simulate_suite(RigConfig())
    assert 'friction.sigma0' not in identify(default, knowns()).caveats()


def test_a_lower_bound_on_sigma0_holds_beyond_the_scatter_of_its_fit():
    """
    Draw 1, rig 17 (seed 2): a 382 Hz ring whose mirror fits alike; the truth is above the bound.

    The lower of the two fits, taken as it came, was the resolved side's, 0.8 % above the truth
    (its own scatter): a lower bound that did not hold, as in 4 of the draw's 10 bounded runs.
    """
    from stickslip_ros.tools import identification_study as st
    rig = st.truth(st.draw_population(20, 1)[17], 2)
    data, end = simulate_suite(rig, ExperimentParams(max_effort=st.POPULATION_EFFORT))
    assert end == 'done'
    result = identify(data, knowns(rig.belt.stiffness, rig.belt.damping,
                                   rig.sensor.position_resolution))
    assert result.sigma0_bound
    assert 0.9 * rig.friction.sigma0 < result.parameters()['friction.sigma0'] < rig.friction.sigma0


def test_a_ring_both_starts_end_on_is_identified_not_bounded():
    """
    Draw 37, rig 8 (seed 0): 7.1 kg on 91 kN/m, the bristles ringing at 486 Hz, sampled at 1 kHz.

    The ring and its mirror about the Nyquist frequency lie 13 % apart in stiffness, and the fits
    from both ended on the same sigma0 (0.9966 and 0.9967 of the truth, errors of 1.3 %). Taken
    for two rings that fit alike, sigma0 had been a bound 4 % low; it is one ring, identified.
    """
    from stickslip_ros.tools import identification_study as st
    rig = st.truth(st.draw_population(10, 37)[8], 0)
    data, end = simulate_suite(rig, ExperimentParams(max_effort=st.POPULATION_EFFORT))
    assert end == 'done'
    result = identify(data, knowns(rig.belt.stiffness, rig.belt.damping,
                                   rig.sensor.position_resolution))
    assert not result.sigma0_bound
    got = result.parameters()['friction.sigma0']
    err = result.uncertainties()['friction.sigma0']
    assert abs(got - rig.friction.sigma0) < 2.0 * err < 0.05 * rig.friction.sigma0


def test_a_trial_step_outside_the_bristles_range_does_not_end_the_plant_fit():
    """
    Draw 44, rig 4 (seed 0): 3.2 kg on 15 kN/m, Fc 37 N, Fs 45 N.

    A trial step of the pre-sliding fit tried sigma0 at 0.01 N/m, below the rig's range; the
    plant refused it and the fit fell back to the linear one (sigma1 -42 %, sigma0 a bound), and
    with no plant the transients were not fitted either. The misfit outside the range is now its
    edge's, and the fit ends inside.
    """
    from stickslip_ros.tools import identification_study as st
    rig = st.truth(st.draw_population(10, 44)[4], 0)
    data, end = simulate_suite(rig, ExperimentParams(max_effort=st.POPULATION_EFFORT))
    assert end == 'done'
    result = identify(data, knowns(rig.belt.stiffness, rig.belt.damping,
                                   rig.sensor.position_resolution))
    assert result.presliding_on_plant and not result.sigma0_bound
    got, err = result.parameters(), result.uncertainties()
    for key in ('friction.sigma0', 'friction.sigma1'):
        truth = getattr(rig.friction, key.split('.')[1])
        assert abs(got[key] / truth - 1) < 0.05 and abs(got[key] - truth) < 3 * err[key], key


def test_vs_is_only_a_bound_where_the_steady_speeds_do_not_reach_the_falling_curve():
    """
    Population rig 13: its slowest steady speed was 5.7 mm/s, 16 vs.

    The fitted rise there was 0.013 N, 0.2 % of Fs - Fc, and passed as a vs 6.5 times the truth;
    it is a bound now, and an honest one. (With the tracking loop sized to its 17.8 kg the slowest
    steady speed is 2.0 mm/s, 5.7 vs, where the rise is exp(-32) of Fs - Fc.)
    """
    from stickslip_ros.tools import identification_study as st
    changes = st.draw_population(20)[13]
    rig = st.truth(changes, 0)
    result = suite_result(rig)
    assert min(abs(result.speeds)) > 5 * rig.friction.stribeck_velocity
    assert result.stribeck_bound
    assert result.friction.stribeck_velocity > rig.friction.stribeck_velocity


def test_staircase_speeds_spread_their_counts_so_quantisation_averages_out():
    """
    At 5.5 counts a sample a step reads two quantisation errors over and over; spread, all of them.

    The mean error of the drive's encoder (no noise to dither it) over a 300-sample step, across
    start phases, is what the belt's mean stretch is read with (times k: 0.1 N a count on the
    default belt).
    """
    from stickslip_ros.identification.experiments import GOLDEN, spread_speed
    from stickslip_ros.model.sensors import quantise
    count, dt = 5e-6, 1e-3
    for speed in (7e-4, 0.00336, 0.00568, 0.0275, 0.0777, 0.08):
        got = spread_speed(speed, count, dt)
        advance = got * dt / count
        part = advance - math.floor(advance)
        assert got <= speed and advance >= math.floor(speed * dt / count) - 1   # at most a count
        assert 1.0 / part - GOLDEN == pytest.approx(round(1.0 / part - GOLDEN), abs=1e-6)
    rng = np.random.default_rng(0)
    t = np.arange(300) * dt

    def scatter(speed):
        x = speed * t + rng.uniform(0, count, (500, 1))
        return float(np.std(np.mean(quantise(x, count) - x, axis=1)))
    assert scatter(spread_speed(0.0275, count, dt)) < 0.25 * scatter(5.5 * count / dt)


def test_mean_friction_reads_the_force_the_pull_leaves_with_less_noise_than_the_accelerometer():
    """
    A 5 kg carriage dragged on a 20 kN/m belt, ringing at 10 Hz through the step, 8 N of friction.

    200 runs with their own start phase and noise: the mean friction from the motion the pull
    explains is the accelerometer's (pull - m a) on average, with less scatter than its
    m 0.01 m/s^2 / sqrt(300) = 2.9 mN.
    """
    from stickslip_ros.identification.detection import mean_friction
    from stickslip_ros.identification.experiments import spread_speed
    from stickslip_ros.model.sensors import quantise
    m, k, c, friction, dt, count = 5.0, 2e4, 30.0, 8.0, 1e-3, 5e-6
    n, sub, runs = 300, 20, 200
    rng = np.random.default_rng(0)
    vd = spread_speed(0.0275, count, dt)
    x = -friction / k + rng.uniform(-5e-5, 5e-5, runs)   # off the steady stretch by up to 50 um
    v = np.full(runs, vd)
    xs, vs, accel = [], [], []
    for i in range(n):
        for j in range(sub):
            a = (k * (vd * (i + (j + 0.5) / sub) * dt - x) + c * (vd - v) - friction) / m
            v = v + a * dt / sub
            x = x + v * dt / sub
        xs.append(x)
        vs.append(v)
        accel.append(a)
    t = np.arange(1, n + 1) * dt
    x0 = rng.uniform(0, count, (runs, 1))
    x_read = quantise(np.array(xs).T + x0 + rng.normal(0, 1e-6, (runs, n)), count)
    pull = k * (quantise(vd * t + x0, count) - x_read) + c * (vd - np.array(vs).T)
    from_motion = np.array([mean_friction(t, x_read[r], pull[r], m, dt) for r in range(runs)])
    from_accelerometer = np.mean(pull - m * (np.array(accel).T
                                             + rng.normal(0, 0.01, (runs, n))), axis=1)
    assert abs(np.mean(from_motion - from_accelerometer)) < 1e-3
    assert np.std(from_motion) < 0.75 * np.std(from_accelerometer)
    assert np.std(from_motion - friction) < 0.003


def test_a_value_the_data_do_not_pin_down_is_given_with_its_error_and_marked():
    """
    Population rig 18: sigma2 0.53 N s/m against 12.6 N of friction.

    Across the staircase's speeds the viscous force rises by 0.04 N, a few times the scatter of
    the steps' mean friction; the standard error comes out over RESOLVED of the value, so the
    result lists it as not resolved, the file and the summary say so, and the truth is within
    three of those errors. The default rig's sigma2 is resolved.
    """
    from stickslip_ros.identification.result import RESOLVED
    from stickslip_ros.tools import identification_study as st
    from stickslip_ros.tools.identify import summary
    rig = st.truth(st.draw_population(20)[18], 0)
    result = suite_result(rig)
    loose = result.unresolved()
    assert loose['friction.viscous'] > RESOLVED
    err = result.uncertainties()['friction.viscous']
    assert abs(result.parameters()['friction.viscous'] - rig.friction.viscous) < 3 * err
    line = next(x for x in parameter_file(result).splitlines() if x.strip().startswith('viscous'))
    assert 'not resolved by these data' in line
    assert 'not resolved' in next(x for x in summary(result).splitlines() if 'viscous' in x)
    assert result.caveats()['friction.viscous'].startswith('not resolved (')
    assert 'friction.viscous' not in suite_result(RigConfig()).unresolved()


def test_without_a_plant_to_fit_on_an_unresolved_ring_gives_a_lower_bound():
    """
    The linear ring fit alone, at 1 kHz: a ring it does not resolve bounds sigma0 from below.

    450 Hz is above 0.85 of the Nyquist frequency, 300 Hz with a damping ratio of 0.5 is damped
    beyond what a bristle contact rings with; both bound sigma0 from below (by at least the
    stiffness ringing at 425 Hz), and 300 Hz at 0.1 is resolved.
    """
    from stickslip_ros.identification.detection import RING_MAX_SHARE, ring_bound
    from stickslip_ros.identification.estimators import PreslidingFit
    mass, dt, kn = 5.0, 1e-3, Knowns(2e4, 60.0)
    least = mass * (2 * math.pi * RING_MAX_SHARE * 0.5 / dt) ** 2 - kn.belt_stiffness
    for frequency, ratio, bound in ((450.0, 0.1, True), (300.0, 0.5, True), (300.0, 0.1, False)):
        stiffness = mass * (2 * math.pi * frequency) ** 2
        damping = 2 * ratio * math.sqrt(stiffness * mass) - kn.belt_damping - 3.0
        pre = PreslidingFit(stiffness - kn.belt_stiffness, damping,
                            {'sigma0': 1e5, 'sigma1': 50.0}, frequency, 0.01)
        got, is_bound = ring_bound(pre, mass, 3.0, kn, dt)
        assert is_bound == bound
        if bound:
            assert got.sigma0 == pytest.approx(max(pre.sigma0, least))
            assert math.isnan(got.stderr['sigma0'])
        else:
            assert got == pre


def test_a_map_from_too_few_steady_speeds_for_the_curve_is_the_straight_line_and_a_bound():
    """
    Population draw 1, rig 9: 3.1 kg on a 6.8 kN/m belt, a Stribeck drop of 13.6 N (39.5 - 25.9).

    The carriage stick-slips on the staircase up to 8 mm/s (6 vs) and slides steadily at only 3
    of its 10 speeds each way, too few for the curve ("too little excitation" before): Fc and
    sigma2 come from the straight line through them, within 3 %, and vs is an upper bound above
    the truth.
    """
    from stickslip_ros.tools import identification_study as st
    rig = st.truth(st.draw_population(20, seed=1)[9], 0)
    data, end = simulate_suite(rig, ExperimentParams(max_effort=100.0))
    assert end == 'done'
    result = identify(data, knowns(rig.belt.stiffness, rig.belt.damping))
    assert np.unique(np.abs(result.speeds)).size < 4
    got = result.parameters()
    assert got['friction.coulomb'] == pytest.approx(rig.friction.coulomb, rel=0.03)
    assert got['friction.viscous'] == pytest.approx(rig.friction.viscous, rel=0.03)
    assert result.stribeck_bound
    assert got['friction.stribeck_velocity'] > rig.friction.stribeck_velocity


@pytest.mark.parametrize('change', [{'mass_speed': 0.0}, {'mass_amplitude': 0.0}])
def test_an_inertia_run_with_nothing_to_scale_is_not_sized_up(change):
    # both are in range; the second inertia run's sizing divided by them (ZeroDivisionError in
    # the middle of the suite)
    data, end = simulate_suite(RigConfig(), ExperimentParams(**change).validate())
    assert end == 'done' and data.position.size > 10000
