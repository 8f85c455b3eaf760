"""The fixed-step plant against scipy's Radau and against the exact theory."""
import dataclasses as dc

import numpy as np
import pytest
from conftest import CONFIG
from scipy.integrate import solve_ivp

from stickslip_ros.model.plant import Mechanics, Plant
from stickslip_ros.model.sensors import COUNT
from stickslip_ros.rig.config import RigConfig
from stickslip_ros.rig.operating_point import operating_point
from stickslip_ros.theory import metrics


def run(mech, v, seconds, effort=0.0):
    p = Plant(mech, 1e-3)   # the default sub-step
    n = int(round(seconds / 1e-3))
    out = np.empty((n + 1, 2))
    out[0] = 0.0
    for i in range(n):
        p.step(effort, v)
        out[i + 1] = p.state.x, p.state.v
    return np.arange(n + 1) * 1e-3, out[:, 0], out[:, 1]


def crossings(t, v, level):
    i = np.flatnonzero((v[:-1] < level) & (v[1:] >= level))
    return t[i] + (level - v[i]) / (v[i + 1] - v[i]) * (t[i + 1] - t[i])


def test_lugre_stick_slip_converges_to_radau():
    mech = Mechanics()
    v = 0.5 * operating_point(RigConfig(), 1e-3).critical_velocity
    t_end = 1.2
    ref = solve_ivp(
        Plant(mech).rhs,
        (0, t_end),
        [0, 0, 0, 0, 0],
        method='Radau',
        rtol=1e-10,
        atol=[1e-13, 1e-12, 1e-16, 1e-13, 1e-13],
        args=(0.0, v),
        dense_output=True,
        max_step=2e-4,
    )
    tt = np.arange(0, t_end, 1e-6)
    vr = ref.sol(tt)[1]
    period_ref = np.diff(crossings(tt, vr, 0.5 * v))[1:].mean()
    peak_ref = vr[tt > 0.3].max()
    t, _, vs = run(mech, v, t_end)
    period = np.diff(crossings(t, vs, 0.5 * v))[1:].mean()
    assert period == pytest.approx(period_ref, rel=0.005)
    assert vs[t > 0.3].max() == pytest.approx(peak_ref, rel=0.005)


def test_coulomb_stiction_plant_reproduces_exact_jump():
    cfg = RigConfig()
    mech = dc.replace(cfg.mechanics(), friction=dc.replace(cfg.friction, model='coulomb'))
    op = operating_point(dc.replace(cfg, friction=mech.friction), 0.002)
    t, x, v = run(mech, 0.002, 3.0)
    st = metrics.stick_slip_stats(t, x, v, 0.002)
    assert st.cycles >= 15
    assert st.jump == pytest.approx(op.jump, rel=0.005)


def test_batch_matches_single_machines():
    masses = np.array([4.0, 5.0, 6.5])
    base = Mechanics()
    batch = dc.replace(base, carriage=dc.replace(base.carriage, mass=masses))
    p = Plant(batch)
    for _ in range(400):
        p.step(0.0, 0.002)
    for i, m in enumerate(masses):
        q = Plant(dc.replace(base, carriage=dc.replace(base.carriage, mass=float(m))))
        for _ in range(400):
            q.step(0.0, 0.002)
        assert p.state.x[i] == pytest.approx(q.state.x, rel=1e-9, abs=1e-15)
        assert p.state.v[i] == pytest.approx(q.state.v, rel=1e-9, abs=1e-15)


def test_a_run_of_samples_is_the_steps_one_by_one_for_one_machine_and_a_batch():
    # a break-away ramp on the carriage actuator with the drive creeping: stick, slip and stick
    # again, so every branch of the kernel is met; one force for the batch, then one per machine
    ramp = np.linspace(0.0, 14.0, 700)
    masses = np.array([3.0, 5.0, 9.0])
    base = Mechanics(actuator='carriage')
    for mech, effort in ((base, ramp),
                         (dc.replace(base, carriage=dc.replace(base.carriage, mass=masses)), ramp),
                         (dc.replace(base, carriage=dc.replace(base.carriage, mass=masses)),
                          ramp[:, None] * np.array([0.8, 1.0, 1.2]))):
        stepped, whole = Plant(mech), Plant(mech)
        for p in (stepped, whole):
            p.reset(1e-3, stretch=2e-5)
        states = [stepped.step(u, 1e-4) for u in effort]
        out = whole.run(effort, 1e-4)
        assert out.shape == (len(ramp), 8) + np.shape(mech.carriage.mass)
        for j, name in enumerate(('x', 'v', 'z', 'xd', 'vd', 'accel', 'friction', 'drive_force')):
            np.testing.assert_array_equal(out[:, j], [getattr(s, name) for s in states])
        assert np.ptp(out[:, 0]) > 10 * COUNT   # it slipped
        assert whole.state.t == pytest.approx(stepped.state.t, abs=1e-12)


