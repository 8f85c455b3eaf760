import os
import sys

# keep test traffic off other ROS graphs on this machine: a domain of this run's own (another run
# has another pid), and with pytest-xdist one per worker (gw0, gw1, ... add 0, 1, ... to the
# run's); the run's is the user's ROS_DOMAIN_ID if they set one
_run = os.environ.setdefault(
    'STICKSLIP_TEST_DOMAIN', os.environ.get('ROS_DOMAIN_ID', str(10 + os.getpid() % 45 * 2))
)
_worker = int(os.environ.get('PYTEST_XDIST_WORKER', 'gw0')[2:])
os.environ['ROS_DOMAIN_ID'] = str(int(_run) + _worker)
os.environ.setdefault('ROS_LOCALHOST_ONLY', '1')
sys.path.insert(0, os.path.dirname(__file__))   # test helpers (pins) import as modules
from stickslip_ros.ros.discovery import announce_often  # noqa: E402

announce_often()   # every participant of the tests as the executables' (the processes they start)

import contextlib  # noqa: E402
import pathlib  # noqa: E402
import subprocess  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
from typing import Callable  # noqa: E402

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402

CONFIG = pathlib.Path(__file__).resolve().parents[1] / 'config'


def yaml_params(name: str, node: str) -> dict:
    """Return a config file's parameters for ``node``, without the hardware backends' own."""
    from stickslip_ros import param_file
    return {k: v for k, v in param_file.read(CONFIG / name, node).items()
            if not k.startswith(('serial.', 'daq.'))}


# the paper's rig as config/*_belt.yaml ship it: the motor the only actuator, mode two_mass
BELT_RIG, BELT_CONTROLLER = yaml_params('rig_belt.yaml', 'rig'), yaml_params(
    'controller_belt.yaml', 'controller')


def node_process(module: str, *params) -> subprocess.Popen:
    """
    Return a node of ``stickslip_ros.ros`` as a process.

    A Path is a parameter file, a string one ``-p name:=value``.
    """
    args = [sys.executable, '-m', f'stickslip_ros.ros.{module}', '--ros-args']
    for p in params:
        args += ['--params-file', str(p)] if isinstance(p, pathlib.Path) else ['-p', p]
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def stop(procs) -> list[int]:
    """
    SIGTERM each process still running, one at a time, in order; their exit codes.

    One at a time: the Fast DDS of the wheels (2.14) can deadlock a process whose participant it
    destroys while a remote participant goes away (a controller_node stopped in the same instant
    as the rig beside it spun for 30 minutes in rmw_destroy_node). The runner ends a node that
    hangs on its way out after 5 s (exit 1, its stacks on stderr); one that outlives the wait
    here is killed (-9) rather than left to load the machine.
    """
    codes = []
    for p in procs:
        if p.poll() is None:
            p.terminate()
        try:
            codes.append(p.wait(timeout=10))
        except subprocess.TimeoutExpired:
            p.kill()
            codes.append(p.wait())
    return codes


@contextlib.contextmanager
def user_node(procs: list, describe=lambda: ''):
    """
    Yield (node, spin_until): a node of the test's own, on an executor, beside node processes.

    ``spin_until(cond, limit=60)`` spins until ``cond()``, failing with the processes' exit codes
    (None: running) and ``describe()`` after ``limit`` s. ``procs`` is read at each failure, so
    processes added later are in it; they are not stopped here (:func:`stop`).
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    from stickslip_ros.testing.harness import make_executor
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = Node('user', context=ctx)
        ex = make_executor('events', ctx)
        ex.add_node(node)

        def spin_until(cond, limit=60.0):
            end = time.monotonic() + limit
            while not cond() and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)
            assert cond(), ([p.poll() for p in procs], describe())
        yield node, spin_until
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def commanding(node) -> Callable[[], bool]:
    """
    Return whether a controller_node says on ``diagnostics`` that it commands the actuator.

    Its forces go out from then on (before, it listens for another commander: claim_grace).
    """
    said = []

    def on_status(msg):
        for s in msg.status:
            if s.name == 'controller':
                said[:] = [any(kv.key == 'actuator' and kv.value == 'commanding'
                               for kv in s.values)]
    node.create_subscription(DiagnosticArray, 'diagnostics', on_status, 100)
    return lambda: bool(said and said[0])


class StderrLog:
    """A process's stderr, line by line as it comes, read on a thread of its own."""

    def __init__(self, proc: subprocess.Popen):
        self.lines: list[str] = []
        self.reader = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self.reader.start()

    def _read(self, proc) -> None:
        for line in iter(proc.stderr.readline, ''):
            self.lines.append(line)

    def has(self, text: str) -> bool:
        return any(text in line for line in self.lines)

    def first(self, text: str) -> str:
        """Return the first line with ``text``, once the process has ended (its whole stderr)."""
        self.reader.join(timeout=10)
        return next(line for line in self.lines if text in line)

    def __str__(self) -> str:
        return ''.join(self.lines)
