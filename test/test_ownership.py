"""
One commander per actuator (issue 37).

A second publisher on ``effort_command`` beside a controller: the rig applies zero force and
names both on ``diagnostics`` until one remains, then the controller's loop goes on. A second
controller beside one that holds the actuator stays silent and names the holder, and takes the
actuator by itself once the holder has gone. In one process, lockstep: the outcome is the same on
any machine. The real-time and two-process trials (random start order and timing) are
``bench/ownership_trials.py``'s, in doc/results.md.
"""

import time

import numpy as np
from std_msgs.msg import Float64

from stickslip_ros.model.safety import ERROR, WARN
from stickslip_ros.ros.controller_node import ControllerNode
from stickslip_ros.ros.identification_node import IdentificationNode
from stickslip_ros.testing.harness import Harness, overrides

COUNT = 5e-6 * (1 + 1e-9)   # m, the carriage transducer's resolution (and float rounding)
RIG = {'drive.mode': 'force'}
SMC = {'mode': 'smc'}


def errors(rec, *words) -> list[str]:
    """Return the rig's ERROR messages that have every one of ``words``."""
    return [s.message for d in rec.diagnostics for s in d.status
            if s.level == bytes([ERROR]) and s.name.startswith('rig')
            and all(w in s.message for w in words)]


def test_a_second_publisher_zeroes_the_force_is_named_and_the_loop_resumes_when_it_goes():
    with Harness(rig=RIG, controller=SMC) as h:
        h.reference(0.5e-3)
        h.run(1.5)
        stood = h.record().position[-1]
        assert abs(stood - 0.5e-3) <= COUNT
        n = len(h.record().t)
        h.effort(30.0)             # a stray commander: 30 N would push the carriage off at once
        h.reference(1.5e-3)        # and the controller wants to move meanwhile
        h.run(1.0)
        h.spin_until(lambda: h.rig.ownership)   # the graph's names, at the rig's low rate
        h.run(0.2)
        rec = h.record()
        assert np.all(np.abs(rec.position[n:] - stood) <= COUNT)
        first = n + int(np.argmax(rec.t[n:] > rec.t[n]))   # after the first stray command
        assert np.all(rec.effort[first + 1:] == 0.0)
        assert errors(rec, '/controller', '/harness_probe'), [
            s.message for d in rec.diagnostics for s in d.status]
        # the stray goes: one commander again, and the controller's move goes on
        h.effort(None)
        h.spin_until(lambda: h.rig.commanders() == 1)
        h.run(2.0)
        h.spin_until(lambda: not h.rig.ownership)
        rec = h.record()
        assert np.all(np.abs(rec.position[-300:] - 1.5e-3) <= COUNT)


def test_a_second_controller_stays_silent_names_the_holder_and_takes_over_when_it_goes():
    with Harness(rig=RIG, controller=SMC) as h:
        first = h.controller
        h.reference(0.5e-3)
        h.run(1.0)
        second = ControllerNode(
            context=h.context,
            parameter_overrides=overrides({**SMC, 'use_sim_time': True}),
            cli_args=['--ros-args', '-r', '__node:=controller_b', '-r', 'reference:=reference_b'],
        )
        h.add(second)   # destroyed with the harness: no publisher left for the next test
        level, why = second.conditions['actuator']   # at once: it looks when it is ready
        assert level == ERROR
        assert '/controller ' in why and '/controller_b' in why, why
        # enabled again (a handover coming back): a WARN while the holder may still be going
        assert h.set_parameters('controller_b', {'enabled': False})[0].successful
        assert 'actuator' not in second.conditions
        assert h.set_parameters('controller_b', {'enabled': True})[0].successful
        assert second.conditions['actuator'][0] == WARN
        h.spin_until(lambda: second.conditions['actuator'][0] == ERROR)
        target_b = h.probe.create_publisher(type(h.probe.reference_pub.msg_type()),
                                            'reference_b', 10)
        h.spin_until(lambda: target_b.get_subscription_count() > 0)
        target_b.publish(type(h.probe.reference_pub.msg_type())(data=-0.5e-3))
        h.spin_until(lambda: second.reference == -0.5e-3)
        h.run(1.0)
        assert second.commands_sent == 0 and h.rig.commanders() == 1 and not h.rig.ownership
        assert abs(h.record().position[-1] - 0.5e-3) <= COUNT   # the holder's target
        # the holder stops: the second takes the actuator by itself and moves to its target
        h.stop(first)
        h.controller = second
        h.spin_until(lambda: second.effort_pub is not None)
        h.spin_until(lambda: h.rig.commanders() == 1)
        h.run(2.0)
        rec = h.record()
        assert second.commands_sent > 1500
        assert np.all(np.abs(rec.position[-300:] + 0.5e-3) <= COUNT)
        assert 'actuator' not in second.conditions


def test_a_controller_listens_for_its_grace_then_commands_zero_until_a_look_finds_it_alone():
    """
    The actuator is taken ``claim_grace`` after the rig is found; no force goes out before a look.

    Another process's publisher shows only once discovery has matched it: a controller that took
    the actuator at once, or moved at once, could fight one it has not seen yet.
    """
    grace = 0.5   # s of wall time
    made = []

    def controller(context, parameter_overrides):   # the harness's own would not listen
        made.append(ControllerNode(context=context, parameter_overrides=overrides(
            {**SMC, 'use_sim_time': True, 'claim_grace': grace})))
        return made[0]
    with Harness(rig=RIG, nodes=[controller]) as h:
        c = made[0]
        born = time.monotonic()   # the rig is in this process: found at the controller's birth
        sent = []   # (confirmed, force N) of every command
        publish = c._publish_effort

        def logged(effort, answer=None):
            if c.effort_pub is not None:
                sent.append((c.confirmed, effort))
            publish(effort, answer)
        c._publish_effort = logged
        h.spin_until(lambda: h.probe.reference_pub.get_subscription_count() > 0)
        h.probe.reference_pub.publish(Float64(data=0.5e-3))
        h.spin_until(lambda: c.effort_pub is not None)
        assert time.monotonic() - born >= grace
        assert c.reference == 0.5e-3   # it had the target meanwhile
        h.run(0.05)   # samples before the first look since taking it
        h.spin_until(lambda: c.confirmed)
        h.run(1.5)
        assert any(not confirmed for confirmed, _ in sent)
        assert all(u == 0.0 for confirmed, u in sent if not confirmed)
        assert np.all(np.abs(h.record().position[-300:] - 0.5e-3) <= COUNT)


