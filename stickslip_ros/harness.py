"""The launch-free harness, at its old import path: :mod:`stickslip_ros.testing.harness`."""
from .testing.harness import Harness, Probe, Record, make_executor, overrides

__all__ = ['Harness', 'Probe', 'Record', 'make_executor', 'overrides']
