"""
Commissioning the paper's own rig through the motor alone, with nothing hand-tuned.

Identify the two-mass drive, derive the two_mass settings, position within one count.

The ROS-free pieces first (the ring fit, the choice of experiments, the suite's stops), then two
rigs no other test uses through the suite and its estimators, then the whole flow through the
nodes in lockstep: rig_node on config/rig_belt.yaml with a soft belt and a light drive,
identification_node writing the file (a bag recorded beside it), controller_node on
config/controller_belt.yaml and that file alone moving the carriage, and stickslip-identify giving
the same model from the bag.
"""

import math

import numpy as np
import pytest
from conftest import BELT_RIG, CONFIG
from scipy.signal import lfilter

from stickslip_ros import param_file
from stickslip_ros.bag.reader import read_bag
from stickslip_ros.control.commissioning import two_mass_concerns
from stickslip_ros.identification.data import Knowns
from stickslip_ros.identification.experiments import ExperimentParams
from stickslip_ros.identification.motor_detection import identify_motor
from stickslip_ros.identification.motor_suite import MotorSuite, simulate_motor_suite
from stickslip_ros.identification.rig_facts import RigFacts, choose_set
from stickslip_ros.identification.two_mass_fit import (
    ReadingNoise,
    _position_filter,
    drive_resonance,
)
from stickslip_ros.model.measurement import Measurement
from stickslip_ros.model.sensors import COUNT, quantise
from stickslip_ros.rig.config import RigConfig
from stickslip_ros.rig.sim import SimRig
from stickslip_ros.ros.bag_recorder import BagRecorder
from stickslip_ros.ros.identification_node import IdentificationNode
from stickslip_ros.testing.harness import Harness, isolated, overrides
from stickslip_ros.tools import identify as cli

DT = 1e-3


def knowns(rig: RigConfig) -> Knowns:
    s = rig.sensor
    return Knowns(resolution=s.position_resolution, drive_resolution=s.drive_resolution,
                  position_noise=s.position_noise)


def truth(rig: RigConfig) -> dict:
    """Return the identified values' truths, by the parameter file's names."""
    f = rig.friction
    return {'mass': rig.carriage.mass + rig.drive.mass, 'two_mass.drive_mass': rig.drive.mass,
            'belt.stiffness': rig.belt.stiffness, 'friction.coulomb': f.coulomb,
            'friction.static': f.static}


def test_the_ring_on_the_belt_gives_the_drive_mass_stiffness_and_damping():
    """md, k, c1 + bd from the encoder of a drive ringing under random steps: 100 counts."""
    md, c, k = 0.8, 40.0, 3e4
    steps = np.sign(np.sin(np.cumsum(np.random.default_rng(4).uniform(0.02, 0.2, 3000))))
    u = np.concatenate([np.zeros(50), 1.5 * steps])
    b, a = _position_filter(k, c, md, DT)
    y = quantise(lfilter(b, a, u) + np.random.default_rng(5).normal(0, 1e-6, u.size), COUNT)
    ring = drive_resonance(u, y, DT, ReadingNoise.of(COUNT, COUNT, 1e-6, 0.01))
    pairs = ((ring.drive_mass, md, 'drive_mass'), (ring.belt_stiffness, k, 'belt_stiffness'),
             (ring.damping, c, 'damping'))
    for got, true, name in pairs:
        assert got == pytest.approx(true, rel=0.01), name
        assert abs(got - true) < 4 * ring.stderr[name], name
    assert ring.counts > 15


@pytest.mark.parametrize('actuator, mode, wanted, chosen', [
    ('carriage', 'velocity', 'auto', 'carriage'),
    ('drive', 'force', 'auto', 'motor'),
    ('drive', 'force', 'motor', 'motor'),
    ('drive', 'velocity', 'auto', 'speed source'),
    ('carriage', 'force', 'auto', 'nothing drives'),
    ('carriage', 'velocity', 'motor', 'needs the motor'),
    ('drive', 'force', 'carriage', 'needs an actuator on the carriage'),
])
def test_the_experiments_are_chosen_from_the_rigs_parameters(actuator, mode, wanted, chosen):
    """Each set where the rig can take it; otherwise refused with the reason, before any force."""
    facts = RigFacts.from_parameters({'actuator': actuator, 'drive.mode': mode})
    if chosen in ('carriage', 'motor'):
        assert choose_set(wanted, facts) == chosen
    else:
        with pytest.raises(ValueError, match=chosen):
            choose_set(wanted, facts)


