"""
The Stribeck velocity fitted on the plant to the held break-aways (identification.stribeck_fit).

Population rig 4 of the identification study's draw 8, which no other test uses: 2.1 kg on a
9.8 kN/m belt, Fc 6.5 N, Fs 8.3 N, vs 0.49 mm/s (the default rig: 5 kg, 20 kN/m, 8 and 10 N,
0.2 mm/s). The staircase alone gives vs only as an upper bound there (1.6 times the truth).
Through rig_node and identification_node in lockstep (the launch-free harness: one process,
their topics, sim time, the belt given as known as a lab gives its data sheet) every parameter
comes within its tolerance and the transients give vs with its standard error; then the fit's
refusals, on the samples of one suite run without ROS.
"""

import dataclasses

import numpy as np
import pytest

from stickslip_ros.identification import stribeck_fit as sf
from stickslip_ros.identification.data import ExperimentData, Knowns
from stickslip_ros.identification.detection import identify, ramp_slips
from stickslip_ros.identification.estimators import carriage_plant
from stickslip_ros.identification.experiments import ExperimentParams, simulate_suite
from stickslip_ros.identification.result import parameter_file
from stickslip_ros.ros.identification_node import IdentificationNode
from stickslip_ros.testing.harness import Harness, overrides
from stickslip_ros.tools import identification_study as study

CHANGES = study.draw_population(20, 8)[4]
TRUTH = study.truth(CHANGES, 1)
VS = TRUTH.friction.stribeck_velocity
BELT = {'belt.stiffness': TRUTH.belt.stiffness, 'belt.damping': TRUTH.belt.damping}
# parameter: tolerance (relative), issue 19's
TOLERANCES = {'mass': 0.03, 'friction.coulomb': 0.03, 'friction.static': 0.03,
              'friction.viscous': 0.03, 'friction.sigma0': 0.25, 'friction.sigma1': 0.30}


def test_the_rig_and_vs_are_identified_within_tolerance_through_the_nodes(tmp_path):
    """
    Every parameter within tolerance in under a minute of rig time.

    And identification_node's file gives vs fitted to the transients, not a bound, and says so.
    """
    out = tmp_path / 'identified.yaml'

    def ident(context, parameter_overrides):
        return IdentificationNode(context=context, parameter_overrides=parameter_overrides
                                  + overrides({'autostart': True, **BELT, 'output': str(out)}))
    # the timeout a guard against a hang only: the fit takes some 40-60 s of CPU after the run
    with Harness(rig={**CHANGES, 'sim.seed': 1}, nodes=[ident], timeout=300.0) as h:
        node = h.nodes[0]
        while node.state not in ('fitting', 'done', 'failed') and h.time < 120.0:
            h.run(2.0)
        assert h.time < 60.0                      # under a minute of rig time
        h.spin_until(lambda: node.state in ('done', 'failed'))   # the fit: no rig time passes
        assert node.state == 'done', node.message
        result = node.result
    flat = {k: v for k, v, _ in study.iter_specs(TRUTH)}
    source = {key: src for key, src, _ in study.CHECKED}   # the rig parameter of each
    errors = {key: result.parameters()[key] / flat[source[key]] - 1.0 for key in TOLERANCES}
    assert all(abs(errors[k]) <= tol for k, tol in TOLERANCES.items()), errors
    fit = result.stribeck
    assert isinstance(fit, sf.StribeckFit), fit
    assert not result.stribeck_bound and fit.ramps == 2 and not fit.left_out
    got = result.parameters()['friction.stribeck_velocity']
    err = result.uncertainties()['friction.stribeck_velocity']
    assert got == fit.stribeck_velocity and err == fit.stderr
    assert abs(got - VS) <= 2 * err and abs(got / VS - 1) <= 0.15, (got / VS - 1, err / VS)
    assert err < 0.1 * got and 'friction.stribeck_velocity' not in result.caveats()
    text = out.read_text()
    assert 'stribeck_velocity fitted on the simulated plant to 2 held break-aways' in text
    assert 'upper bound' not in text


