"""Issue 4's end to end, as a lab runs it: rig_node, bag_recorder and identification_node as separate
processes in real time with the default config; the parameter file loads into controller_node, and
stickslip-identify on the bag of the run gives the same parameters within their uncertainties."""
import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from conftest import CONFIG, node_process
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter_client import AsyncParameterClient

from stickslip_ros import param_file
from stickslip_ros.testing.harness import make_executor


def test_identification_node_against_rig_node_then_offline_and_into_the_controller(tmp_path):
    out, bag = tmp_path / 'identified.yaml', tmp_path / 'run'
    rig = node_process('rig_node', CONFIG / 'rig.yaml')
    recorder = node_process('bag_recorder', f'output:={bag}',
                     'topics:=[/joint_states,/imu,/reference_state]')
    procs = [rig, recorder]
    try:
        time.sleep(3.0)   # the recorder has found the rig's topics before the experiments start
        ident = node_process('identification_node', 'autostart:=true', 'exit_when_done:=true', f'output:={out}')
        procs.append(ident)
        assert ident.wait(timeout=150) == 0, ident.stderr.read()
        online = param_file.read(out, 'controller')
        assert online['friction.coulomb'] == pytest.approx(8.0, rel=0.03)

        # the controller loads the file on top of its defaults
        controller = node_process('controller_node', CONFIG / 'controller.yaml', out)
        procs.append(controller)
        ctx = Context()
        rclpy.init(context=ctx)
        try:
            user = Node('user', context=ctx)
            ex = make_executor('events', ctx)
            ex.add_node(user)
            client = AsyncParameterClient(user, 'controller')

            def spin_until(cond, limit=60.0):
                end = time.monotonic() + limit
                while not cond() and time.monotonic() < end:
                    ex.spin_once(timeout_sec=0.05)
                assert cond(), (controller.poll(), controller.stderr.read() if controller.poll() is not None else '')
            spin_until(client.services_are_ready)
            names = [k for k, v in online.items() if isinstance(v, float)]
            future = client.get_parameters(names)
            spin_until(future.done)
            loaded = dict(zip(names, (p.double_value for p in future.result().values)))
            assert loaded == {k: online[k] for k in names}
            ex.shutdown()
            user.destroy_node()
        finally:
            rclpy.try_shutdown(context=ctx)
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        codes = [p.wait(timeout=20) for p in procs]
    assert codes == [0] * len(procs), [p.stderr.read() for p in procs]

    # offline, from the bag the recorder wrote
    offline_file = tmp_path / 'offline.yaml'
    cli = subprocess.run([sys.executable, '-m', 'stickslip_ros.tools.identify', str(bag), '-o', str(offline_file),
                          '--plot', str(tmp_path / 'fit.png'), '-q'], capture_output=True, text=True)
    assert cli.returncode == 0, cli.stderr
    offline = param_file.read(offline_file, 'controller')
    errors = {}
    for line in out.read_text().splitlines():   # the standard errors the online file states
        if '+-' in line:
            key = line.split(':')[0].strip()
            errors[key] = float(line.split('+-')[1].split()[0])
    for key, value in online.items():
        if isinstance(value, float):
            leaf = key.split('.')[-1]
            # two standard errors; the vs bound (no error: it scales with the map's residual) within 10 %
            tol = 2 * errors.get(leaf, math.nan)
            tol = tol if np.isfinite(tol) else (0.1 if leaf == 'stribeck_velocity' else 1e-3) * abs(value)
            assert abs(offline[key] - value) <= tol, (key, value, offline[key], tol)
