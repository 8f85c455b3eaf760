"""
The rig plant: carriage on a linear bearing, pulled through a compliant belt by a drive.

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
2x2 system once the bristle relaxation rate is frozen over the sub-step at the
mid-step speed and the belt input is held; it is solved exactly by its matrix
exponential, so the stiff bristle mode cannot ring or blow up. The mid-step
speed comes from a predictor and a corrector in a sample's first sub-step
(the input jumps there) and after an end stop, else from the last sub-step's
acceleration: second order either way. Static maps with stiction: the
set-valued (Moreau) update, which sticks exactly. The scheme converges to
scipy's Radau (see the tests and ``bench/``).

Every parameter may be a numpy array of per-machine values: the plant then
advances a whole batch of machines at once.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..params import check, param
from .friction import FrictionParams, kinetic_from, level_factor, stribeck_curve
from .jit import direct, kernel, parallel_kernel, prange

DRIVE_MODES = ('velocity', 'force')
ACTUATORS = ('drive', 'carriage')


@dataclass(frozen=True)
class CarriageParams:
    """The moving element on the linear bearing."""

    mass: float = param(5.0, 'kg', 'carriage mass m', 1e-3, 1e4)
    travel_min: float = param(
        -0.25, 'm', 'rigid end stop at the low end of the travel', -100.0, 100.0
    )
    travel_max: float = param(
        0.25, 'm', 'rigid end stop at the high end of the travel', -100.0, 100.0
    )


@dataclass(frozen=True)
class BeltParams:
    """The compliant belt between drive and carriage."""

    stiffness: float = param(2.0e4, 'N/m', 'belt stiffness k', 1.0, 1e9)
    damping: float = param(60.0, 'N s/m', 'belt damping c1', 0.0, 1e6)


@dataclass(frozen=True)
class DriveParams:
    """The DC-motor drive, seen as a translating mass at the belt."""

    mode: str = param(
        'velocity',
        '',
        'velocity: ideal speed source; force: motor force on the drive mass',
        choices=DRIVE_MODES,
    )
    mass: float = param(
        1.0, 'kg', 'drive mass md (motor and pulley inertia reflected to the belt)', 1e-4, 1e4
    )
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
        f = self.friction
        if f.model == 'lugre' and (np.any(np.asarray(f.coulomb) <= 0)
                                   or np.any(np.asarray(f.normal_force) <= 0)):
            # the bristles relax at sigma0 |v| / g(v), and g is s Fc at speed
            raise ValueError(
                'the lugre model needs friction: friction.coulomb and friction.normal_force must '
                'be above 0 (a frictionless contact: model coulomb or stribeck)'
            )
        return self


@dataclass
class PlantState:
    """
    Instantaneous state; floats for one machine, arrays for a batch.

    A snapshot: changing it changes nothing in the plant (:meth:`Plant.reset` sets the state).
    """

    t: float = 0.0          # s
    x: object = 0.0         # carriage position, m
    v: object = 0.0         # carriage speed, m/s
    z: object = 0.0         # LuGre bristle deflection, m
    xd: object = 0.0        # drive position (belt end), m; the belt is relaxed at xd = x
    vd: object = 0.0        # drive speed, m/s
    accel: object = 0.0     # carriage acceleration over the last sub-step, m/s^2
    friction: object = 0.0  # friction force on the carriage (against +x), N
    drive_force: object = 0.0  # force the drive applies to the belt, N


# the kernel's view of the parameters and the state: one row per machine
KERNEL_PARAMS = (
    ('carriage', 'mass'),
    ('belt', 'stiffness'),
    ('belt', 'damping'),
    ('drive', 'mass'),
    ('drive', 'damping'),
    ('carriage', 'travel_min'),
    ('carriage', 'travel_max'),
    ('friction', 'coulomb'),
    ('friction', 'static'),
    ('friction', 'stribeck_velocity'),
    ('friction', 'stribeck_exponent'),
    ('friction', 'viscous'),
    ('friction', 'sigma0'),
    ('friction', 'sigma1'),
    ('friction', 'ripple_amplitude'),
    ('friction', 'ripple_period'),
    ('friction', 'normal_force'),
    ('friction', 'normal_force_nominal'),
)
# PlantState's fields after t
STATE_COLUMNS = ('x', 'v', 'z', 'xd', 'vd', 'accel', 'friction', 'drive_force')
MODEL_CODES = {'coulomb': 0, 'stribeck': 1, 'lugre': 2}


class Plant:
    """
    Fixed-step simulation of one rig or of a batch of rigs.

    ``dt`` is the sample period in s (the rig's 1/rate_hz); each :meth:`step`
    advances one sample with the effort (N) and drive speed (m/s) held. The
    integrator is the compiled kernel :func:`advance` (see :mod:`.jit`).
    """

    PARALLEL_FROM = 512   # machines from which a batch is advanced across the cores

    def __init__(self, mech: Mechanics, dt: float = 1e-3, max_substep: float = 4e-5):
        if not dt > 0 or not max_substep > 0:
            raise ValueError('dt and max_substep must be positive')
        self.dt = float(dt)
        self.set_substep(max_substep)
        self.set_mechanics(mech)
        self.state = PlantState()
        self.reset()

    @property
    def batch(self) -> bool:
        return self.shape != ()

    def set_substep(self, max_substep: float) -> None:
        """Cut each sample into equal sub-steps of at most ``max_substep`` s."""
        self.n_sub = max(1, math.ceil(self.dt / max_substep - 1e-9))
        self.h = self.dt / self.n_sub

    def set_mechanics(self, mech: Mechanics) -> None:
        """
        Swap in new parameters between samples.

        The state carries over (a batch keeps its size).
        """
        self.mech = mech.validate()
        values = [getattr(getattr(mech, group), name) for group, name in KERNEL_PARAMS]
        shape = np.broadcast_shapes(*(np.shape(v) for v in values))
        if getattr(self, 'shape', shape) != shape:
            raise ValueError(f'the batch of machines changed shape: {self.shape} -> {shape}')
        self.shape = shape
        n = math.prod(shape)
        self._p = np.ascontiguousarray(
            np.stack(
                [np.broadcast_to(np.asarray(v, dtype=float), shape).reshape(n) for v in values],
                axis=1,
            )
        )
        self._flags = (
            MODEL_CODES[mech.friction.model],
            mech.drive.mode == 'velocity',
            mech.actuator == 'carriage',
        )
        if not hasattr(self, '_y'):
            self._y = np.zeros((n, len(STATE_COLUMNS)))
            self._u, self._w = np.zeros(n), np.zeros(n)
            self._row = self._y[0] if shape == () else None   # one machine's state row
        # loaded (or compiled) now, not in the first sample: a rig that streams must not stall
        # once. One machine goes by its row and two floats, not four arrays: 0.2-0.3 of 5.7 us a
        # sample
        if self._row is not None:
            self._prow = self._p[0]
            self._advance = direct(advance_machine, self._row.copy(), self._prow, 0.0, 0.0, 0,
                                   self.h, *self._flags)
        else:
            self._advance = direct(advance_parallel if n >= self.PARALLEL_FROM else advance,
                                   self._y.copy(), self._p, self._u, self._w, 0, self.h,
                                   *self._flags)

    def reset(self, x=0.0, t: float = 0.0, v=0.0, z=0.0, stretch=0.0) -> None:
        """
        Carriage at x (m) at time t (s), the drive at x + ``stretch`` (m; 0: the belt relaxed).

        Moving at v (m/s) with the drive, its bristles deflected by z (m); at rest and unloaded by
        default.
        """
        self._y[:] = 0.0
        for column, value in ((0, x), (1, v), (2, z), (3, stretch), (4, v)):
            self._y[:, column] = np.broadcast_to(np.asarray(value, dtype=float),
                                                 self.shape).reshape(-1)
        self._y[:, 3] += self._y[:, 0]
        self.state = self._state(t)

    def _state(self, t: float) -> PlantState:
        if self._row is not None:
            return PlantState(t, *self._row.tolist())   # Python floats, as float() gives
        y = self._y
        return PlantState(t, *(y[:, j].reshape(self.shape).copy() for j in range(y.shape[1])))

    def step(self, effort=0.0, drive_velocity=0.0) -> PlantState:
        """
        Advance one sample with actuator force ``effort`` (N) and drive speed (m/s) held.

        Returns the new :attr:`state`, a snapshot: the plant's own state is set only by
        :meth:`reset`.
        """
        if self._row is None:
            self._u[:], self._w[:] = _flat(effort), _flat(drive_velocity)
            self._advance(self._y, self._p, self._u, self._w, self.n_sub, self.h, *self._flags)
        else:
            self._advance(self._row, self._prow, float(effort), float(drive_velocity),
                          self.n_sub, self.h, *self._flags)
        self.state = self._state(self.state.t + self.dt)
        return self.state

    def run(self, effort, drive_velocity=0.0) -> np.ndarray:
        """
        Advance one sample per row of ``effort`` (N), each held as :meth:`step` holds it.

        ``effort`` and ``drive_velocity`` (m/s) are (samples,) for every machine alike or
        (samples, *shape) per machine; ``drive_velocity`` may also be one value throughout.
        Returns the state after each sample, (samples, len(STATE_COLUMNS), *shape) in SI, the
        columns as :data:`STATE_COLUMNS`; :attr:`state` is the last. The same numbers as a
        :meth:`step` per sample, without Python between the samples (a fit that simulates the
        same stretch of record hundreds of times spent most of its time there).
        """
        e = np.asarray(effort, dtype=float)
        samples, n = e.shape[0], self._y.shape[0]

        def per_sample(a):
            a = np.asarray(a, dtype=float)
            a = np.full(samples, float(a)) if a.ndim == 0 else a
            return np.ascontiguousarray(np.broadcast_to(a.reshape(samples, -1), (samples, n)))
        out = np.empty((samples, n, self._y.shape[1]))
        advance_through(self._y, self._p, per_sample(e), per_sample(drive_velocity), self.n_sub,
                        self.h, *self._flags, out)
        self.state = self._state(self.state.t + samples * self.dt)
        return np.moveaxis(out, 1, 2).reshape((samples, out.shape[2]) + self.shape)

    def rhs(self, t: float, y, effort: float = 0.0, drive_velocity: float = 0.0):
        """
        Continuous right-hand side dy/dt of y = [x, v, z, xd, vd], for solve_ivp.

        LuGre only.
        """
        m = self.mech
        f = m.friction
        if f.model != 'lugre':
            raise ValueError(
                'rhs() is for the smooth LuGre model; static maps need event handling'
            )
        x, v, z, xd, vd = y
        u_c = effort if m.actuator == 'carriage' else 0.0
        u_d = effort if m.actuator == 'drive' else 0.0
        fb = m.belt.stiffness * (xd - x) + m.belt.damping * (vd - v)
        # the compiled friction curve on floats: the baseline solvers get the plant's own speed of
        # evaluation
        g = stribeck_curve(v, level_factor(x, f.ripple_amplitude, f.ripple_period, f.normal_force,
                                           f.normal_force_nominal),
                           f.coulomb, f.static, f.stribeck_velocity, f.stribeck_exponent, False)
        dz = v - f.sigma0 * abs(v) * z / g
        ff = f.sigma0 * z + f.sigma1 * dz + f.viscous * v
        if m.drive.mode == 'velocity':
            dxd, dvd = drive_velocity, 0.0
        else:
            dxd, dvd = vd, (u_d - fb - m.drive.damping * vd) / m.drive.mass
        return [v, (fb + u_c - ff) / m.carriage.mass, dz, dxd, dvd]


def _flat(value):
    """
    Return a per-machine value as one entry per kernel row.

    The value is a scalar, or an array of the batch's shape.
    """
    return np.reshape(value, -1) if np.ndim(value) > 1 else value


@kernel
def expm2(m11, m12, m21, m22, h):
    """
    exp(M h) of the 2x2 matrix M = [[m11, m12], [m21, m22]], as (e11, e12, e21, e22).

    In the Cayley-Hamilton form.

    With tau = tr(M)/2 and mu^2 = tau^2 - det(M): exp(M h) = C I + S (M - tau I),
    C = e^{tau h} cosh(mu h), S = e^{tau h} sinh(mu h)/mu (cos, sin for mu^2 < 0).
    """
    tau = 0.5 * (m11 + m22)
    half = 0.5 * (m11 - m22)
    mu2 = half * half + m12 * m21
    w = math.sqrt(abs(mu2)) + 1e-300
    # real eigenvalues: combine the exponentials so that a stiff mode cannot overflow
    if mu2 >= 0.0:
        ep, em = math.exp((tau + w) * h), math.exp((tau - w) * h)
        c = 0.5 * (ep + em)
        s = math.exp(tau * h) * h if w * h < 1e-6 else 0.5 * (ep - em) / w
    else:
        et = math.exp(tau * h)
        c = et * math.cos(w * h)
        s = et * h if w * h < 1e-6 else et * math.sin(w * h) / w
    return c + s * half, s * m12, s * m21, c - s * half


@kernel
def advance_machine(y, p, effort, drive_velocity, n_sub, h, model, velocity_source, on_carriage):
    """
    One machine through one sample.

    ``n_sub`` sub-steps of ``h`` s with the effort (N) and drive speed (m/s) held. ``y`` is its
    state row (STATE_COLUMNS, SI, updated in place), ``p`` its KERNEL_PARAMS row.
    """
    mass, k, c1, md, bd, lo, hi = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    fc, fs, vs, delta, viscous, sigma0, sigma1 = p[7], p[8], p[9], p[10], p[11], p[12], p[13]
    ripple, period, normal, nominal = p[14], p[15], p[16], p[17]
    u_c = effort if on_carriage else 0.0
    u_d = 0.0 if on_carriage else effort
    # past this speed the Stribeck curve is s Fc, bit for bit: no power and exponential while
    # sliding (a fifth of a sub-step)
    v_kinetic = kinetic_from(fc, fs, vs, delta)
    x, v, z, xd, vd = y[0], y[1], y[2], y[3], y[4]
    if velocity_source:
        vd = drive_velocity
    accel, ff = 0.0, 0.0
    fresh = True   # no sub-step yet since the input or the motion jumped (sample start, a stop)
    for _ in range(n_sub):
        if model == 2:   # LuGre
            # (z, v) as a linear system with the bristle rate a frozen and the
            # belt input held over the sub-step, solved exactly (2x2 exponential)
            # belt force at mid-step, less its -c1 v part
            pull = k * (xd - x + 0.5 * h * (vd - v)) + c1 * vd
            d = sigma1 + viscous + c1  # all damping on the carriage, N s/m
            # s(x) without its sine where there is no ripple: the same value, 8 % of a sub-step
            s = level_factor(x, ripple, period, normal, nominal) if ripple else normal / nominal
            # a is frozen at the mid-step speed: after a jump, by a predictor and a corrector,
            # else extrapolated from the last sub-step's acceleration: one curve and one
            # exponential, not two (the frozen rate's own error dominates either way)
            vm = v if fresh else v + 0.5 * h * accel
            a, zs, dz, dv, vn = 0.0, 0.0, 0.0, 0.0, v
            e11, e12 = 1.0, 0.0
            for _ in range(2 if fresh else 1):
                g = s * fc if abs(vm) > v_kinetic else stribeck_curve(
                    vm, s, fc, fs, vs, delta, False)
                a = sigma0 * abs(vm) / g
                zs = (pull + u_c) / (sigma0 + a * (viscous + c1))   # frozen equilibrium
                e11, e12, e21, e22 = expm2(-a, 1.0, (sigma1 * a - sigma0) / mass, -d / mass, h)
                dz, dv = z - zs, v - a * zs
                vn = a * zs + e21 * dz + e22 * dv
                vm = 0.5 * (v + vn)
            z = zs + e11 * dz + e12 * dv
            ff = sigma0 * z + sigma1 * (vn - a * z) + viscous * vn
            fb = pull - c1 * vn                                  # belt force on the carriage, N
        else:            # a static map with stiction: the set-valued (Moreau) update
            fb = k * (xd - x) + c1 * (vd - v)                    # belt force on the carriage, N
            stop = mass * v / h + fb + u_c  # friction that would stop it in this sub-step
            s = level_factor(x, ripple, period, normal, nominal) if ripple else normal / nominal
            if abs(stop) <= s * fs:
                vn, ff = 0.0, stop
            else:
                g = (s * fc if model != 0 and abs(v) > v_kinetic
                     else stribeck_curve(v, s, fc, fs, vs, delta, model == 0))
                sg = 1.0 if stop > 0.0 else -1.0
                vn = sg * (abs(stop) - g) / (mass / h + viscous)
                ff = sg * g + viscous * vn
        accel = (vn - v) / h
        x = x + 0.5 * h * (v + vn)
        v = vn
        fresh = False
        if not velocity_source:
            vd = vd + h * (u_d - fb - bd * vd) / md
        xd = xd + h * vd
        if x > hi or x < lo:   # rigid end stops: an inelastic impact stops the carriage
            x = min(max(x, lo), hi)
            v = 0.0
            fresh = True
    y[0], y[1], y[2], y[3], y[4], y[5], y[6] = x, v, z, xd, vd, accel, ff
    y[7] = k * (xd - x) + c1 * (vd - v) if velocity_source else u_d


@kernel
def advance(y, p, effort, drive_velocity, n_sub, h, model, velocity_source, on_carriage):
    """
    Every machine through one sample, one after another.

    A machine is a row of ``y``, ``p``, ``effort``, ``drive_velocity``.
    """
    for i in range(y.shape[0]):
        advance_machine(
            y[i], p[i], effort[i], drive_velocity[i], n_sub, h, model, velocity_source, on_carriage
        )


@parallel_kernel
def advance_parallel(y, p, effort, drive_velocity, n_sub, h, model, velocity_source, on_carriage):
    """:func:`advance` with the machines shared among the cores."""
    for i in prange(y.shape[0]):
        advance_machine(
            y[i], p[i], effort[i], drive_velocity[i], n_sub, h, model, velocity_source, on_carriage
        )


@kernel
def advance_through(y, p, effort, drive_velocity, n_sub, h, model, velocity_source, on_carriage,
                    out):
    """
    Every machine through every sample of ``effort`` (samples, machines), one after another.

    ``drive_velocity`` as ``effort``; the state after each sample goes to ``out`` (samples,
    machines, STATE_COLUMNS).
    """
    for i in range(y.shape[0]):
        for k in range(effort.shape[0]):
            advance_machine(y[i], p[i], effort[k, i], drive_velocity[k, i], n_sub, h, model,
                            velocity_source, on_carriage)
            out[k, i] = y[i]