@pytest.fixture(scope='module')
def run():
    """One suite run on the rig without ROS, and its estimates with the staircase's vs."""
    data, end = simulate_suite(TRUTH, ExperimentParams(max_effort=100.0))
    assert end == 'done'
    kn = Knowns(TRUTH.belt.stiffness, TRUTH.belt.damping, fit_transients=False)
    result = identify(data, kn)
    ramps = ramp_slips(data, np.diff(data.effort, prepend=data.effort[0]), kn, TRUTH.dt)
    assert len(ramps) == 2
    return data, kn, result, ramps


def _fit(data, kn, result, ramps, pre_bound=False):
    return sf.fit_stribeck(data, ramps, result.mass, result.friction, result.presliding,
                           pre_bound, kn, TRUTH.dt)


def test_spoilt_transients_are_left_out_and_named_and_none_left_is_no_value(run):
    data, kn, result, ramps = run
    (_, _, _, first), (_, i, _, second) = ramps
    spoilt = ExperimentData(**{f.name: np.copy(getattr(data, f.name))
                               for f in dataclasses.fields(data)})
    spoilt.acceleration[first + 10] = np.nan
    spoilt.t[second + 5:] += 0.05   # 50 ms of samples lost in the second one's slip
    with pytest.raises(sf.NotResolved) as e:
        _fit(spoilt, kn, result, ramps)
    text = str(e.value)
    assert 'no break-away held after its slip to fit' in text
    assert 'non-finite sample' in text and f'ramp at {data.t[i]:.2f} s has a gap' in text


def test_a_break_away_let_go_at_its_slip_or_a_bounded_sigma0_gives_no_value(run):
    data, kn, result, ramps = run
    with pytest.raises(sf.NotResolved, match='was not held after its slip'):
        _fit(data, kn, result, [(s, i, slip + 1, slip) for s, i, _, slip in ramps])
    assert not result.presliding.aliases   # a bound without the rings that fit alike
    with pytest.raises(sf.NotResolved, match='sigma0 is only a lower bound'):
        _fit(data, kn, result, ramps, pre_bound=True)


def test_with_sigma0_a_bound_each_ring_is_fitted_and_one_that_misfits_is_ruled_out(
        run, monkeypatch):
    """Both rings give vs, or the one left, named, where the other misfits; a refusal stands."""
    data, kn, result, ramps = run
    rings = ((2e8, 30.0, {'sigma0': 1e7, 'sigma1': 3.0}),
             (7e8, 40.0, {'sigma0': 4e7, 'sigma1': 4.0}))
    pre = dataclasses.replace(result.presliding, aliases=rings)
    bounded = dataclasses.replace(result, presliding=pre)
    seen = []

    def fake(outcome):
        def fit(rs, mass, fit, pre, kn, left_out):
            seen.append((pre.sigma0, pre.sigma1, pre.stderr))
            got = outcome[pre.sigma0]
            if isinstance(got, Exception):
                raise got
            return sf.StribeckFit(got, 0.05 * got, 0.02 * got, len(rs), 1.0, left_out)
        return fit
    monkeypatch.setattr(sf, '_fit', fake({2e8: 4e-4, 7e8: sf.DoesNotFit('misfit 2.1')}))
    got = _fit(data, kn, bounded, ramps, pre_bound=True)
    assert seen == [tuple(r) for r in rings]   # each ring with its own sigma1 and errors
    assert got.stribeck_velocity == 4e-4 and got.stderr == pytest.approx(2e-5)
    assert got.ring == rings[0]   # the ring kept: sigma0 identified
    monkeypatch.setattr(sf, '_fit', fake({2e8: 4e-4, 7e8: 4.4e-4}))
    got = _fit(data, kn, bounded, ramps, pre_bound=True)
    assert got.ring is None and got.stribeck_velocity == pytest.approx(4e-4 * np.sqrt(1.1))
    monkeypatch.setattr(sf, '_fit', fake({2e8: 4e-4, 7e8: sf.NotResolved("the search's edge")}))
    with pytest.raises(sf.NotResolved, match=r"with sigma0 at 7e\+08 N/m.*the search's edge"):
        _fit(data, kn, bounded, ramps, pre_bound=True)
    monkeypatch.setattr(sf, '_fit', fake({2e8: sf.DoesNotFit('misfit 2.1'),
                                          7e8: sf.DoesNotFit('misfit 1.8')}))
    with pytest.raises(sf.DoesNotFit, match='misfit 2.1.*misfit 1.8'):
        _fit(data, kn, bounded, ramps, pre_bound=True)


