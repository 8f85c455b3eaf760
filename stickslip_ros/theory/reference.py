"""
Event-driven reference simulation of the paper's eq. (1), independent of the theory.

The carriage sticks while the spring and belt damping ask less than the static
friction Fo; it slides under kinetic friction ``F - c2 x'`` until its speed
returns to zero. Slips are integrated by scipy's ``solve_ivp`` with a
terminal event at x' = 0, sticks are exact (the spring loads linearly). This
is what the closed-form results of :mod:`theory` are checked against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq


@dataclass(frozen=True)
class Eq1:
    """Parameters of eq. (1), SI: m kg, k N/m, c1 and c2 N s/m, Fo and F in N."""

    mass: float
    stiffness: float
    c1: float
    static: float     # Fo
    kinetic: float    # F, the constant part of kinetic friction
    c2: float = 0.0   # slope of the falling kinetic friction

    def accel(self, t, x, w, v):
        """Carriage acceleration while sliding, m/s^2 (drive at x0 + v t, x0 = 0)."""
        return (
            self.stiffness * (v * t - x) + self.c1 * (v - w) - (self.kinetic - self.c2 * w)
        ) / self.mass


@dataclass
class Trajectory:
    t: np.ndarray         # s
    x: np.ndarray         # carriage position, m
    w: np.ndarray         # carriage speed, m/s
    slip_starts: np.ndarray   # break-away times, s


def simulate(
    p: Eq1, v: float, t_end: float, dt_out: float = 1e-4, rtol: float = 1e-10
) -> Trajectory:
    """
    Stick-slip motion at drive speed v (m/s) until t_end (s).

    From rest, with the spring relaxed.
    """
    ts, xs, ws, starts = [np.array([0.0])], [np.array([0.0])], [np.array([0.0])], []
    t, x = 0.0, 0.0
    while t < t_end:
        # stick: spring + belt damping force k (v t - x) + c1 v rises to Fo
        t_break = max(t, x / v + (p.static - p.c1 * v) / (p.stiffness * v))
        if t_break >= t_end:
            break
        grid = np.arange(t + dt_out, t_break, dt_out)
        ts.append(grid), xs.append(np.full(grid.size, x)), ws.append(np.zeros(grid.size))
        starts.append(t_break)

        def stop(tt, y):
            return y[1]
        stop.terminal, stop.direction = True, -1.0
        # start just after break-away so the terminal event does not fire at w = 0
        a0 = (p.static - p.kinetic) / p.mass
        eps = 1e-9
        sol = solve_ivp(
            lambda tt, y: [y[1], p.accel(tt, y[0], y[1], v)],
            (t_break + eps, t_end),
            [x + 0.5 * a0 * eps * eps, a0 * eps],
            events=stop,
            rtol=rtol,
            atol=[1e-15, 1e-13],
            dense_output=True,
            method='DOP853',
        )
        t_stop = sol.t[-1]
        grid = np.arange(t_break + eps, t_stop, dt_out)
        y = sol.sol(grid)
        ts.append(grid), xs.append(y[0]), ws.append(np.maximum(y[1], 0.0))
        t, x = t_stop, float(sol.y[0, -1])
        if sol.status == 0:   # reached t_end still sliding
            break
    return Trajectory(np.concatenate(ts), np.concatenate(xs), np.concatenate(ws), np.array(starts))


def first_minimum_speed(p: Eq1, v: float) -> float:
    """
    Carriage speed (m/s) at the first velocity minimum after break-away.

    Negative or zero means the carriage sticks again: stick-slip. The slip
    equation is integrated through x' = 0 (no stick) to find the minimum.
    """
    a0 = (p.static - p.kinetic) / p.mass
    t_b = (p.static - p.c1 * v) / (p.stiffness * v)
    omega = math.sqrt(p.stiffness / p.mass)

    def minimum(tt, y):
        return p.accel(tt, y[0], y[1], v)
    minimum.terminal, minimum.direction = True, 1.0
    sol = solve_ivp(lambda tt, y: [y[1], p.accel(tt, y[0], y[1], v)], (t_b, t_b + 40.0 / omega),
                    [0.0, 0.0], events=minimum, rtol=1e-11, atol=[1e-16, 1e-14], method='DOP853',
                    first_step=min(1e-6, 0.01 / omega))
    if a0 <= 0 or not sol.t_events[0].size:
        return v   # no overshoot at all: sliding is continuous
    return float(sol.y_events[0][0][1])


def onset_velocity(p: Eq1) -> float:
    """
    Highest drive speed (m/s) at which eq. (1) stick-slips.

    By root-finding on the simulation.
    """
    scale = (p.static - p.kinetic) / math.sqrt(p.stiffness * p.mass)
    return brentq(
        lambda v: first_minimum_speed(p, v), scale * 1e-3, scale * 1e2, xtol=1e-12, rtol=1e-10
    )
