"""
Old import paths (``stickslip_ros.core.<module>``), kept as thin aliases for one release.

The ROS-free layer now lives in subpackages: :mod:`stickslip_ros.model`,
:mod:`stickslip_ros.rig`, :mod:`stickslip_ros.theory`,
:mod:`stickslip_ros.control`, :mod:`stickslip_ros.identification`.
``stickslip_ros.core.theory`` (``critical_a``, ``critical_velocity``, ...) and
the other old module names resolve to the modules that replaced them.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys

MOVED = {
    'friction': 'model.friction',
    'plant': 'model.plant',
    'sensors': 'model.sensors',
    'safety': 'model.safety',
    'measurement': 'model.measurement',
    'params': 'params',
    'param_file': 'param_file',
    'theory': 'theory.equations',
    'reference': 'theory.reference',
    'metrics': 'theory.metrics',
    'trajectory': 'control.trajectory',
    'pid': 'control.pid',
    'feedforward': 'control.feedforward',
    'adaptive_ff': 'control.adaptive_ff',
    'sliding_mode': 'control.sliding_mode',
    'active_damping': 'control.active_damping',
    'controller': 'control.controller',
    'closed_loop': 'control.closed_loop',
    'experiments': 'identification.experiments',
    'rig': 'rig',
    'identification': 'identification',
}


class _Alias(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds ``stickslip_ros.core.X`` as the module X moved to."""

    def find_spec(self, fullname, path=None, target=None):
        head, _, leaf = fullname.rpartition('.')
        if head == __name__ and leaf in MOVED:
            return importlib.util.spec_from_loader(fullname, self)
        return None

    def create_module(self, spec):
        return importlib.import_module('stickslip_ros.' + MOVED[spec.name.rpartition('.')[2]])

    def exec_module(self, module):
        """Do nothing: the target module is already executed."""


sys.meta_path.append(_Alias())
