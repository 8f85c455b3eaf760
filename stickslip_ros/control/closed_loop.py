"""
The closed loop without ROS: rig plant, sensors and controller, sample by sample, batch-capable.

The same timing as ``rig_node`` in lockstep: the controller answers sample k
and its force acts, held, over the period that follows. With numpy arrays in
the rig's parameters (one element per machine) a whole population of machines
runs under one controller setting at once: the Monte-Carlo studies.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..rig.config import RigConfig
from ..rig.sim import SimRig
from .controller import Controller, ControllerConfig


@dataclass
class Run:
    """Sampled record of a closed-loop run; arrays (samples,) or (samples, machines)."""

    t: np.ndarray            # s
    position: np.ndarray     # measured carriage position, m
    true_position: np.ndarray
    velocity: np.ndarray     # true carriage speed, m/s
    effort: np.ndarray       # commanded force, N
    desired: np.ndarray      # desired position, m
    friction: np.ndarray     # true friction force, N


def simulate(rig: RigConfig, ctrl: ControllerConfig | None, duration: float,
             references: list[tuple[float, float]] = (), drive_velocity: float = 0.0,
             on_step: Callable[[int, Controller], None] | None = None, delay: int = 0,
             accelerometer: bool = True) -> Run:
    """
    Run ``duration`` s; ``references`` are (time s, target m) steps of the ``reference`` topic.

    ``ctrl`` None runs the rig without control (zero force). Each command
    passes the rig's actuator guard, as in ``rig_node``. ``delay``: samples by
    which each command comes later than the one sample of lockstep;
    ``accelerometer`` False: the controller gets no acceleration reading (zero,
    and the measurement marked incomplete, as ``controller_node`` hands it on).
    """
    sim = SimRig(rig)
    controller = Controller(ctrl or ControllerConfig().with_changes({'effort_limit': 0.0}))
    n = int(round(duration / rig.dt))
    shape = (n,) + np.shape(sim.plant.state.x)
    rec = {
        k: np.empty(shape)
        for k in ('position', 'true_position', 'velocity', 'effort', 'desired', 'friction')
    }
    t = np.arange(1, n + 1) * rig.dt
    pending = sorted(references)
    sim.command(0.0, 0.0)
    sim.decide(drive_velocity, 0.0)
    late = deque([0.0] * delay)   # commands on their way to the actuator, N
    for i in range(n):
        s = sim.advance()
        while pending and pending[0][0] <= s.t + 1e-12:
            controller.set_reference(pending.pop(0)[1])
        if on_step is not None:
            on_step(i, controller)
        meas = s.measurement()
        if not accelerometer:
            meas = dataclasses.replace(meas, acceleration=0.0 * meas.acceleration, complete=False)
        out = controller.step(meas)
        late.append(out.effort)
        sim.command(late.popleft(), s.t)
        u = sim.decide(drive_velocity, s.t)
        rec['position'][i], rec['true_position'][i], rec['velocity'][i] = (
            s.position,
            s.true_position,
            s.true_velocity,
        )
        rec['effort'][i], rec['desired'][i], rec['friction'][i] = (
            u,
            out.desired.position,
            s.friction,
        )
    return Run(t, **rec)
