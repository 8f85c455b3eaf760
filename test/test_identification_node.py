"""
identification_node on the lockstep rig.

The experiments through the topics, the parameter file, the bag of the run identified offline to
the same values, and the controller it hands over to.
"""

import math

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from stickslip_ros import param_file
from stickslip_ros.bag.reader import read_bag
from stickslip_ros.bag.writer import BagWriter
from stickslip_ros.control.controller import ControllerConfig
from stickslip_ros.rig.config import RigConfig
from stickslip_ros.ros.bag_recorder import BagRecorder
from stickslip_ros.ros.identification_node import IdentificationNode
from stickslip_ros.testing.harness import Harness, overrides
from stickslip_ros.tools import control_study as study
from stickslip_ros.tools import identify as cli

TRUTH = RigConfig()


def run_until_finished(h, node, limit=120.0):
    while node.state not in ('done', 'failed'):
        h.run(0.2)
        assert h.time < limit, f'identification still {node.state} at {h.time:.1f} s'


@pytest.fixture(scope='module')
def identified(tmp_path_factory):
    """One identification run in the harness, recorded; the node's result, its file and the bag."""
    tmp = tmp_path_factory.mktemp('ident')
    out, bag = tmp / 'identified.yaml', tmp / 'run'

    def ident(context, parameter_overrides):
        return IdentificationNode(
            context=context,
            parameter_overrides=parameter_overrides
            + overrides({'autostart': True, 'output': str(out)}),
        )

    def recorder(context, parameter_overrides):
        return BagRecorder(context=context, parameter_overrides=parameter_overrides + overrides(
            {'output': str(bag), 'topics': ['/joint_states', '/acceleration', '/reference_state',
                                            '/effort_command', '/drive_velocity']}))
    with Harness(nodes=[recorder, ident]) as h:
        rec_node, node = h.nodes
        h.spin_until(lambda: {'/joint_states', '/acceleration'} <= set(rec_node.types))
        run_until_finished(h, node)
        assert node.state == 'done', node.message

        def reports():
            return [s for a in h.probe.diagnostics for s in a.status if s.name == 'identification']
        # the outcome
        h.spin_until(lambda: reports() and reports()[-1].message.startswith('identified'))
        diag = reports()
    return node.result, out, bag, tmp, diag


def test_identified_parameters_are_the_rigs_within_tolerance(identified):
    result, out, _, _, diag = identified
    got = param_file.read(out, 'controller')
    truth = {'mass': TRUTH.carriage.mass, 'friction.coulomb': TRUTH.friction.coulomb,
             'friction.static': TRUTH.friction.static, 'friction.viscous': TRUTH.friction.viscous}
    for name, true in truth.items():   # 3 %, with the noise and 5 um quantisation on
        assert got[name] == pytest.approx(true, rel=0.03), name
    assert got['friction.sigma0'] == pytest.approx(TRUTH.friction.sigma0, rel=0.25)
    # vs: the data hold no steady sliding where the curve falls, so only a bound, and it is one
    assert (
        result.stribeck_bound
        and got['friction.stribeck_velocity'] > TRUTH.friction.stribeck_velocity
    )
    # progress and outcome were on diagnostics
    phases = {kv.value for s in diag for kv in s.values if kv.key == 'phase'}
    assert {'breakaway', 'presliding', 'staircase', 'mass'} <= phases
    assert diag[-1].level == b'\x00' and 'identified' in diag[-1].message


def test_the_parameter_file_loads_into_the_controller(identified):
    _, out, _, _, _ = identified
    cfg = ControllerConfig().with_changes(param_file.read(out, 'controller'))
    assert cfg.friction.coulomb == param_file.read(out, 'controller')['friction.coulomb']


def test_stickslip_identify_on_the_bag_gives_the_online_result(identified, capsys):
    online, _, bag, tmp, _ = identified
    out, png = tmp / 'offline.yaml', tmp / 'fit.png'
    assert cli.main([str(bag), '-o', str(out), '--plot', str(png), '-q']) == 0
    offline, errors = param_file.read(out, 'controller'), online.uncertainties()
    for name, value in online.parameters().items():
        if isinstance(value, float):
            err = errors.get(name, math.nan)
            tol = err if np.isfinite(err) else 1e-3 * abs(value)
            assert offline[name] == pytest.approx(value, abs=tol), name
    assert png.stat().st_size > 10000


def test_stickslip_identify_exit_codes(identified, tmp_path, capsys):
    _, _, bag, _, _ = identified
    assert cli.main([str(bag), '--acceleration', '/nope', '-q', '-o', str(tmp_path / 'x.yaml'),
                     '--plot', '']) == cli.EXIT_MISSING_TOPIC
    assert '/nope' in capsys.readouterr().err
    # the first 3 s only: break-away and pre-sliding, no speed steps
    short = tmp_path / 'short'
    data = read_bag(bag)
    c, d = data.joint('carriage'), data.joint('drive')
    acc = data.scalars['/acceleration']
    w = BagWriter(short)
    try:
        w.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        w.add_topic('/acceleration', 'std_msgs/msg/Float64')
        for k in np.flatnonzero(c.t < c.t[0] + 3.0):
            msg = JointState(
                name=['carriage', 'drive'],
                position=[c.position[k], d.position[k]],
                velocity=[c.velocity[k], d.velocity[k]],
                effort=[c.effort[k], d.effort[k]],
            )
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(
                int(round(c.stamp[k] * 1e9)), 10**9
            )
            w.write(
                '/acceleration',
                int(c.t[k] * 1e9) - 1,
                serialize_message(Float64(data=float(acc.at(c.t[k])))),
            )
            w.write('/joint_states', int(c.t[k] * 1e9), serialize_message(msg))
    finally:
        w.close()
    assert (
        cli.main([str(short), '-q', '-o', str(tmp_path / 'y.yaml'), '--plot', ''])
        == cli.EXIT_EXCITATION
    )
    assert 'inertia' in capsys.readouterr().err
    corrupt = tmp_path / 'corrupt'
    corrupt.mkdir()
    (corrupt / 'metadata.yaml').write_text('rosbag2_bagfile_information: [not, a, bag')
    assert (
        cli.main([str(corrupt), '-q', '-o', str(tmp_path / 'z.yaml'), '--plot', ''])
        == cli.EXIT_CORRUPT
    )


def test_pid_ff_with_the_identified_parameters_meets_the_spec_the_true_ones_meet(identified):
    result, _, _, _, _ = identified
    moves = study.moves(10)
    ok_true, worst_true = study.monte_carlo(
        {'mode': 'pid_ff'}, machines=1, spread=0.0, steps=moves
    )
    ok_id, worst_id = study.monte_carlo(
        {'mode': 'pid_ff', **result.parameters()}, machines=1, spread=0.0, steps=moves
    )
    assert ok_true.all(), worst_true          # every move ends and stays within 1 count
    assert ok_id.all(), worst_id
