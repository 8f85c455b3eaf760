"""
Setpoints as ROS users send them: a streamed ``reference``, ``joint_trajectory`` points, sim time.

- A target re-sent (``ros2 topic pub`` repeats at 1 Hz, setpoint streams at 10-100 Hz) changes
  nothing in any mode: the same trajectory, bit for bit, as when sent once. Before, every message
  re-planned the move and put two_mass's endgame back to the start: a 0.5 mm move through the belt
  ended 2 counts off with the target re-sent every 10 ms.
- ``joint_trajectory`` points are interpolated as joint_trajectory_controller does (linear, cubic
  with velocities, quintic with accelerations), followed, and the last one held; a trajectory that
  does not fit is refused whole with the reason, and the carriage holds.
- A controller started on wall time beside a lockstep rig follows the rig's ``/clock`` and says so
  in one line (it answered no sample before, and the rig waited on it).
"""

import math

import numpy as np
import pytest
from conftest import (
    BELT_CONTROLLER, BELT_RIG, CONFIG, StderrLog, commanding, node_process, stop, user_node
)
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from stickslip_ros.control.closed_loop import simulate
from stickslip_ros.control.controller import ControllerConfig
from stickslip_ros.control.trajectory import Desired, Points, PointTrajectory, TrajectoryLimits
from stickslip_ros.model.sensors import COUNT
from stickslip_ros.rig.config import RigConfig
from stickslip_ros.ros.common import RELIABLE, SAMPLES
from stickslip_ros.testing.harness import Harness, isolated, trajectory_message
from stickslip_ros.tools.control_study import RIGS, SETTINGS, move_duration

DT = 1e-3
# three points for the carriage: up, further up, back (m); velocities at the points (m/s)
THREE = [(0.4, 3e-4, 1.5e-3), (0.8, 8e-4, 0.0), (1.2, 5e-4, 0.0)]


def follow(points: Points, start: Desired = Desired(), seconds: float = 1.5):
    """Desired states (samples, 3) of ``points`` followed from ``start``, one row per sample."""
    path = PointTrajectory(points, start, DT)
    rows = [path.step() for _ in range(int(round(seconds / DT)))]
    return path, np.array([(d.position, d.velocity, d.acceleration) for d in rows])


@pytest.mark.parametrize('kind', ['linear', 'cubic', 'quintic'])
def test_points_are_interpolated_as_joint_trajectory_controller_does(kind):
    """
    Each point is passed at its time with what it gives; the pieces between are the spline.

    Linear: the slope between the points. Cubic: position and velocity at each point, continuous.
    Quintic: acceleration too. The first piece starts from the desired state of the moment; the
    last point is held.
    """
    t = np.array([0.2, 0.5, 0.9])
    p = np.array([1e-3, 2.5e-3, 2e-3])
    v = np.array([5e-3, -1e-3, 0.0]) if kind != 'linear' else None
    a = np.array([0.02, -0.01, 0.0]) if kind == 'quintic' else None
    start = Desired(2e-4, 1e-3, 0.01)
    path, d = follow(Points(t, p, v, a), start)
    at = np.round(t / DT).astype(int) - 1          # row k is the state at (k + 1) dt
    assert np.allclose(d[at, 0], p, atol=1e-12, rtol=0)
    assert path.target == p[-1] and np.all(d[at[-1]:] == [p[-1], 0.0, 0.0])   # held
    if kind == 'linear':
        knots = np.concatenate(([0.0], t)), np.concatenate(([start.position], p))
        slope = np.diff(knots[1]) / np.diff(knots[0])
        assert np.allclose(d[at - 1, 1], slope, rtol=1e-9)   # the velocity of each piece
        assert np.all(d[:, 2] == 0.0)
        return
    assert np.allclose(d[at, 1], v, atol=1e-9, rtol=0)
    # the velocity continuous across the points: no change between samples beyond the acceleration
    moving = d[:at[-1] + 1]
    assert np.all(np.abs(np.diff(moving[:, 1])) <= np.abs(moving[:, 2]).max() * DT * 1.01)
    if kind == 'quintic':
        assert np.allclose(d[at, 2], a, atol=1e-6, rtol=0)
        # from the acceleration of the moment (extrapolated back to the start from two samples)
        assert 2 * d[0, 2] - d[1, 2] == pytest.approx(start.acceleration, abs=1e-4)


