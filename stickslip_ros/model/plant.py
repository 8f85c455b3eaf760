"""The rig plant: carriage on a linear bearing, pulled through a compliant belt by a drive.

States (SI): carriage position x and speed v, LuGre bristle deflection z,
drive position xd and speed xd'. Forces on the carriage::

    m v' = k (xd - x) + c1 (xd' - v) + u_carriage - F_friction

The drive is either an ideal velocity source (``drive.mode = velocity``,
the paper's eq. 1 with x0 + v t = xd) or a mass md pushed by the motor force
(``force``, the two-mass servo)::

    md xd'' = u_drive - k (xd - x) - c1 (xd' - v) - bd xd'

The actuator force u acts on the drive or on the carriage (``actuator``).
Rigid end stops at the travel ends stop the carriage dead.

Integration: the input is held over each sample (zero-order hold, as a DAQ
card does) and the sample is cut into equal sub-steps of at most
``max_substep``. In each sub-step the belt and drive advance by semi-implicit
(symplectic) Euler, and friction is taken implicitly in the new carriage
speed. LuGre: the bristle deflection z and the carriage speed v form a linear
2x2 system once the bristle relaxation rate is frozen over the sub-step (a
predictor and a corrector at the mid-step speed) and the belt input is held;
it is solved exactly by its matrix exponential, so the stiff bristle mode
cannot ring or blow up. Static maps with stiction: the set-valued (Moreau)
update, which sticks exactly. The scheme converges to scipy's Radau (see the
tests and ``bench/``).

Every parameter may be a numpy array of per-machine values: the plant then
advances a whole batch of machines at once.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..params import check, iter_specs, param
from . import friction as fr
from .friction import FrictionParams
from .ops import ARRAY, SCALAR, backend_for

DRIVE_MODES = ('velocity', 'force')
ACTUATORS = ('drive', 'carriage')


@dataclass(frozen=True)
class CarriageParams:
    """The moving element on the linear bearing."""

    mass: float = param(5.0, 'kg', 'carriage mass m', 1e-3, 1e4)
    travel_min: float = param(-0.25, 'm', 'rigid end stop at the low end of the travel', -100.0, 100.0)
    travel_max: float = param(0.25, 'm', 'rigid end stop at the high end of the travel', -100.0, 100.0)


@dataclass(frozen=True)
class BeltParams:
    """The compliant belt between drive and carriage."""

    stiffness: float = param(2.0e4, 'N/m', 'belt stiffness k', 1.0, 1e9)
    damping: float = param(60.0, 'N s/m', 'belt damping c1', 0.0, 1e6)


@dataclass(frozen=True)
class DriveParams:
    """The DC-motor drive, seen as a translating mass at the belt."""

    mode: str = param('velocity', '', 'velocity: ideal speed source; force: motor force on the drive mass',
                      choices=DRIVE_MODES)
    mass: float = param(1.0, 'kg', 'drive mass md (motor and pulley inertia reflected to the belt)', 1e-4, 1e4)
    damping: float = param(5.0, 'N s/m', 'drive viscous damping bd (bearings, back-EMF)', 0.0, 1e6)


@dataclass(frozen=True)
class Mechanics:
    """Everything the plant needs besides time: the mechanical parameter groups and friction."""

    carriage: CarriageParams = dataclasses.field(default_factory=CarriageParams)
    belt: BeltParams = dataclasses.field(default_factory=BeltParams)
    drive: DriveParams = dataclasses.field(default_factory=DriveParams)
    friction: FrictionParams = dataclasses.field(default_factory=FrictionParams)
    actuator: str = param('carriage', '', 'where the actuator force acts', choices=ACTUATORS)

    def validate(self) -> 'Mechanics':
        check(self)
        self.friction.validate()
        if np.any(np.asarray(self.carriage.travel_min) >= np.asarray(self.carriage.travel_max)):
            raise ValueError('carriage.travel_min must be below carriage.travel_max')
        return self


@dataclass
class PlantState:
    """Instantaneous state; floats for one machine, arrays for a batch."""

    t: float = 0.0          # s
    x: object = 0.0         # carriage position, m
    v: object = 0.0         # carriage speed, m/s
    z: object = 0.0         # LuGre bristle deflection, m
    xd: object = 0.0        # drive position (belt end), m; the belt is relaxed at xd = x
    vd: object = 0.0        # drive speed, m/s
    accel: object = 0.0     # carriage acceleration over the last sub-step, m/s^2
    friction: object = 0.0  # friction force on the carriage (against +x), N
    drive_force: object = 0.0  # force the drive applies to the belt, N


class Plant:
    """Fixed-step simulation of one rig or of a batch of rigs.

    ``dt`` is the sample period in s (the rig's 1/rate_hz); each :meth:`step`
    advances one sample with the effort (N) and drive speed (m/s) held.
    """

    def __init__(self, mech: Mechanics, dt: float = 1e-3, max_substep: float = 5e-5):
        if not dt > 0 or not max_substep > 0:
            raise ValueError('dt and max_substep must be positive')
        self.dt = float(dt)
        self.set_substep(max_substep)
        self.mech = mech.validate()
        self.xp = backend_for(*(v for _, v, _ in iter_specs(mech)))
        self.state = PlantState()
        self.reset()

    @property
    def batch(self) -> bool:
        return self.xp is ARRAY

    def set_substep(self, max_substep: float) -> None:
        """Cut each sample into equal sub-steps of at most ``max_substep`` s."""
        self.n_sub = max(1, math.ceil(self.dt / max_substep - 1e-9))
        self.h = self.dt / self.n_sub

    def set_mechanics(self, mech: Mechanics) -> None:
        """Swap in new parameters between samples; the state carries over."""
        self.mech = mech.validate()

    def reset(self, x=0.0) -> None:
        """Carriage at rest at x (m), belt relaxed, bristles unloaded, t = 0."""
        zero = self._zeros()
        self.state = PlantState(t=0.0, x=zero + x, v=zero, z=zero, xd=zero + x, vd=zero,
                                accel=zero, friction=zero, drive_force=zero)

    def _zeros(self):
        if not self.batch:
            return 0.0
        shape = np.broadcast_shapes(*(np.shape(v) for _, v, _ in iter_specs(self.mech)))
        return np.zeros(shape)

    def step(self, effort=0.0, drive_velocity=0.0) -> PlantState:
        """Advance one sample with actuator force ``effort`` (N) and drive speed (m/s) held."""
        m = self.mech
        xp, h = self.xp, self.h
        f = m.friction
        mass, k, c1 = m.carriage.mass, m.belt.stiffness, m.belt.damping
        md, bd = m.drive.mass, m.drive.damping
        lo, hi = m.carriage.travel_min, m.carriage.travel_max
        u_c = effort if m.actuator == 'carriage' else 0.0
        u_d = effort if m.actuator == 'drive' else 0.0
        velocity_source = m.drive.mode == 'velocity'
        lugre = f.model == 'lugre'
        s = self.state
        x, v, z, xd, vd = s.x, s.v, s.z, s.xd, s.vd
        if velocity_source:
            vd = drive_velocity
        for _ in range(self.n_sub):
            if lugre:
                # (z, v) as a linear system with the bristle rate a frozen and the
                # belt input held over the sub-step, solved exactly (2x2 exponential)
                pull = k * (xd - x + 0.5 * h * (vd - v)) + c1 * vd   # belt force at mid-step, less its -c1 v part
                d = f.sigma1 + f.viscous + c1                     # all damping on the carriage, N s/m
                vm = v                                            # speed at which a is frozen
                for _ in range(2):   # predictor, then corrector with a at the mid-step speed
                    a = f.sigma0 * abs(vm) / fr.level(f, vm, x, xp)
                    zs = (pull + u_c) / (f.sigma0 + a * (f.viscous + c1))   # frozen equilibrium
                    e11, e12, e21, e22 = _expm2(-a, 1.0, (f.sigma1 * a - f.sigma0) / mass, -d / mass, h, xp)
                    dz, dv = z - zs, v - a * zs
                    vn = a * zs + e21 * dz + e22 * dv
                    vm = 0.5 * (v + vn)
                z = zs + e11 * dz + e12 * dv
                ff = f.sigma0 * z + f.sigma1 * (vn - a * z) + f.viscous * vn
                fb = pull - c1 * vn                     # belt force on the carriage, N
            else:
                fb = k * (xd - x) + c1 * (vd - v)      # belt force on the carriage, N
                y = mass * v / h + fb + u_c                   # friction that would stop it in this sub-step
                g = fr.level(f, v, x, xp)
                stick = abs(y) <= fr.breakaway(f, x, xp)
                sg = xp.sign(y)
                vn = xp.where(stick, 0.0 * y, sg * (abs(y) - g) / (mass / h + f.viscous))
                ff = xp.where(stick, y, sg * g + f.viscous * vn)
            accel = (vn - v) / h
            x = x + 0.5 * h * (v + vn)
            v = vn
            if velocity_source:
                xd = xd + h * vd
            else:
                vd = vd + h * (u_d - fb - bd * vd) / md
                xd = xd + h * vd
            # rigid end stops: an inelastic impact stops the carriage
            out = (x > hi) | (x < lo) if self.batch else (x > hi or x < lo)
            if (out.any() if self.batch else out):
                x = xp.minimum(xp.maximum(x, lo), hi)
                v = xp.where(out, 0.0 * v, v)
        s.t += self.dt
        s.x, s.v, s.z, s.xd, s.vd, s.accel, s.friction = x, v, z, xd, vd, accel, ff
        s.drive_force = u_d if not velocity_source else k * (xd - x) + c1 * (vd - v)
        return s

    def rhs(self, t: float, y, effort: float = 0.0, drive_velocity: float = 0.0):
        """Continuous right-hand side dy/dt of y = [x, v, z, xd, vd] (LuGre only), for solve_ivp."""
        m = self.mech
        f = m.friction
        if f.model != 'lugre':
            raise ValueError('rhs() is for the smooth LuGre model; static maps need event handling')
        x, v, z, xd, vd = y
        u_c = effort if m.actuator == 'carriage' else 0.0
        u_d = effort if m.actuator == 'drive' else 0.0
        fb = m.belt.stiffness * (xd - x) + m.belt.damping * (vd - v)
        dz = fr.lugre_rate(f, v, z, x, SCALAR)
        ff = f.sigma0 * z + f.sigma1 * dz + f.viscous * v
        if m.drive.mode == 'velocity':
            dxd, dvd = drive_velocity, 0.0
        else:
            dxd, dvd = vd, (u_d - fb - m.drive.damping * vd) / m.drive.mass
        return [v, (fb + u_c - ff) / m.carriage.mass, dz, dxd, dvd]



def _expm2(m11, m12, m21, m22, h, xp):
    """exp(M h) of the 2x2 matrix M, elementwise over a batch (Cayley-Hamilton form).

    With tau = tr(M)/2 and mu^2 = tau^2 - det(M): exp(M h) = C I + S (M - tau I),
    C = e^{tau h} cosh(mu h), S = e^{tau h} sinh(mu h)/mu (cos, sin for mu^2 < 0).
    """
    tau = 0.5 * (m11 + m22)
    half = 0.5 * (m11 - m22)
    mu2 = half * half + m12 * m21
    w = xp.sqrt(abs(mu2)) + 1e-300
    et = xp.exp(tau * h)
    # real eigenvalues: combine the exponentials so that a stiff mode cannot overflow
    ep, em = xp.exp((tau + w) * h), xp.exp((tau - w) * h)
    small = w * h < 1e-6
    c_real = 0.5 * (ep + em)
    s_real = xp.where(small, et * h, 0.5 * (ep - em) / w)
    c_osc = et * xp.cos(w * h)
    s_osc = xp.where(small, et * h, et * xp.sin(w * h) / w)
    real = mu2 >= 0.0
    c = xp.where(real, c_real, c_osc)
    s = xp.where(real, s_real, s_osc)
    return c + s * half, s * m12, s * m21, c - s * half
