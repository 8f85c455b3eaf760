"""The core controllers on plants whose answer is known, without ROS."""
import math

import numpy as np
import pytest

from stickslip_ros.control.active_damping import ActiveDampingParams, optimum_gain
from stickslip_ros.control.closed_loop import simulate
from stickslip_ros.control.controller import Controller, ControllerConfig
from stickslip_ros.control.pid import PID, PIDGains
from stickslip_ros.control.sliding_mode import SlidingMode, SlidingModeParams
from stickslip_ros.control.trajectory import Desired, TrajectoryLimits, Trapezoid
from stickslip_ros.model.friction import FrictionParams
from stickslip_ros.model.measurement import Measurement
from stickslip_ros.model.plant import BeltParams
from stickslip_ros.params import with_changes
from stickslip_ros.rig.config import RigConfig
from stickslip_ros.rig.operating_point import operating_point
from stickslip_ros.theory import equations as theory
from stickslip_ros.theory.metrics import stick_phases

COUNT = 5e-6
FREE = {'drive.mode': 'force'}          # the drive a free mass: no anchored belt
IDEAL = {
    'sensor.position_noise': 0.0,
    'sensor.acceleration_noise': 0.0,
    'sensor.position_resolution': 0.0,
}


def test_trapezoid_respects_limits_and_lands_exactly():
    lim = TrajectoryLimits(max_velocity=0.05, max_acceleration=0.5)
    tr = Trapezoid(lim, 1e-3)
    tr.plan(0.02)
    states = [tr.step() for _ in range(700)]
    x = np.array([s.position for s in states])
    v = np.array([s.velocity for s in states])
    assert x[-1] == 0.02 and v[-1] == 0.0                        # exactly at rest on target
    assert np.abs(v).max() <= 0.05 + 1e-12 and np.all(np.diff(x) >= 0)
    assert np.abs(np.diff(v) / 1e-3).max() <= 0.5 + 1e-9
    assert tr.end == pytest.approx(0.02 / 0.05 + 0.05 / 0.5)      # cruise + one ramp time
    short = Trapezoid(lim, 1e-3)
    short.plan(1e-4)                                              # triangular: 2 sqrt(d / a)
    assert short.end == pytest.approx(2 * math.sqrt(1e-4 / 0.5))


def test_trapezoid_replans_continuously_from_the_motion():
    tr = Trapezoid(TrajectoryLimits(0.05, 0.5), 1e-3)
    tr.plan(0.02)
    for _ in range(100):
        before = tr.step()
    tr.plan(-0.01)                                                # reverse while moving
    after = tr.step()
    assert abs(after.velocity - before.velocity) <= 0.5e-3 + 1e-12
    assert abs(after.position - before.position - before.velocity * 1e-3) < 1e-6
    for _ in range(2000):
        last = tr.step()
    assert last.position == -0.01 and last.velocity == 0.0


def mass_loop(law, mass=5.0, force=0.0, steps=3000, dt=1e-3, target=1e-3):
    """
    Return a frictionless mass under ``law`` plus a constant disturbance ``force`` (N).

    Exact ZOH.
    """
    x = v = 0.0
    des = Desired(target)
    for _ in range(steps):
        u = float(law(des, Measurement(x, v)))
        a = (u + force) / mass
        x, v = x + v * dt + 0.5 * a * dt * dt, v + a * dt
    return x, v


def test_pid_removes_a_constant_disturbance_and_clamps():
    pid = PID(PIDGains(deadband=0.0), 1e-3, 50.0)
    x, v = mass_loop(pid.step, force=-7.0)
    assert abs(x - 1e-3) < 1e-8 and abs(v) < 1e-6               # integral action: no offset
    assert pid.integral.value == pytest.approx(7.0, rel=1e-3)  # it holds exactly the disturbance
    big = PID(PIDGains(deadband=0.0), 1e-3, 5.0)
    u = big.step(Desired(1.0), Measurement(0.0, 0.0))
    assert u == 5.0 and big.integral.value == 0.0                       # saturated: no windup


def test_pid_deadband_freezes_then_releases_the_integral():
    pid = PID(PIDGains(deadband=COUNT, deadband_release=0.1), 1e-3, 50.0)
    pid.integral.value = 3.0
    for _ in range(100):                                          # 0.1 s inside the band
        pid.step(Desired(COUNT), Measurement(0.0, 0.0))
    assert pid.integral.value == pytest.approx(3.0 * math.exp(-1.0), rel=1e-6)


