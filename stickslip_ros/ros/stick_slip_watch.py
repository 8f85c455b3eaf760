"""
A node's live stick-slip monitor (:mod:`stickslip_ros.theory.monitor`).

Fed every sample, published at the diagnostics rate.

Two outputs, neither per sample: a ``diagnostics`` status ``<node>: stick_slip``
(OK sliding, WARN within 10 % of the boundary, ERROR stick-slipping, the
measured and predicted figures as key-values), and ``stick_slip``, a
std_msgs/Float64MultiArray of :data:`FIELDS` (a standard type that rqt_plot
and any bag tool read; its one dimension's label names the fields in order).
The prediction needs the drive as a velocity source at a speed other than
zero; otherwise the status says why nothing is predicted.
"""

from __future__ import annotations

import math

from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from ..model.friction import FrictionParams
from ..model.plant import BeltParams
from ..rig.operating_point import monitor_for
from ..theory.monitor import OK, StickSlipMonitor, level, status
from .common import RELIABLE, Diagnostics

FIELDS = ('jump_m', 'period_s', 'margin', 'slip_peak_m_s', 'stuck_fraction', 'level')


class StickSlipWatch:
    """The monitor of one node, with the prediction for its rig parameters and drive speed."""

    def __init__(self, node, name: str, topic: bool = True):
        self.pub = (
            node.create_publisher(Float64MultiArray, 'stick_slip', RELIABLE) if topic else None
        )
        self.diagnostics = Diagnostics(node, f'{name}: stick_slip')
        self.monitor: StickSlipMonitor | None = None
        self.predicted = None
        self.why = 'drive at rest: nothing to predict'
        self.key: tuple | None = None

    def configure(
        self,
        friction: FrictionParams,
        belt: BeltParams,
        mass: float,
        velocity_source: bool,
        drive_speed: float,
    ) -> None:
        """
        Take changed parameters (mass in kg) or drive speed (m/s).

        A new prediction, the cycles afresh.
        """
        key = (friction, belt, mass, velocity_source, drive_speed)
        if key == self.key:
            return
        self.key = key
        if not velocity_source:
            self.monitor, self.why = (
                None,
                'the drive is no velocity source: the theory does not apply',
            )
            return
        if not math.isfinite(drive_speed) or drive_speed == 0.0:
            self.monitor, self.why = None, 'drive at rest: nothing to predict'
            return
        self.monitor, self.predicted = monitor_for(friction, belt, mass, drive_speed)

    def stick_slipping(self, t: float) -> bool:
        """Whether the monitor sees stick-slip at time t (s)."""
        return self.monitor is not None and self.monitor.stick_slipping(t)

    def update(self, t: float, x: float, v: float) -> None:
        """One sample: time s, measured position m, estimated speed m/s."""
        if self.monitor is not None:
            self.monitor.update(t, x, v)

    def publish(self, t: float, header) -> None:
        """Publish the status and the topic when a level changes and every diagnostics period."""
        lv = level(self.monitor, self.predicted, t) if self.monitor is not None else OK
        # levels decide; texts wait for a status
        if not self.diagnostics.due(t, {'stick_slip': (lv, '')}):
            return
        if self.monitor is None:
            message, values = self.why, {}
        else:
            lv, message, values = status(self.monitor, self.predicted, t)
        cond = {'stick_slip': (lv, message)}
        self.diagnostics.publish(t, header, cond, values)
        if self.pub is None:
            return
        m = self.monitor
        data = (
            [m.jump, m.period, self.predicted.margin, m.slip_peak, m.stuck_fraction]
            if m
            else [math.nan] * 5
        )
        msg = Float64MultiArray(data=[float(x) for x in data] + [float(lv)])
        msg.layout.dim = [
            MultiArrayDimension(label=','.join(FIELDS), size=len(FIELDS), stride=len(FIELDS))
        ]
        self.pub.publish(msg)