def test_a_path_that_leaves_the_limits_between_points_is_refused():
    """
    Every point within the travel, but the cubic through them overshoots: refused, as too fast.

    The check is on the path's extrema, not on the points alone.
    """
    limits = TrajectoryLimits(position_max=1e-3)
    overshoot = Points(np.array([0.5, 1.0]), np.array([1e-3, 0.0]), np.array([5e-3, 0.0]))
    assert overshoot.refuses(limits) == ''
    why = PointTrajectory(overshoot, Desired(), DT).refuses(limits)
    assert 'outside the travel' in why and 'between point 0 and point 1' in why, why
    fast = Points(np.array([0.01]), np.array([1e-3]))           # 0.1 m/s, linear
    assert 'trajectory.max_velocity' in PointTrajectory(fast, Desired(), DT).refuses(limits)
    jerk = Points(np.array([0.05]), np.array([5e-4]), np.array([0.0]))   # cubic, 1.2 m/s^2 peak
    assert 'trajectory.max_acceleration' in PointTrajectory(jerk, Desired(), DT).refuses(limits)
    fine = Points(np.array([0.5, 1.0]), np.array([8e-4, 2e-4]), np.array([1e-3, 0.0]))
    assert PointTrajectory(fine, Desired(), DT).refuses(limits) == ''


MODES = [('carriage', m) for m in ('pid', 'pid_ff', 'adaptive_ff', 'smc', 'active_damping',
                                   'idle')] + [('belt drive', 'two_mass')]


@pytest.mark.parametrize('rig, mode', MODES)
def test_a_resent_target_changes_nothing_in_any_mode(rig, mode):
    """
    A target re-sent every sample (within half a count) gives the loop of one sent once.

    Bit for bit; a changed target still re-plans at once from the desired state.
    """
    cfg = RigConfig().with_changes(RIGS[rig])
    ctrl = ControllerConfig().with_changes({**SETTINGS[rig], 'mode': mode})
    once = simulate(cfg, ctrl, 1.0, [(0.05, 5e-4)])
    jitter = np.random.default_rng(1).uniform(-1, 1, 950) * ctrl.trajectory.same_target
    streamed = simulate(cfg, ctrl, 1.0, [(0.05, 5e-4)] + [
        (0.05 + (k + 1) * DT, 5e-4 + jitter[k]) for k in range(950)])
    assert np.array_equal(once.position, streamed.position)
    assert np.array_equal(once.effort, streamed.effort)
    changed = simulate(cfg, ctrl, 1.0, [(0.05, 5e-4), (0.06, 5e-4 + 2 * COUNT)])
    assert changed.desired[-1] == 5e-4 + 2 * COUNT
    steps = np.abs(np.diff(changed.desired))
    assert steps.max() < 0.5 * DT   # continuous in position through the re-plan (speed < 0.05 m/s)


class Streamer(Node):
    """Re-sends ``target`` on ``reference`` at ``rate`` Hz of its clock (sim time here)."""

    def __init__(self, rate: float, **kwargs):
        super().__init__('streamer', **kwargs)
        self.pub = self.create_publisher(Float64, 'reference', 10)
        self.target: float | None = None
        self.sent = 0
        self.create_timer(1.0 / rate, self._tick)

    def _tick(self) -> None:
        if self.target is not None:
            self.pub.publish(Float64(data=self.target))
            self.sent += 1


@pytest.mark.parametrize('rate', [1.0, 10.0, 100.0])
def test_a_target_streamed_at_any_rate_is_one_move_through_the_belt(rate):
    """
    The paper's rig in lockstep: a streamed target ends within 1 count, as one sent once.

    config/*_belt.yaml (two_mass): a 0.5 mm then a 3.5 mm move, the target re-sent at ``rate`` Hz
    of rig time meanwhile; each judged over its last second. At 100 Hz it had ended 2 counts off.
    """
    made = []

    def streamer(**kwargs):
        made.append(Streamer(rate, **kwargs))
        return made[-1]
    with isolated(), Harness(rig=BELT_RIG, controller=BELT_CONTROLLER, nodes=[streamer]) as h:
        h.run(0.05)
        worst, heard = [], h.controller.references
        for x in (5e-4, 4e-3):
            h.reference(x)
            made[0].target = x
            h.run(move_duration(x, ControllerConfig()))
            rec = h.record()
            worst.append(np.abs(rec.position[rec.t > h.time - 1.0] - x).max() / COUNT)
        sent = made[0].sent
        heard = h.controller.references - heard
    assert max(worst) <= 1.0 + 1e-6, worst
    assert sent >= int(rate * 3.0) and heard >= sent, (sent, heard)   # the stream really came


def test_a_joint_trajectory_through_the_belt_ends_within_a_count():
    """two_mass follows three timed points on the paper's rig; its endgame takes the last one."""
    with isolated(), Harness(rig=BELT_RIG, controller=BELT_CONTROLLER) as h:
        h.run(0.05)
        assert h.joint_trajectory(THREE) == ''
        h.run(2.7)
        rec = h.record()
    assert np.abs(rec.position[rec.t > rec.t[-1] - 1.0] - THREE[-1][1]).max() <= COUNT * (1 + 1e-6)
    assert rec.desired.max() == pytest.approx(THREE[1][1], abs=1e-9)   # it went by the points