def test_smc_steady_error_matches_its_boundary_layer_law_and_the_integral_removes_it():
    p = SlidingModeParams(integral_gain=0.0)
    m, d = 5.0, 3.0
    x, v = mass_loop(SlidingMode(p, PIDGains(), m, 1e-3, 50.0).step, mass=m, force=-d)
    # at rest inside the boundary layer: d = (m q + eta / phi) lambda e
    e = d / (p.surface_bandwidth * (m * p.reaching_rate + p.switching_gain / p.boundary_layer))
    assert 1e-3 - x == pytest.approx(e, rel=0.01)
    smc = SlidingMode(SlidingModeParams(), PIDGains(deadband=0.0), m, 1e-3, 50.0)
    x, v = mass_loop(smc.step, mass=m, force=-d)
    assert abs(1e-3 - x) < 1e-8 and smc.integral.value == pytest.approx(d, rel=1e-3)


def test_smc_refuses_a_boundary_layer_too_thin_for_discrete_time():
    with pytest.raises(ValueError, match='boundary_layer'):
        ControllerConfig().with_changes({'smc.boundary_layer': 1e-3})


def test_friction_feedforward_is_the_model_at_the_desired_motion():
    cfg = ControllerConfig().with_changes({'mode': 'pid_ff', 'belt_compensation': False})
    c = Controller(cfg)
    c.set_reference(0.02)
    for _ in range(200):                                          # into the cruise at 50 mm/s
        out = c.step(Measurement(c.trajectory.current.position, c.trajectory.current.velocity))
    f = cfg.friction
    expected = (
        f.coulomb
        + (f.static - f.coulomb) * math.exp(-((0.05 / f.stribeck_velocity) ** 2))
        + f.viscous * 0.05
    )
    assert out.friction_compensation == pytest.approx(expected, rel=1e-9)


def test_feedforward_cuts_the_tracking_error_on_a_friction_rig():
    rig = RigConfig().with_changes({**FREE, **IDEAL})
    errs = {}
    for mode in ('pid', 'pid_ff'):
        ctrl = ControllerConfig().with_changes({'mode': mode, 'belt_compensation': False})
        run = simulate(rig, ctrl, 0.5, [(0.0, 0.02)])
        moving = run.t < 0.4
        errs[mode] = np.sqrt(np.mean((run.desired - run.true_position)[moving] ** 2))
    assert errs['pid_ff'] < 0.6 * errs['pid']


def test_adaptive_ff_learns_the_feedforward_of_a_frictionless_mass():
    rig = RigConfig().with_changes(
        {
            **FREE,
            **IDEAL,
            'friction.model': 'coulomb',
            'friction.coulomb': 0.0,
            'friction.static': 0.0,
            'friction.viscous': 0.0,
        }
    )
    refs = [(0.6 * i, 0.01 * (i % 2 == 0)) for i in range(12)]
    rms = {}
    for mode in ('pid', 'adaptive_ff'):
        run = simulate(
            rig,
            ControllerConfig().with_changes({'mode': mode, 'belt_compensation': False}),
            7.2,
            refs,
        )
        e = run.desired - run.true_position
        rms[mode] = [np.sqrt(np.mean(e[(run.t > a) & (run.t < a + 1.2)] ** 2)) for a in (0.0, 6.0)]
    assert rms['adaptive_ff'][1] < 0.5 * rms['adaptive_ff'][0]    # it learns over the repeats
    assert rms['adaptive_ff'][1] < 0.2 * rms['pid'][1]            # to well below the PID alone


@pytest.mark.parametrize('margin', [0.0, 0.3])
def test_active_damping_gain_is_the_theory_least_gain(margin):
    """
    With the gain added to the belt's damping, the drive speed is the critical one (eq. 8).

    Less by a per cent and it stick-slips; the stiction drop is Fs - Fc, the friction's viscous
    part counts against the damping (c2 = -sigma2), the boundary is the exact one. A margin puts
    the speed a factor 1 + margin above the critical one (A is inverse in the speed).
    """
    p, f, b, m = ActiveDampingParams(margin=margin), FrictionParams(), BeltParams(), 5.0
    v = 2e-3
    gain = optimum_gain(p, f, b, m, v)
    assert gain > 0.0

    def critical(c):   # the critical speed with c added, m/s
        al = theory.alpha(b.damping + c, -f.viscous, b.stiffness, m)
        return theory.critical_velocity(f.static - f.coulomb, al, b.stiffness, m, exact=True)
    assert critical(gain) == pytest.approx(v / (1 + margin), rel=1e-6)
    assert critical(0.99 * gain) > v / (1 + margin)
    assert optimum_gain(p, f, b, m, 1.0) == 0.0                 # above v_c: nothing to add


