"""The launch-free harness, at its old import path: :mod:`stickslip_ros.testing.harness`."""
from .testing.harness import Harness, Probe, Record, isolated, make_executor, overrides

__all__ = ['Harness', 'Probe', 'Record', 'isolated', 'make_executor', 'overrides']
