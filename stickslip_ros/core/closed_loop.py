"""The closed loop without ROS: rig plant, sensors and controller, sample by sample, batch-capable.

The same timing as ``rig_node`` in lockstep: the controller answers sample k
and its force acts, held, over the period that follows. With numpy arrays in
the rig's parameters (one element per machine) a whole population of machines
runs under one controller setting at once: the Monte-Carlo studies.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .controller import Controller, ControllerConfig
from .measurement import Measurement
from .plant import Plant
from .rig import RigConfig
from .sensors import Sensors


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
             on_step: Callable[[int, Controller], None] | None = None) -> Run:
    """Run ``duration`` s; ``references`` are (time s, target m) steps of the ``reference`` topic.

    ``ctrl`` None runs the rig without control (zero force).
    """
    plant = Plant(rig.mechanics(), rig.dt, rig.sim.max_substep)
    sensors = Sensors(rig.sensor, rig.dt, rig.sim.seed)
    controller = Controller(ctrl or ControllerConfig().with_changes({'effort_limit': 0.0}))
    n = int(round(duration / rig.dt))
    shape = (n,) + np.shape(plant.state.x)
    rec = {k: np.empty(shape) for k in ('position', 'true_position', 'velocity', 'effort', 'desired', 'friction')}
    t = np.arange(1, n + 1) * rig.dt
    pending = sorted(references)
    u = 0.0
    lim = rig.limits.max_effort
    for i in range(n):
        s = plant.step(u, drive_velocity)
        xm, vm, am, xdm, vdm = sensors.read(s.x, s.accel, s.xd)
        while pending and pending[0][0] <= s.t + 1e-12:
            controller.set_reference(pending.pop(0)[1])
        if on_step is not None:
            on_step(i, controller)
        vd = s.vd if rig.drive.mode == 'velocity' else vdm
        out = controller.step(Measurement(xm, vm, am, vd, xdm))
        u = np.clip(out.effort, -lim, lim)
        if not np.ndim(u):
            u = float(u)   # the scalar plant runs on plain floats
        rec['position'][i], rec['true_position'][i], rec['velocity'][i] = xm, s.x, s.v
        rec['effort'][i], rec['desired'][i], rec['friction'][i] = u, out.desired.position, s.friction
    return Run(t, **rec)