def test_active_damping_ends_stick_slip_on_the_stiction_rig():
    rig = RigConfig().with_changes({'friction.model': 'coulomb'})
    v = 0.5 * operating_point(rig, 1e-3).critical_velocity
    sticks = {}
    for name, ctrl in (('off', None), ('on', ControllerConfig().with_changes(
            {'mode': 'active_damping', 'friction.model': 'coulomb'}))):
        run = simulate(rig, ctrl, 4.0, drive_velocity=v)
        sticks[name] = len(stick_phases(run.velocity[run.t > 2.0], 0.05 * v))
    assert sticks['off'] >= 3 and sticks['on'] == 0


def test_mode_switch_is_bumpless():
    c = Controller(ControllerConfig().with_changes({'mode': 'pid_ff'}))
    meas = Measurement(0.0, 0.0)
    c.set_reference(1e-3)
    for _ in range(60):
        before = float(c.step(meas).effort)
    c.configure(c.cfg.with_changes({'mode': 'smc'}))
    after = float(c.step(meas).effort)
    assert abs(after - before) < 0.05 * abs(before)


def test_batch_of_machines_equals_each_machine_alone():
    masses = np.array([4.0, 6.0])
    ctrl = ControllerConfig().with_changes({'mode': 'pid_ff', 'belt_compensation': False})
    rig = RigConfig().with_changes({**FREE, **IDEAL})
    batch = simulate(with_changes(rig, {'carriage.mass': masses}), ctrl, 0.3, [(0.0, 1e-3)])
    for i, m in enumerate(masses):
        alone = simulate(rig.with_changes({'carriage.mass': float(m)}), ctrl, 0.3, [(0.0, 1e-3)])
        np.testing.assert_allclose(
            batch.true_position[:, i], alone.true_position, rtol=0, atol=1e-9
        )


def test_pid_integral_resets_when_the_error_changes_sign():
    pid = PID(PIDGains(deadband=0.0), 1e-3, 50.0)
    for _ in range(50):
        pid.step(Desired(2 * COUNT), Measurement(0.0, 0.0))  # stuck short of the target: winds up
    assert pid.integral.value > 0.1
    pid.step(Desired(2 * COUNT), Measurement(3 * COUNT, 0.0))    # broke away and passed it
    assert pid.integral.value == 0.0
    plain = PID(PIDGains(deadband=0.0, reset_on_crossing=False), 1e-3, 50.0)
    for _ in range(50):
        plain.step(Desired(2 * COUNT), Measurement(0.0, 0.0))
    plain.step(Desired(2 * COUNT), Measurement(3 * COUNT, 0.0))
    assert plain.integral.value > 0.1


def test_two_mass_holds_the_true_position_within_one_and_a_half_counts_through_the_belt():
    """
    20 moves, 10 um to 20 mm both ways, on the paper's rig (motor -> belt -> carriage).

    Every reading of each last second within 1 count, and the true carriage within 1.5 counts of
    the target.
    """
    from stickslip_ros.tools import control_study as study
    rig = RigConfig().with_changes(study.RIGS['belt drive'])
    ctrl = ControllerConfig().with_changes({**study.SETTINGS['belt drive'], 'mode': 'two_mass'})
    steps = study.moves(20)
    refs, ends = study.move_schedule(steps, ctrl)
    run = simulate(rig, ctrl, ends[-1] + 1e-9, refs)
    res = study.judge(run.t, run.position, steps, [r[0] for r in refs], [r[1] for r in refs], ends)
    assert all(r.ok for r in res), [round(r.worst, 1) for r in res]
    true = study.judge(
        run.t, run.true_position, steps, [r[0] for r in refs], [r[1] for r in refs], ends
    )
    assert max(r.worst for r in true) < 1.5
    assert np.abs(run.effort).max() <= ctrl.effort_limit


