"""The paper's quantities (alpha, A, v_c, the jump) for a rig configuration at a drive speed."""
from __future__ import annotations

from dataclasses import dataclass

from ..model.friction import FrictionParams, stiction_drop
from ..model.plant import BeltParams
from ..theory import equations as theory
from ..theory import monitor
from ..theory.monitor import Prediction, StickSlipMonitor
from .config import RigConfig


@dataclass(frozen=True)
class OperatingPoint:
    """The paper's quantities for a rig at drive speed v (velocity-source drive)."""

    velocity: float     # drive speed v, m/s
    delta_f: float      # Fo - F, N (break-away minus kinetic level)
    c2: float           # slope of the falling kinetic friction, N s/m (minus the viscous term)
    alpha: float        # (c1 - c2) / (2 sqrt(k m))
    a: float            # A = dF / (v sqrt(k m))
    critical_velocity: float  # exact v_c, m/s
    jump: float | None  # exact jump, m (None when sliding is continuous)


def operating_point(cfg: RigConfig, velocity: float) -> OperatingPoint:
    """
    Map the rig's parameters to eq. (1) at drive speed ``velocity`` (m/s).

    The paper's stiction model: Fo is the static friction Fs, F the kinetic
    level Fc (both scaled by the normal load), and the kinetic friction
    ``F - c2 x'`` has c2 = -sigma2 (viscous friction rises with speed). Exact
    for the Coulomb model; for Stribeck and LuGre it reads the Stribeck drop
    as the paper's sudden drop, which holds while vs is well below the slip
    speeds (about dF / sqrt(k m)).
    """
    return operating_point_of(cfg.friction, cfg.belt, cfg.carriage.mass, velocity)


def operating_point_of(
    friction: FrictionParams, belt: BeltParams, mass: float, velocity: float
) -> OperatingPoint:
    """
    :func:`operating_point` from the friction, the belt and the carriage mass (kg) alone.

    A controller's model has these and no rig configuration.
    """
    k, m = belt.stiffness, mass
    delta_f = stiction_drop(friction)
    c2 = -friction.viscous
    al = theory.alpha(belt.damping, c2, k, m)
    a = theory.a_number(delta_f, velocity, k, m)
    vc = theory.critical_velocity(delta_f, al, k, m, exact=True)
    jump = theory.jump(delta_f, k, m, al, velocity) if velocity < vc else None
    return OperatingPoint(velocity, delta_f, c2, al, a, vc, jump)


def monitor_for(friction: FrictionParams, belt: BeltParams, mass: float,
                velocity: float) -> tuple[StickSlipMonitor, Prediction]:
    """
    Return a stick-slip monitor with the speed levels for the rig, and the theory's prediction.

    The rig is given by its friction, belt and carriage mass in kg (as a rig's configuration or a
    controller's model has them), the drive speed ``velocity`` in m/s.
    """
    op = operating_point_of(friction, belt, mass, velocity)
    k, m = belt.stiffness, mass
    return (StickSlipMonitor(*monitor.levels(op.delta_f, k, m, velocity)),
            monitor.prediction(op.delta_f, k, m, op.alpha, velocity))
