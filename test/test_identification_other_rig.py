"""
The identification on a rig that is not the default one, through the nodes in lockstep.

rig_node and identification_node in the launch-free harness (one process, their topics, sim
time), the belt's stiffness and damping given to the identification as known, as a lab gives
its data sheet. Population rig 12 of ``identification_study``: 5.5 kg on a 169 kN/m belt, Fc 8.9
N, Fs 11.5 N, vs 0.49 mm/s, 29 N s/m of viscous friction (the default: 5 kg, 20 kN/m, 8, 10 N,
0.2 mm/s, 3 N s/m).
"""

import math

from stickslip_ros.identification.result import Identification
from stickslip_ros.ros.identification_node import IdentificationNode
from stickslip_ros.testing.harness import Harness, overrides
from stickslip_ros.tools import identification_study as study

# parameter: tolerance (relative), issue 19's
TOLERANCES = {'mass': 0.03, 'friction.coulomb': 0.03, 'friction.static': 0.03,
              'friction.viscous': 0.03, 'friction.sigma0': 0.25, 'friction.sigma1': 0.30}


def test_a_non_default_rig_is_identified_within_tolerance_through_the_nodes(tmp_path):
    changes = study.draw_population(20)[12]
    truth = study.truth(changes, 1)
    belt = {'belt.stiffness': truth.belt.stiffness, 'belt.damping': truth.belt.damping}

    def ident(context, parameter_overrides):
        return IdentificationNode(context=context, parameter_overrides=parameter_overrides
                                  + overrides({'autostart': True, **belt,
                                               'output': str(tmp_path / 'identified.yaml')}))
    with Harness(rig={**changes, 'sim.seed': 1}, nodes=[ident], timeout=300.0) as h:
        node = h.nodes[0]
        while node.state not in ('fitting', 'done', 'failed') and h.time < 120.0:
            h.run(2.0)
        assert h.time < 60.0                      # under a minute of rig time
        h.spin_until(lambda: node.state in ('done', 'failed'))   # the fit: no rig time passes
        assert node.state == 'done', node.message
        result: Identification = node.result
    got = result.parameters()
    flat = {k: v for k, v, _ in study.iter_specs(truth)}
    source = {key: src for key, src, _ in study.CHECKED}   # the rig parameter of each
    errors = {key: got[key] / flat[source[key]] - 1.0 for key in TOLERANCES}
    assert all(abs(errors[k]) <= tol for k, tol in TOLERANCES.items()), errors
    vs = got['friction.stribeck_velocity'] / truth.friction.stribeck_velocity - 1.0
    se = result.uncertainties()['friction.stribeck_velocity'] / truth.friction.stribeck_velocity
    if result.stribeck_bound:   # an upper bound, and an honest one
        assert vs > 0 and math.isnan(se)
    elif 'friction.stribeck_velocity' in result.unresolved():   # said to be loose, and it is
        assert abs(vs) <= 3 * se, (vs, se)
    else:
        assert abs(vs) <= 0.15, vs
    assert (tmp_path / 'identified.yaml').exists()