def point(t, *values, fields=('positions', 'velocities', 'accelerations')):
    """Return a JointTrajectoryPoint at ``t`` s with the given lists."""
    p = JointTrajectoryPoint(**dict(zip(fields, values)))
    p.time_from_start.sec, p.time_from_start.nanosec = divmod(int(round(t * 1e9)), 10**9)
    return p


def message(points, joints=('carriage',)):
    return JointTrajectory(joint_names=list(joints), points=list(points))


def bad_trajectories():
    """Yield (what, message, a word the reason must have): every rule broken once."""
    nan, inf = math.nan, math.inf
    behind = message([point(0.5, [1e-3])])
    behind.header.stamp.sec = 1   # stamped at rig time 1 s, ends at 1.5 s: before the run's 2 s
    yield 'unknown joint', message([point(0.5, [1e-3])], ['drive']), 'joint'
    yield 'two joints', message([point(0.5, [1e-3, 0.0])], ['carriage', 'drive']), 'joint'
    yield 'reversed times', message([point(0.5, [1e-3]), point(0.3, [2e-3])]), 'not increasing'
    yield 'equal times', message([point(0.5, [1e-3]), point(0.5, [2e-3])]), 'not increasing'
    yield 'NaN position', message([point(0.5, [nan])]), 'non-finite'
    yield 'inf position', message([point(0.5, [inf])]), 'non-finite'
    yield 'NaN velocity', message([point(0.5, [1e-3], [nan])]), 'non-finite'
    yield 'beyond travel', message([point(10.0, [0.5])]), 'travel'
    yield 'empty', message([]), 'no points'
    many = message([point(1.0 + 1e-3 * k, [1e-3]) for k in range(10**4)])
    yield '10^4 points', many, 'max_points'
    yield 'no positions', message([point(0.5, [])]), 'positions'
    yield 'accelerations alone', message([point(0.5, [1e-3], [], [0.0])]), 'without velocities'
    yield 'moving at the end', message([point(0.5, [1e-3], [1e-3])]), 'at rest'
    yield 'too fast', message([point(0.01, [2e-3])]), 'max_velocity'
    yield 'in the past', behind, 'ended'


def test_bad_trajectories_are_refused_whole_and_the_carriage_holds():
    """
    Each bad trajectory is refused with its reason on ``diagnostics``; the carriage holds.

    The node stays up, the carriage where it stood, and a good trajectory afterwards is followed.
    """
    smc = {**SETTINGS['carriage'], 'mode': 'smc'}
    with isolated(), Harness(rig=RIGS['carriage'], controller=smc) as h:
        h.reference(1e-3)
        h.run(2.0)
        reasons = {}
        for what, msg, word in bad_trajectories():
            reasons[what] = (h.joint_trajectory(msg), word)
            h.run(0.01)
        h.run(0.5)
        held = h.record()
        assert h.joint_trajectory([(0.5, 1.5e-3)]) == ''   # still listening, and moving on
        h.run(1.5)
        rec = h.record()
    for what, (why, word) in reasons.items():
        assert word in why, (what, why)
    diagnosed = {s.message for d in held.diagnostics for s in d.status if s.name == 'controller'}
    assert all(any(why in m for m in diagnosed) for why, _ in reasons.values())
    after = held.t > 2.05
    assert np.abs(held.position[after] - 1e-3).max() <= COUNT * (1 + 1e-6)
    assert np.abs(rec.position[rec.t > rec.t[-1] - 0.5] - 1.5e-3).max() <= COUNT * (1 + 1e-6)


def joint_states_log(node, samples):
    node.create_subscription(
        JointState, 'joint_states',
        lambda m: samples.append((m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec,
                                  m.position[0])), SAMPLES)