def test_two_mass_servo_oscillates_at_its_mode():
    """Force mode, no friction: a motor force step rings at sqrt(k (1/m + 1/md))."""
    base = Mechanics()
    fr0 = dc.replace(base.friction, model='coulomb', coulomb=0.0, static=0.0, viscous=0.0)
    mech = dc.replace(
        base,
        friction=fr0,
        actuator='drive',
        drive=dc.replace(base.drive, mode='force', damping=0.0),
        belt=dc.replace(base.belt, damping=0.0),
    )
    p = Plant(mech, 1e-4, 1e-5)
    stretch = []
    for _ in range(5000):
        p.step(1.0)
        stretch.append(p.state.xd - p.state.x)
    s = np.array(stretch) - np.mean(stretch)
    zc = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))
    omega = 2 * np.pi / (np.diff(zc).mean() * 1e-4)
    k, m, md = base.belt.stiffness, base.carriage.mass, base.drive.mass
    assert omega == pytest.approx(np.sqrt(k * (1 / m + 1 / md)), rel=0.01)
    # centre of mass accelerates as a free body under 1 N
    com = (m * p.state.x + md * p.state.xd) / (m + md)
    assert com == pytest.approx(0.5 / (m + md) * 0.5 ** 2, rel=0.01)


def test_rigid_end_stop_holds_the_carriage():
    base = Mechanics()
    mech = dc.replace(base, carriage=dc.replace(base.carriage, travel_max=0.001))
    p = Plant(mech)
    for _ in range(2000):
        p.step(30.0)
    assert p.state.x == pytest.approx(0.001) and p.state.v == 0.0


KERNEL_CASES = '''
import dataclasses
import pathlib
import sys
import numpy as np
from stickslip_ros import param_file
from stickslip_ros.control.closed_loop import simulate
from stickslip_ros.control.controller import ControllerConfig
from stickslip_ros.model import jit
from stickslip_ros.rig.config import RigConfig
from stickslip_ros.rig.operating_point import operating_point
rig = RigConfig()
v = 0.5 * operating_point(rig, 1e-3).critical_velocity
stick_slip = simulate(rig, None, 1.5, drive_velocity=v).velocity   # LuGre autovibration
stribeck = rig.with_changes({'friction.model': 'stribeck'})
smc = ControllerConfig().with_changes({'mode': 'smc'})
move = simulate(stribeck, smc, 1.5, [(0.01, 2e-3)]).true_position   # Moreau update, closed loop
# the paper's rig: the two-mass law's endgame state machine, one machine and a batch of three
config = pathlib.Path(sys.argv[2])
belt = RigConfig().with_changes({k: v for k, v in param_file.read(config / 'rig_belt.yaml', 'rig')
                                 .items() if not k.startswith(('serial.', 'daq.'))})
two_mass = ControllerConfig().with_changes(param_file.read(config / 'controller_belt.yaml',
                                                           'controller'))
steps = [(0.0, 5e-4), (1.0, 5.2e-4)]
endgame = simulate(belt, two_mass, 2.0, steps).true_position
machines = dataclasses.replace(belt, carriage=dataclasses.replace(belt.carriage,
                                                                  mass=np.array([4.0, 5.0, 6.5])))
endgames = simulate(machines, two_mass, 2.0, steps).true_position
np.savez(sys.argv[1], compiled=jit.COMPILED, stick_slip=stick_slip, move=move, endgame=endgame,
         endgames=endgames)
'''


@pytest.mark.skipif(
    not __import__('stickslip_ros.model.jit', fromlist=['jit']).COMPILED, reason='numba not here'
)
def test_compiled_and_uncompiled_kernels_give_the_same_trajectory(tmp_path):
    import os
    import subprocess
    import sys
    runs = {}
    for name, disable in (('compiled', '0'), ('python', '1')):
        out = tmp_path / f'{name}.npz'
        subprocess.run([sys.executable, '-c', KERNEL_CASES, str(out), str(CONFIG)], check=True,
                       env={**os.environ, 'NUMBA_DISABLE_JIT': disable})
        runs[name] = np.load(out)
    assert runs['compiled']['compiled'] and not runs['python']['compiled']
    a, b = runs['compiled'], runs['python']
    # the cases do what they say
    assert np.ptp(a['stick_slip']) > 1e-3 and np.abs(a['move'][-1] - 2e-3) < 1e-5
    # to rounding: the same operations in the same order, compiled or not (libm may differ in the
    # last bit)
    assert np.abs(a['stick_slip'] - b['stick_slip']).max() <= 1e-9 * np.abs(a['stick_slip']).max()
    assert np.abs(a['move'] - b['move']).max() <= 1e-12
    # the endgame's corrections end within a count, and bit for bit alike: no libm in them
    assert np.abs(a['endgame'][-1] - 5.2e-4) <= COUNT
    assert np.abs(a['endgames'][-1] - 5.2e-4).max() <= COUNT
    for case in ('endgame', 'endgames'):
        assert np.array_equal(a[case], b[case])
