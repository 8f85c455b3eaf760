"""The one ``main()`` every executable shares: init, build the node, spin, shut down in ``finally``.

SIGINT and SIGTERM both end the spin through KeyboardInterrupt in the main
thread, so nothing is torn down under a running callback and every node's
``destroy_node`` (which flushes, e.g. the bag recorder) runs.
"""
from __future__ import annotations

import signal
import sys
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from .parameters import ConfigError


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def run(make_node: Callable[[], Node], program: str, args=None) -> int:
    """Run one node until Ctrl-C or SIGTERM; a bad configuration exits 2 with the reason."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    node = None
    try:
        node = make_node()
        rclpy.spin(node)
    except ConfigError as e:
        print(f'{program}: {e}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