def test_travel_too_short_is_refused_up_front_and_the_soft_limits_at_the_first_sample():
    with pytest.raises(ValueError, match='experiment.travel'):
        MotorSuite(ExperimentParams(travel=0.03), DT)
    suite = MotorSuite(ExperimentParams(), DT, soft_limits=(-0.02, 0.2))
    cmd = suite.step(Measurement(), 0.0)
    assert cmd.effort == 0.0 and suite.aborted and 'limits.position_min/max' in suite.aborted


def test_a_motor_too_weak_to_break_the_carriage_away_stops_with_zero_force_naming_the_limit():
    rig = RigConfig().with_changes({**BELT_RIG, 'limits.max_effort': 6.0})   # Fs is 10 N
    data, end, suite = simulate_motor_suite(rig)
    assert "limits.max_effort = 6 N" in end
    assert np.abs(data.drive_effort).max() <= 6.0 and data.t[-1] < 2.5   # within the ramp
    assert suite.step(Measurement(), 6.0).effort == 0.0                 # and from now on


def test_a_slip_under_the_resonance_excitation_halves_it_and_says_so():
    """The carriage reading jolted by 3 counts in the excitation: the suite lowers it, goes on."""
    rig = RigConfig().with_changes(BELT_RIG)
    sim, suite = SimRig(rig), MotorSuite(ExperimentParams(), DT, knowns(rig), 50.0)
    jolted, k, cmd = False, 0, None
    while not suite.done and suite.phase != 'mass':
        sim.command(cmd.effort if cmd else 0.0, k * DT)
        s = sim.step(0.0, k * DT)
        meas = s.measurement()
        if suite.phase == 'resonance' and not jolted and sim.applied != 0.0:
            jolted = True
            meas = Measurement(meas.position + 3 * COUNT, meas.velocity, meas.acceleration,
                               meas.drive_velocity, meas.drive_position)
        cmd = suite.step(meas, s.drive_effort)
        k += 1
    assert jolted and not suite.aborted
    assert any('slipped under the resonance excitation' in n for n in suite.notes)
    halved = 0.075 * min(suite.breakaway.values())   # half the default share of 0.15
    assert suite.sized['resonance_amplitude'] == pytest.approx(halved)
    assert suite.resonance is not None


# two rigs of the population no other test uses: a soft belt under a heavy carriage with
# a ringing drive, and a stiff belt whose stretch under Fs spans about one count of a coarse
# encoder (the ring does not resolve it: the model comes from the sliding data) under a light
# carriage whose viscous friction outweighs the drive's damping four times
RIGS = {
    'soft, heavy': {'carriage.mass': 14.0, 'drive.mass': 2.2, 'drive.damping': 11.0,
                    'belt.stiffness': 6000.0, 'belt.damping': 0.19 * math.sqrt(6000.0 * 14.0),
                    'friction.coulomb': 15.0, 'friction.static': 19.0,
                    'friction.stribeck_velocity': 4e-4, 'friction.viscous': 6.0,
                    'friction.sigma0': 5.6e7, 'friction.sigma1': 0.2 * math.sqrt(5.6e7 * 14.0),
                    'sensor.drive_resolution': 4e-6, 'limits.max_effort': 120.0},
    'stiff, coarse encoder': {'carriage.mass': 2.4, 'drive.mass': 0.8, 'drive.damping': 4.0,
                              'belt.stiffness': 1.6e5,
                              'belt.damping': 0.19 * math.sqrt(1.6e5 * 2.4),
                              'friction.coulomb': 4.0, 'friction.static': 5.5,
                              'friction.stribeck_velocity': 2e-4, 'friction.viscous': 16.0,
                              'friction.sigma0': 1.5e7,
                              'friction.sigma1': 0.2 * math.sqrt(1.5e7 * 2.4),
                              'sensor.drive_resolution': 1.6e-5, 'limits.max_effort': 120.0},
    # a 12 N stiction drop on a light carriage: its slip through the belt alone reaches 60 mm/s
    # (dF / sqrt(k m)), and the inertia run had tripped max_speed (100 mm/s) in its break-away
    # and in the carriage sticking again under the drive's swing
    'light carriage, large drop': {'carriage.mass': 2.0, 'drive.mass': 0.47,
                                   'drive.damping': 2.35, 'belt.stiffness': 1.76e4,
                                   'belt.damping': 0.19 * math.sqrt(1.76e4 * 2.0),
                                   'friction.coulomb': 21.0, 'friction.static': 32.0,
                                   'friction.stribeck_velocity': 3e-4, 'friction.viscous': 3.2,
                                   'friction.sigma0': 7.8e7,
                                   'friction.sigma1': 0.2 * math.sqrt(7.8e7 * 2.0),
                                   'sensor.drive_resolution': 7.4e-6, 'limits.max_effort': 120.0},
}


