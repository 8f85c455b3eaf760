"""
Trajectories pinned bit for bit.

A lockstep stick-slip run, closed-loop moves, the experiment suite.

``python test/pins.py`` writes ``test/data/pins.npz`` from the code as it is;
``test_pins.py`` checks that the code still gives exactly those numbers. A
refactoring that is meant to change nothing must leave them equal; a change
in the physics or a law rewrites them on purpose, in its own commit.

The numbers must be the same on every x86-64 machine: the code they come
from takes its sines, cosines and exponentials of single values from the C
library (:mod:`math`, numba's kernels), not from numpy's arrays, whose
results differ in the last bit between CPUs with AVX-512 and without.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

PINS = Path(__file__).with_name('data') / 'pins.npz'


def lockstep_stick_slip() -> dict:
    """1.5 s through the topics at half the critical speed: stick-slip on the default rig."""
    from stickslip_ros.rig.config import RigConfig
    from stickslip_ros.rig.operating_point import operating_point
    from stickslip_ros.testing.harness import Harness
    op = operating_point(RigConfig(), 0.5 * operating_point(RigConfig(), 1e-3).critical_velocity)
    with Harness() as h:
        h.drive_velocity(op.velocity)
        h.run(1.5)
        r = h.record()
    return {
        't': r.t,
        'position': r.position,
        'velocity': r.velocity,
        'acceleration': r.acceleration,
        'friction': r.friction,
        'drive_position': r.drive_position,
    }


def lockstep_move(rig: dict, controller: dict) -> dict:
    """Return a 0.5 mm move through the topics, 0.6 s, controller as given."""
    from stickslip_ros.testing.harness import Harness
    with Harness(rig=rig, controller=controller) as h:
        h.reference(5e-4)
        h.run(0.6)
        r = h.record()
    return {
        'position': r.position,
        'effort': r.effort,
        'drive_effort': r.drive_effort,
        'command': r.command,
        'desired': r.desired,
        'drive_position': r.drive_position,
    }


def core_moves() -> dict:
    """closed_loop.simulate: one machine (smc) and a batch of 4 machines (pid_ff), 0.4 s each."""
    from stickslip_ros.control.closed_loop import simulate
    from stickslip_ros.control.controller import ControllerConfig
    from stickslip_ros.rig.config import RigConfig
    one = simulate(RigConfig(), ControllerConfig(), 0.4, [(0.0, 3e-4)])
    rig = RigConfig().with_changes({'carriage.mass': np.array([4.0, 5.0, 6.0, 5.5]),
                                    'friction.coulomb': np.array([7.0, 8.0, 8.5, 9.0])})
    batch = simulate(rig, ControllerConfig().with_changes({'mode': 'pid_ff'}), 0.4, [(0.0, 2e-4)])
    return {
        'one_position': one.position,
        'one_effort': one.effort,
        'one_true': one.true_position,
        'batch_position': batch.position,
        'batch_effort': batch.effort,
        'batch_friction': batch.friction,
    }


def suite_digest() -> dict:
    """
    Return the identification suite on the simulated rig.

    A SHA-256 of every sample it records.
    """
    from stickslip_ros.identification.data import COLUMNS
    from stickslip_ros.identification.experiments import simulate_suite
    from stickslip_ros.rig.config import RigConfig
    data, end = simulate_suite(RigConfig())
    h = hashlib.sha256()
    for name in COLUMNS:
        h.update(np.ascontiguousarray(getattr(data, name), dtype=np.float64).tobytes())
    return {'suite_sha256': np.array(h.hexdigest()), 'suite_samples': np.array(len(data)),
            'suite_end': np.array(end)}


def all_pins() -> dict:
    out = {'stick_slip_' + k: v for k, v in lockstep_stick_slip().items()}
    out.update(
        {'smc_' + k: v for k, v in lockstep_move({'drive.mode': 'force'}, {'mode': 'smc'}).items()}
    )
    out.update(
        {
            'belt_' + k: v
            for k, v in lockstep_move(
                {'drive.mode': 'force', 'actuator': 'drive'},
                {'mode': 'pid_ff', 'belt_compensation': False},
            ).items()
        }
    )
    out.update(core_moves())
    out.update(suite_digest())
    return out


if __name__ == '__main__':
    PINS.parent.mkdir(exist_ok=True)
    np.savez_compressed(PINS, **all_pins())
    print(f'wrote {PINS}')