def test_two_rings_that_both_fit_give_the_mean_of_their_vs_and_their_spread_as_error():
    def fit(vs, rel):
        return sf.StribeckFit(vs, rel * vs, 0.5 * rel * vs, 2, 1.0, ())
    got = sf._either([fit(4e-4, 0.05), fit(4.8e-4, 0.08)])
    spread = 0.5 * np.log(1.2)
    assert got.stribeck_velocity == pytest.approx(4e-4 * np.sqrt(1.2))
    assert got.stderr / got.stribeck_velocity == pytest.approx(np.hypot(0.08, spread))
    assert got.fit_stderr / got.stribeck_velocity == pytest.approx(np.hypot(0.04, spread))
    with pytest.raises(sf.NotResolved, match='give 0.0004 and 0.0012 m/s'):
        sf._either([fit(4e-4, 0.05), fit(1.2e-3, 0.05)])   # half of log 3 is over half of vs


def test_without_the_hold_vs_stays_the_staircases_bound_with_the_reason(run):
    """experiment.breakaway_hold 0: the suite lets go at the slip, and the file says why."""
    data, end = simulate_suite(TRUTH, ExperimentParams(max_effort=100.0, breakaway_hold=0.0))
    assert end == 'done'
    result = identify(data, Knowns(TRUTH.belt.stiffness, TRUTH.belt.damping))
    assert isinstance(result.stribeck, str) and 'was not held after its slip' in result.stribeck
    assert result.stribeck_bound and result.parameters()['friction.stribeck_velocity'] > VS
    text = parameter_file(result, 'controller', 'test')
    assert 'stribeck_velocity from the staircase, not from the transients' in text


def test_each_ramp_is_aligned_on_the_true_static_force_with_the_true_plant():
    """
    The bisection finds the Fs at which the true plant slips at the recorded sample.

    On a stiff belt (population draw 0, rig 6: 6.1 kg, 133 kN/m, Fc 32.8 N, Fs 40.9 N; the
    window starts some 8 N above Fc) plants whose Fs lies below the window's first force slip
    while they are loaded, before the window, and stick again: an early slip, which had been
    taken for a late one (Fs came out at Fc, 8.1 N low).
    """
    rig = study.truth(study.draw_population(20, 0)[6], 0)
    data, end = simulate_suite(rig, ExperimentParams(max_effort=100.0))
    assert end == 'done'
    kn = Knowns(rig.belt.stiffness, rig.belt.damping, fit_transients=False)
    f = rig.friction
    true = {'friction.coulomb': f.coulomb, 'friction.viscous': f.viscous,
            'friction.sigma0': f.sigma0, 'friction.sigma1': f.sigma1}
    base = carriage_plant(rig.carriage.mass, identify(data, kn).friction, kn.belt_stiffness,
                          kn.belt_damping).with_changes(true)
    ramps = ramp_slips(data, np.diff(data.effort, prepend=data.effort[0]), kn, rig.dt)
    assert len(ramps) == 2
    for sign, i, j, slip in ramps:
        w = slice(slip - sf.BEFORE, min(j, slip + sf.AFTER))
        ramp = sf._Ramp(data, w, sign, kn, rig.dt, rig.sensor.acceleration_noise, f.static)
        assert sign * data.effort[w.start] > f.coulomb + 1.0   # the low plants slip while loaded
        (fs, _), = ramp.aligned(base, np.array([f.stribeck_velocity]))
        # within the fine grid's two samples' rise and the belt's pull of a count (0.67 N)
        assert abs(fs - f.static) <= 2 * ramp.rise + kn.belt_stiffness * kn.resolution, fs