@pytest.mark.parametrize('name', list(RIGS))
def test_rigs_no_other_test_uses_are_identified_through_the_motor(name):
    """
    The masses, k, Fc and Fs within 3 %, each within two of the errors it states.

    (The issue's honesty goal: with sigma2 fitted from a fixed start it had stood at its bound,
    and on the stiff rig k came out 1.8 %, 2.9 of its errors, off.)
    """
    rig = RigConfig().with_changes({**BELT_RIG, **RIGS[name], 'sim.seed': 7})
    data, end, suite = simulate_motor_suite(rig, ExperimentParams(max_effort=100.0))
    assert end == 'done'
    result = identify_motor(data, knowns(rig), rig.limits.max_effort)
    got, err = result.parameters(), result.uncertainties()
    for key, value in truth(rig).items():
        assert abs(got[key] / value - 1) <= 0.03, (key, got[key], value)
        assert abs(got[key] - value) <= 2 * err[key], (key, got[key], value, err[key])
    assert abs(result.carriage_mass / rig.carriage.mass - 1) <= 0.03
    assert (result.ring is None) == (name == 'stiff, coarse encoder')
    assert data.t[-1] < 60.0   # rig time


def test_the_staircase_hands_over_to_the_rest_with_the_belt_slack():
    """
    A 2.1 kg carriage behind a 2.6 kg drive on a 6.9 kN/m belt (Fc 16.9, Fs 21.2 N).

    The cascade ends each staircase by bringing the carriage to a stand, its endgame correcting
    the last counts; the rest that follows lets the motor go. It once cut a correction short
    with the belt wound to 20 N, which flung the carriage past max_speed as the motor let go
    (the suite stopped). The belt's pull where a staircase hands over: a fraction of Fc.
    """
    rig = RigConfig().with_changes({
        **BELT_RIG, 'carriage.mass': 2.07, 'drive.mass': 2.57, 'drive.damping': 12.9,
        'belt.stiffness': 6862.0, 'belt.damping': 22.6, 'friction.coulomb': 16.9,
        'friction.static': 21.16, 'friction.stribeck_velocity': 1.67e-3,
        'friction.viscous': 2.57, 'friction.sigma0': 6.34e7, 'friction.sigma1': 2290.0,
        'limits.max_effort': 120.0, 'sensor.drive_resolution': 2e-5, 'sim.seed': 0})
    sim = SimRig(rig)
    suite = MotorSuite(ExperimentParams(max_effort=100.0), DT, knowns(rig), 120.0)
    phase, handovers, k = 'idle', [], 0
    while not suite.done:   # as simulate_motor_suite, in lockstep
        sample = sim.step(0.0, k * DT)
        command = suite.step(sample.measurement(), sample.drive_effort)
        if phase == 'staircase' and command.phase != 'staircase':
            handovers.append(abs(rig.belt.stiffness * (sample.drive_position - sample.position)))
        phase = command.phase
        k += 1
        sim.command(command.effort, k * DT)
    assert suite.aborted is None
    assert len(handovers) == 2 and max(handovers) < 0.3 * rig.friction.coulomb, handovers


def test_commissioning_rules_say_where_two_mass_cannot_serve():
    assert two_mass_concerns(6.0, 1.0, 2e4, 10.0, 1.6, 60.0, 50.0, DT) == []
    weak = two_mass_concerns(6.0, 1.0, 2e4, 10.0, 1.6, 60.0, 20.0, DT)
    assert len(weak) == 1 and 'motor limit 20 N' in weak[0]
    assert any('drive_mass' in c for c in two_mass_concerns(6.0, 7.0, 2e4, 10.0, 1.6, 60.0, 50.0,
                                                            DT))


SOFT = {'belt.stiffness': 8000.0, 'belt.damping': 0.19 * math.sqrt(8000.0 * 5.0),
        'drive.mass': 0.4, 'drive.damping': 2.0, 'sim.seed': 3}