def test_two_mass_tracks_a_fast_move_on_a_stiff_belt_without_lag():
    """
    A 20 mm move at 50 mm/s, a 0.34 kg drive on a 187 kN/m belt, two_mass given the true model.

    With the model exact the feed-forward carries the move, so the carriage keeps within a few
    counts of the profile. The drive speed observer once read the
    belt's pull with the carriage a sample late, k v dt = 9 N here: the drive speed came out
    25 mm/s fast and the carriage 150 counts behind, still 40 off in the judged second.
    """
    from stickslip_ros.tools import control_study as study
    from stickslip_ros.tools.report import BELT_TRUTH
    rig = RigConfig().with_changes({
        **study.RIGS['belt drive'], 'carriage.mass': 2.58, 'drive.mass': 0.342,
        'drive.damping': 1.71, 'belt.stiffness': 1.87e5, 'belt.damping': 132.0,
        'friction.coulomb': 6.17, 'friction.static': 7.56, 'friction.viscous': 2.46})
    ctrl = ControllerConfig().with_changes({
        **study.SETTINGS['belt drive'], 'mode': 'two_mass',
        **{name: true(rig) for name, _, true in BELT_TRUTH}})
    refs, ends = study.move_schedule([0.02], ctrl)
    run = simulate(rig, ctrl, ends[-1] + 1e-9, refs)
    cruise = np.abs(np.gradient(run.desired, run.t) - ctrl.trajectory.max_velocity) < 1e-6
    assert cruise.sum() > 200
    # within the few counts one endgame correction closes (2 counts median, 6 worst here)
    assert np.abs(run.desired - run.true_position)[cruise].max() < 10 * COUNT
    last = run.t > ends[-1] - 1.0
    assert np.abs(run.true_position[last] - refs[0][1]).max() < 1.5 * COUNT


def test_two_mass_breaks_a_heavy_carriage_away_after_its_contact_rang():
    """
    An 18.6 kg carriage on a 9.6 kN/m belt (Fs 13.4 N), two_mass with the true model and gains.

    Each correction's start winds the belt to half the break-away force at once; the carriage
    rings on its contact at ~200 Hz and the accelerometer reads a few 0.1 m/s^2, two samples
    of which once counted as a break-away. The break-away force was learned from each: down
    to 5.7 N, below which wind_max no correction reached the break-away. Seeds 0-2 ended the
    30 um move 6 counts off that way; a break-away now counts once the readings saw its step.
    """
    from stickslip_ros.control.commissioning import Drive, two_mass_settings
    from stickslip_ros.tools import control_study as study
    from stickslip_ros.tools.report import BELT_TRUTH
    rig = RigConfig().with_changes({
        **study.RIGS['belt drive'], 'carriage.mass': 18.62, 'drive.mass': 2.548,
        'drive.damping': 12.74, 'belt.stiffness': 9630.0, 'belt.damping': 80.46,
        'friction.coulomb': 9.309, 'friction.static': 13.38, 'friction.stribeck_velocity': 1.62e-3,
        'friction.viscous': 7.63, 'friction.sigma0': 3.49e7, 'friction.sigma1': 5099.0,
        'limits.max_effort': 120.0, 'sensor.drive_resolution': 1.5e-6, 'sim.seed': 1})
    model = {name: true(rig) for name, _, true in BELT_TRUTH}
    s = rig.sensor
    model.update(two_mass_settings(Drive(
        model['mass'], model['two_mass.drive_mass'], model['belt.stiffness'],
        model['friction.coulomb'], model['friction.static'], s.position_resolution,
        s.acceleration_noise, rig.limits.max_effort, rig.dt)))
    ctrl = ControllerConfig().with_changes({
        **study.SETTINGS['belt drive'], 'mode': 'two_mass', 'friction.model': 'stribeck', **model,
        'effort_limit': rig.limits.max_effort})
    learned = []
    refs, ends = study.move_schedule([1e-5, -3e-5], ctrl)
    run = simulate(rig, ctrl, ends[-1] + 1e-9, refs,
                   on_step=lambda i, c: learned.append(float(c.two_mass.breakaway)))
    for (_, x), t1 in zip(refs, ends):
        last = (run.t > t1 - 1.0) & (run.t <= t1)
        assert np.abs(run.true_position[last] - x).max() < 1.5 * COUNT
    assert min(learned) > rig.friction.static / ctrl.two_mass.wind_max


def test_two_mass_corrects_only_with_every_reading():
    """
    A carriage stuck 2 counts short.

    With every reading the endgame winds the belt toward break-away; with a reading missing
    (Measurement.complete false) it starts no correction and holds zero tension.
    """
    from stickslip_ros.control.two_mass import MOVE
    from stickslip_ros.tools import control_study as study
    cfg = ControllerConfig().with_changes({**study.SETTINGS['belt drive'], 'mode': 'two_mass'})
    peak = {}
    for complete in (True, False):
        c = Controller(cfg)
        c.set_reference(0.0)
        stuck = Measurement(-2 * COUNT, 0.0, 0.0, 0.0, -2 * COUNT, complete=complete)
        tensions = []
        for _ in range(100):
            c.step(stuck)
            if int(c.two_mass.state) != MOVE:
                tensions.append(float(c.two_mass.tension))
        peak[complete] = max(tensions)
    # wound toward the target (+)
    assert peak[True] >= cfg.two_mass.wind_start * cfg.friction.static
    assert peak[False] == 0.0
