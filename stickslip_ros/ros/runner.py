"""
The one ``main()`` every executable shares.

Init, build the node(s), spin, shut down in ``finally``. The process's participant announces
itself every 0.1 s unless the user chose a Fast DDS profile (:mod:`.discovery`).

SIGINT and SIGTERM both end the spin: while spinning, the handler only asks
the loop to stop after the callback that runs, or within ``STOP_CHECK`` while
none runs (nothing is torn down under a running callback, no callback is cut
off with a traceback); before, it raises KeyboardInterrupt. Every node's
``destroy_node`` (which flushes, e.g. the bag recorder) runs. A process that has
not ended ``SHUTDOWN_LIMIT`` seconds after the signal prints every thread's stack
to stderr and exits 1: a node that hangs on its way out (one controller_node did,
once, in the tests) says where, and never outlives its launcher.

Once the nodes are built, everything allocated so far (the imports, numba's
compiler, the nodes) is moved out of the garbage collector's reach
(``gc.freeze``): a full collection then scans only what the running loop
allocates. Before, a full collection in ``controller_node`` took up to 50 ms,
50 samples without a command at 1 kHz.

The executor spins in its own loop (``spin_until_future_complete``), not in a
Python loop of ``spin_once``: two lockstep processes (rig and smc controller)
ran 640-690 steps/s that way, 960 this way, on 30 % less CPU per step.

The executor is rclpy's EventsExecutor (it sustains the rig's 1 kHz loop
here where the SingleThreadedExecutor does not; ``bench/`` compares them), or
the SingleThreadedExecutor with the environment variable
``STICKSLIP_EXECUTOR=single``.
"""

from __future__ import annotations

import faulthandler
import gc
import os
import signal
import sys
from pathlib import Path
from typing import Callable

import rclpy
import yaml
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from .discovery import announce_often
from .parameters import ConfigError

# 'ended': the spin's future while it spins; a signal completes it (the spin stops after the
# running callback)
_stop = {'requested': False, 'ended': None}
SHUTDOWN_LIMIT = 5.0   # s from SIGINT or SIGTERM to the process's end
STOP_CHECK = 0.1       # s between two looks for a signal or a finished node


def _interrupt(signum, frame):
    if not _stop['requested']:
        faulthandler.dump_traceback_later(SHUTDOWN_LIMIT, exit=True)
    _stop['requested'] = True
    if _stop['ended'] is None:
        raise KeyboardInterrupt
    if not _stop['ended'].done():
        _stop['ended'].set_result(0)


def check_params_files(argv: list[str]) -> None:
    """
    Each ``--params-file`` of ``argv`` exists and is a YAML mapping.

    ConfigError (one line) if not.
    """
    for flag, path in zip(argv, argv[1:]):
        if flag != '--params-file':
            continue
        try:
            doc = yaml.safe_load(Path(path).read_text())
        except OSError as e:
            raise ConfigError(f'--params-file {path}: {e.strerror}') from None
        except yaml.YAMLError as e:
            where = getattr(e, 'problem_mark', None)
            raise ConfigError(
                f'--params-file {path}: not valid YAML'
                + (f' (line {where.line + 1}, column {where.column + 1})' if where else '')
                + f': {getattr(e, "problem", None) or e}'
            ) from None
        if not isinstance(doc, dict) or not all(
            isinstance(v, dict) and 'ros__parameters' in v for v in doc.values()
        ):
            raise ConfigError(
                f'--params-file {path}: not a ROS parameter file (expected "<node>: '
                'ros__parameters:")'
            )


def warn_unknown_overrides(node: Node) -> None:
    """
    Log the parameters given to ``node`` (file or ``-p``) that it does not have.

    A warning, not a refusal: ROS parameter files may hold parameters for
    several nodes under ``/**``, and a node ignores what is not its own. A
    node's ``idle_parameter(name)``, where it has one, names the parameters it
    knows but does not use now (the rig's other backends).
    """
    idle = getattr(node, 'idle_parameter', lambda name: False)
    unknown = sorted(
        n for n in set(node._parameter_overrides) - set(node._parameters) if not idle(n)
    )
    if unknown:
        node.get_logger().warning(
            f'not parameters of this node (ignored; a typo?): {", ".join(unknown)}'
        )


def run(make_node: Callable[[], Node | list[Node]], program: str, args=None) -> int:
    """
    Run one node until Ctrl-C or SIGTERM, or until one sets ``exit_code``.

    Or the nodes ``make_node`` returns, on one executor; a bad configuration exits 2.
    """
    try:
        check_params_files(sys.argv if args is None else args)
        announce_often()
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except (ConfigError, RuntimeError) as e:   # rclpy's RCLError is a RuntimeError
        print(
            f'{program}: {str(e).splitlines()[0] if str(e) else type(e).__name__}', file=sys.stderr
        )
        return 2
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    nodes: list[Node] = []
    executor = None
    try:
        made = make_node()
        nodes = made if isinstance(made, list) else [made]
        executor = make_executor(os.environ.get('STICKSLIP_EXECUTOR', 'events'), nodes[0].context)
        for node in nodes:
            warn_unknown_overrides(node)
            executor.add_node(node)
            # a real-time priority for the process, where a node asks for one (rig, controller)
            getattr(node, 'raise_priority', lambda: None)()
        ended = Future()   # the exit code, once a signal came or a node has finished its job

        def look() -> None:   # a node that has finished its job
            codes = [getattr(node, 'exit_code', None) for node in nodes]
            code = next((c for c in codes if c is not None), None)
            if code is not None and not ended.done():
                ended.set_result(code)
        # also a Python callback for a signal's handler to run in while nothing else runs
        nodes[0].create_timer(STOP_CHECK, look, clock=Clock(clock_type=ClockType.STEADY_TIME))
        gc.collect()
        gc.freeze()
        _stop['ended'] = ended
        # spun in the executor's own loop, not a Python loop of spin_once(). With a timeout:
        # rclpy 7's EventsExecutor spins for ever without one, whatever the future
        while not ended.done() and nodes[0].context.ok():
            executor.spin_until_future_complete(ended, timeout_sec=1.0)
        if ended.done():
            return ended.result()
    except ConfigError as e:
        print(f'{program}: {e}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if executor is not None:
            # detach every callback and timer first: the EventsExecutor only drops a removed node's
            # callbacks on its next spin, so a node destroyed after remove_node() alone still had
            # DDS listeners and the timer thread pointing at it (the likely cause of a rig that
            # once hung on SIGTERM in CI)
            executor.shutdown()
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
    # stopped by a signal: a node that failed on its way out (a recorder's last write) says so
    return next((c for c in (getattr(n, 'exit_code', None) for n in nodes) if c), 0)


def make_executor(kind: str, context: Context):
    """'single' (SingleThreadedExecutor) or 'events' (rclpy.experimental.EventsExecutor)."""
    if kind == 'single':
        return SingleThreadedExecutor(context=context)
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    raise ValueError(f"executor must be 'single' or 'events', got {kind!r}")