def test_the_papers_rig_is_commissioned_through_the_nodes(tmp_path):
    """
    A soft belt and a light drive: identified through the motor, positioned with that file alone.

    config/rig_belt.yaml changed, config/controller_belt.yaml with the identified file.

    0.5 mm and 3.5 mm moves within 1 count over their last second; the identification under a
    minute of rig time; the bag of the run identified offline to the same model.
    """
    rig = {**BELT_RIG, **SOFT}
    out, bag = tmp_path / 'identified.yaml', tmp_path / 'run'

    def ident(context, parameter_overrides):
        return IdentificationNode(context=context, parameter_overrides=parameter_overrides
                                  + overrides({'autostart': True, 'output': str(out)}))

    def recorder(context, parameter_overrides):
        return BagRecorder(context=context, parameter_overrides=parameter_overrides
                           + overrides({'output': str(bag)}))
    with isolated(), Harness(rig=rig, nodes=[ident, recorder]) as h:
        node = h.nodes[0]
        while node.state not in ('done', 'failed') and h.time < 120.0:
            h.run(2.0)
        assert node.state == 'done', node.message
        assert node.which == 'motor'
        result = node.result
    assert h.time < 60.0
    config = RigConfig().with_changes(rig)
    got, err = result.parameters(), result.uncertainties()
    for key, value in truth(config).items():
        assert abs(got[key] / value - 1) <= 0.03, (key, got[key], value)
    written = param_file.read(out, 'controller')
    assert written['belt.stiffness'] == pytest.approx(got['belt.stiffness'])
    assert {'two_mass.inner_bandwidth', 'two_mass.breakaway_acceleration', 'effort_limit'} <= set(
        written)
    # the controller from the shipped belt file and the identified file, nothing else
    controller = {**param_file.read(CONFIG / 'controller_belt.yaml', 'controller'), **written}
    with isolated(), Harness(rig=rig, controller=controller) as h:
        h.run(0.05)
        worst = []
        for x in (5e-4, 4e-3):
            h.reference(x)
            h.run(1.7)
            rec = h.record()
            worst.append(np.abs(rec.position[rec.t > h.time - 1.0] - x).max() / COUNT)
        warned = [s.message for d in rec.diagnostics for s in d.status
                  if s.name == 'controller' and 'two_mass:' in s.message]
    assert max(worst) <= 1.0 + 1e-6, worst
    assert not warned, warned   # the rules serve this machine: nothing said at start
    # the bag of the run, identified offline, gives the same model
    offline = tmp_path / 'offline.yaml'
    assert cli.main([str(bag), '-o', str(offline), '--plot', '', '-q',
                     '--effort-limit', str(config.limits.max_effort)]) == 0
    again = param_file.read(offline, 'controller')
    for key in ('mass', 'two_mass.drive_mass', 'belt.stiffness', 'friction.coulomb',
                'friction.static'):
        assert abs(again[key] - got[key]) <= 0.5 * err[key], key
    assert read_bag(bag).counts['/joint_states'] > 40000


def test_a_rig_in_real_time_is_answered_for_as_long_as_a_fit_runs():
    """
    The suite's hold for a fit: fixed, then waited (lockstep), or on until the fit is done.

    A rig in real time waits for nobody: the hold goes on, sample by sample, while the fit runs.
    """
    import threading
    from stickslip_ros.identification.motor_suite import _Background
    suite = MotorSuite(ExperimentParams(), 1e-3)
    release = threading.Event()
    suite.wait_for_fits = False
    fit = _Background(release.wait)
    hold = suite._while_fitting(fit, 0.01)
    for _ in range(500):   # 10 held samples, and on while it runs (StopIteration: it stopped)
        next(hold)
    release.set()
    fit.result()
    assert len(list(hold)) <= 1   # and ends once the fit is done
    suite.wait_for_fits = True   # lockstep: the 10 samples of the hold, then the fit waited for
    assert len(list(suite._while_fitting(_Background(lambda: None), 0.01))) == 10


def test_the_commissioning_rules_give_the_paper_rig_its_hand_written_settings():
    """
    On the default belt rig the rules give config/controller_belt.yaml's two_mass settings.

    And a large break-away force gets a wind that reaches it within WIND_TIME at the wind rate.
    """
    from stickslip_ros.control.commissioning import WIND_TIME, Drive, two_mass_settings
    from stickslip_ros.control.controller import ControllerConfig
    belt = ControllerConfig().with_changes(param_file.read(CONFIG / 'controller_belt.yaml',
                                                           'controller')).two_mass
    rig = RigConfig().with_changes(BELT_RIG)
    drive = Drive(rig.carriage.mass + rig.drive.mass, rig.drive.mass, rig.belt.stiffness,
                  rig.friction.coulomb, rig.friction.static, COUNT, 0.01, 50.0, DT)
    got = two_mass_settings(drive)
    for name, value in got.items():
        hand = getattr(belt, name.removeprefix('two_mass.'))
        assert value == pytest.approx(hand, rel=0.03), (name, value, hand)
    heavy = two_mass_settings(Drive(3.8, 1.3, 2e4, 12.5, 17.6, COUNT, 0.01, 120.0, DT))
    wind = (1.0 - heavy['two_mass.wind_start']) * 17.6 / belt.wind_rate
    assert wind == pytest.approx(WIND_TIME)