def test_a_controller_that_took_the_actuator_in_the_same_instant_as_another_gives_way():
    """
    Another publisher before its first look: it gives its own up, names it, takes it when free.

    Two processes that take the actuator in the same instant both give way before any force,
    each listens again for a random share of its grace, and the first to take it holds it.
    """
    made = []

    def controller(context, parameter_overrides):
        made.append(ControllerNode(context=context, parameter_overrides=overrides(
            {**SMC, 'use_sim_time': True, 'claim_grace': 0.5})))
        return made[0]
    with Harness(rig=RIG, nodes=[controller]) as h:
        c = made[0]
        h.spin_until(lambda: h.probe.reference_pub.get_subscription_count() > 0)
        h.probe.reference_pub.publish(Float64(data=0.5e-3))
        h.spin_until(lambda: c.effort_pub is not None)
        h.effort(0.0)   # another commander, before the controller's first look since it took
        h.spin_until(lambda: c.effort_pub is None)
        level, why = c.conditions['actuator']
        assert level == ERROR and '/harness_probe' in why, why
        h.run(0.5)   # the other commands; the controller stays silent
        assert c.commands_sent == 0 and c.effort_pub is None
        h.effort(None)   # the other goes: the controller takes the actuator again, and moves
        h.spin_until(lambda: c.confirmed)
        h.run(1.5)
        assert np.all(np.abs(h.record().position[-300:] - 0.5e-3) <= COUNT)


def test_a_mode_that_does_not_fit_the_rig_is_refused_and_a_rig_changed_under_it_holds():
    """
    two_mass on a carriage actuator is refused with the reason; a rig changed under a law holds.

    active_damping, running on the carriage actuator, holds with zero force (ERROR) once the rig's
    actuator is changed to the drive under it, and runs again once it is changed back; smc on a
    velocity-source drive holds.
    """
    with Harness(rig=RIG, controller={'mode': 'active_damping'}) as h:
        c = h.controller
        h.run(0.2)
        h.spin_until(lambda: c.rig_plant == ('carriage', 'force'))
        refused = h.set_parameters('controller', {'mode': 'two_mass'})[0]
        assert not refused.successful and 'actuator drive' in refused.reason, refused.reason
        assert c.params.config.mode == 'active_damping'
        h.drive_velocity(2e-3)    # active damping acts while the drive moves
        h.run(0.5)
        assert np.any(h.record().effort != 0.0)
        assert h.set_parameters('rig', {'actuator': 'drive'})[0].successful
        h.spin_until(lambda: c.mismatch != '')
        n = len(h.record().t)
        h.run(0.5)
        rec = h.record()
        assert np.all(rec.drive_effort[n + 1:] == 0.0) and np.all(rec.command[-400:] == 0.0)
        assert any(s.level == bytes([ERROR]) and 'active_damping' in s.message
                   and 'holding' in s.message for d in rec.diagnostics for s in d.status)
        assert h.set_parameters('rig', {'actuator': 'carriage'})[0].successful
        h.spin_until(lambda: c.mismatch == '')
        h.run(0.5)
        assert np.any(h.record().command[-400:] != 0.0)
        assert h.set_parameters('controller', {'mode': 'smc'})[0].successful
        assert h.set_parameters('rig', {'actuator': 'drive', 'drive.mode': 'velocity'})[0]\
            .successful
        h.spin_until(lambda: 'velocity-source' in c.mismatch)


def test_the_identification_takes_the_actuator_by_handover_and_the_controller_takes_it_back():
    """
    target_node: the controller gives its publisher up, the identification takes the actuator.

    One commander all along (the rig never sees two, no ERROR of it); the experiments' forces
    reach the plant; once the identification has gone and the controller is enabled again, it
    takes the actuator back by itself.
    """
    def identification(context, parameter_overrides):
        return IdentificationNode(context=context, parameter_overrides=parameter_overrides
                                  + overrides({'target_node': 'controller',
                                               'fit_transients': False}))
    with Harness(controller=SMC, nodes=[identification]) as h:   # the drive a speed source
        ident, c = h.nodes[-1], h.controller
        h.run(0.2)
        ok, why = ident.start()
        assert ok, why
        h.spin_until(lambda: ident.state == 'running' or ident.state == 'failed')
        assert ident.state == 'running', ident.message
        assert c.effort_pub is None and not c.params.config.enabled
        n = len(h.record().t)
        h.run(3.0)
        rec = h.record()
        assert h.rig.commanders() == 1 and not h.rig.ownership
        assert np.any(rec.effort[n:] != 0.0)          # the experiments drive the carriage
        assert not errors(rec, 'effort_command')
        h.stop(ident)
        assert h.set_parameters('controller', {'enabled': True})[0].successful
        h.spin_until(lambda: c.effort_pub is not None)
        h.run(0.5)
        assert c.commands_sent > 0 and h.rig.commanders() == 1