def test_a_joint_trajectory_through_two_processes_in_lockstep():
    """
    Three points through rig_node and controller_node: RMS error under 2 counts, 1 at the end.

    The default files (carriage actuator, smc), in lockstep. The error is the controller's desired
    position (``reference_state``) less the reading of the same sample, paired by stamp.
    """
    procs = [node_process('rig_node', CONFIG / 'rig.yaml', 'lockstep:=true'),
             node_process('controller_node', CONFIG / 'controller.yaml', 'use_sim_time:=true')]
    samples, desired, commands = [], {}, []
    try:
        with user_node(procs, lambda: (len(samples), len(commands))) as (user, spin_until):
            joint_states_log(user, samples)
            user.create_subscription(
                JointState, 'reference_state',
                lambda m: desired.__setitem__(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec,
                                              m.position[0]), SAMPLES)
            user.create_subscription(Float64, 'effort_command', commands.append, SAMPLES)
            pub = user.create_publisher(JointTrajectory, 'joint_trajectory', RELIABLE)
            controller_commands = commanding(user)
            spin_until(lambda: controller_commands() and pub.get_subscription_count() > 0)
            answered = len(commands)
            spin_until(lambda: len(commands) > answered + 200)
            t0 = samples[-1][0]
            pub.publish(trajectory_message(THREE))
            spin_until(lambda: samples[-1][0] > t0 + 2.7)
    finally:
        codes = stop(procs)
    assert codes == [0, 0], [p.stderr.read() for p in procs]
    t, x = np.array(samples).T
    moving = (t > t0) & (t <= t0 + THREE[-1][0] + 0.01)
    paired = np.array([desired[s] - xs for s, xs in zip(t[moving], x[moving]) if s in desired])
    assert paired.size > 1100   # the error of (nearly) every sample of the motion
    assert np.sqrt(np.mean(paired ** 2)) < 2 * COUNT, np.sqrt(np.mean(paired ** 2)) / COUNT
    assert np.ptp(paired) > 0 and max(desired.values()) == pytest.approx(THREE[1][1], abs=1e-9)
    end = x[t > t0 + 1.7]
    assert end.size > 900 and np.abs(end - THREE[-1][1]).max() <= COUNT * (1 + 1e-6)


def test_a_controller_on_wall_time_beside_a_lockstep_rig_follows_its_clock(tmp_path):
    """
    A controller started without use_sim_time beside a lockstep rig says so and closes the loop.

    One line says it follows the rig's /clock, and a 0.5 mm move ends within a count. The recorder
    on wall time says in one line that its bag's times will not be the rig's.
    """
    # a rig that runs free before its commander comes
    procs = [node_process('rig_node', CONFIG / 'rig.yaml', 'lockstep:=true',
                          'lockstep_start:=free')]
    samples, logs = [], []
    try:
        with user_node(procs, lambda: (len(samples), [str(g) for g in logs])) as (
                user, spin_until):
            joint_states_log(user, samples)
            ref = user.create_publisher(Float64, 'reference', RELIABLE)
            controller_commands = commanding(user)
            spin_until(lambda: len(samples) > 500)   # the rig runs free: nobody commands it yet
            procs += [node_process('controller_node', CONFIG / 'controller.yaml'),
                      node_process('bag_recorder', 'output:=' + str(tmp_path / 'bag'))]
            log, rec_log = logs[:] = StderrLog(procs[1]), StderrLog(procs[2])
            spin_until(lambda: log.has('follows /clock') and rec_log.has('wall time'))
            spin_until(lambda: ref.get_subscription_count() == 2)   # the controller's, the bag's
            spin_until(controller_commands)
            t0 = samples[-1][0]
            ref.publish(Float64(data=5e-4))
            spin_until(lambda: samples[-1][0] > t0 + 2.0)
    finally:
        codes = stop(procs)
    assert codes == [0, 0, 0], [str(log), str(rec_log)]
    followed = [line for line in log.lines if 'follows /clock' in line]
    assert len(followed) == 1 and 'use_sim_time:=true' in followed[0], followed
    assert not log.has('no joint_states for')   # no false alarm while it waited or switched
    t, x = np.array(samples).T
    assert np.abs(x[t > t0 + 1.0] - 5e-4).max() <= COUNT * (1 + 1e-6)
    assert np.all(np.diff(t[t > t0]) == pytest.approx(DT))   # answered sample by sample


def test_an_ideal_accelerometer_is_no_fault_while_the_carriage_stands():
    """
    A benchmark rig's accelerometer (no noise) reads exactly 0 while the carriage sticks: no WARN.

    So two_mass keeps its endgame (it makes no correction on an incomplete measurement). The
    controller had reported 'acceleration frozen' after 50 samples of every stand.
    """
    with isolated(), Harness(rig={**BELT_RIG, 'sensor.acceleration_noise': 0.0},
                             controller=BELT_CONTROLLER) as h:
        h.run(1.0)
        h.reference(5e-4)
        h.run(1.6)
        rec = h.record()
    alarms = {s.message for d in rec.diagnostics for s in d.status
              if s.name == 'controller' and 'acceleration' in s.message}
    assert not alarms, alarms
    assert np.abs(rec.position[rec.t > rec.t[-1] - 1.0] - 5e-4).max() <= COUNT * (1 + 1e-6)