def test_the_minimum_and_its_interval_are_the_profiles_own_and_a_jump_ends_the_interval():
    """Brent's minimum, the interval where the misfit rose by its noise; a jump is its edge."""
    points, vs = 1000, 4.2e-4
    q = np.log([1e-4, 2e-4, 3e-4, 4e-4, 5e-4, 8e-4])

    def valley(err, jump=lambda x: False):
        return lambda x: points + ((x - np.log(vs)) / err) ** 2 + (30.0 * points if jump(x) else 0)

    def run(profile):
        return sf._valley(profile, q, np.array([profile(x) for x in q]), points)
    best, least, below, above = run(valley(0.05))
    assert abs(best - np.log(vs)) <= sf.LOG_TOLERANCE and least == pytest.approx(points, abs=0.1)
    assert below == pytest.approx(0.05, abs=sf.LOG_TOLERANCE)
    assert above == pytest.approx(0.05, abs=sf.LOG_TOLERANCE)
    # a floor with a wall past a grid step (0.22 in log vs here): the truth may lie
    # anywhere up to the wall, and the interval says so
    best, _, below, above = run(valley(0.5, lambda x: x > np.log(6e-4)))
    assert abs(best - np.log(vs)) <= sf.LOG_TOLERANCE
    assert below == pytest.approx(0.5, abs=sf.LOG_TOLERANCE)
    assert above == pytest.approx(np.log(6e-4 / vs), abs=sf.LOG_TOLERANCE)
    # a jump within a grid step of the minimum: where it lies moves with the other estimates
    with pytest.raises(sf.NotResolved, match='jumps within a grid step of its least point'):
        run(valley(0.05, lambda x: x > np.log(4.4e-4)))
    # the same when only the interval's search finds the jump: Brent's points here lie either
    # side of it, and the grid's next point is more than a step from the minimum
    coarse = np.log([1e-4, 2e-4, 4e-4, 8e-4, 1.6e-3])
    wide = lambda x: points + ((x - np.log(3.8e-4)) / 0.4) ** 2 + (  # noqa: E731
        30.0 * points if x > np.log(5e-4) else 0)
    with pytest.raises(sf.NotResolved, match=r'the jump at 0\.000502 m/s'):
        sf._valley(wide, coarse, np.array([wide(x) for x in coarse]), points)
    # the minimum on the jump itself, no point of the valley beyond it: no value
    for side, jumps in (('above', lambda x: x > np.log(vs) + 1e-6),
                        ('below', lambda x: x < np.log(vs) - 1e-6)):
        with pytest.raises(sf.NotResolved, match=f'the misfit jumps {side} its least point'):
            run(valley(0.05, jumps))
    # a profile that does not rise by the noise within the search on a side: no value either
    with pytest.raises(sf.NotResolved, match='does not rise by its noise'):
        run(lambda x: points + max(0.0, (x - np.log(vs)) / 0.05) ** 2 - 1e-3 * x)
    with pytest.raises(sf.NotResolved, match="the search's edge"):
        run(lambda x: points + x)


def test_the_profile_of_the_misfit_over_vs_has_a_smooth_floor():
    """
    Draw 37, rig 8 (seed 2): 7.1 kg on 91 kN/m, Fc 18.5 N, Fs 19.7 N, vs 0.13 mm/s.

    With the staircase's estimates, the least misfit per sample at 0.71, 0.80 and 0.89 times the
    true vs had been 1.57 against 0.77 at the truth, and 0.79 at 0.63 times it: the least squares
    had stopped in a ripple of the valley's floor, 9 mN off a better point in one ramp's Fs, and
    the narrow valley at 0.63 gave vs -31 % +- 4.5 %. Restarted from a scan of each ramp's Fs,
    the floor is flat to a few per cent over the span.
    """
    rig = study.truth(study.draw_population(10, 37)[8], 2)
    data, end = simulate_suite(rig, ExperimentParams(max_effort=study.POPULATION_EFFORT))
    assert end == 'done'
    kn = Knowns(rig.belt.stiffness, rig.belt.damping, rig.sensor.position_resolution,
                fit_transients=False)
    result = identify(data, kn)
    ramps = ramp_slips(data, np.diff(data.effort, prepend=data.effort[0]), kn, rig.dt)
    rs, left_out = sf.held_ramps(data, ramps, kn, rig.dt, result.friction.static)
    assert len(rs) == 2 and not left_out
    base = sf.transient_plant(result.mass, result.friction, result.presliding, kn)
    shares = np.array([0.63, 0.71, 0.80, 0.89, 1.0])
    q = np.log(shares * rig.friction.stribeck_velocity)
    misfit = sf._profile(rs, base, q, result.mass) / sum(r.measured.size for r in rs)
    assert misfit.max() < 1.1 * misfit.min() and misfit.max() < 1.0, misfit
