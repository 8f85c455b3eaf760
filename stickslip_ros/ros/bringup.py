r"""
stickslip_bringup: the rig and the controller in one process.

If asked, the recorder and the identification too. The same node classes as the separate
executables, with the same names, topics, services and parameters, as separate ``Node`` objects on
one executor: the package's component container. Every ``--params-file`` YAML of the separate
executables works here unchanged (each node takes its own ``/**/<node>`` section); ``ros2 param``
and ``ros2 topic`` see the same nodes. In one process the sensor-to-command round trip needs no
inter-process hop.

    stickslip_bringup [--record] [--identify] --ros-args --params-file config/rig.yaml \
        --params-file config/controller.yaml
"""

from __future__ import annotations

import argparse
import sys

from rclpy.utilities import remove_ros_args

from .bag_recorder import BagRecorder
from .controller_node import ControllerNode
from .identification_node import IdentificationNode
from .rig_node import RigNode
from .runner import run


def nodes(record: bool = False, identify: bool = False):
    """
    Return a factory of the bringup's nodes, for :func:`~.runner.run`.

    Rig, controller, then the optional ones.
    """
    kinds = [RigNode, ControllerNode] + [BagRecorder] * record + [IdentificationNode] * identify

    def make():
        made = []
        try:
            for kind in kinds:
                made.append(kind())
        except BaseException:   # a node refused its configuration: the ones built go too
            for node in reversed(made):
                node.destroy_node()
            raise
        return made
    return make


def main(args=None) -> int:
    argv = sys.argv if args is None else args
    ap = argparse.ArgumentParser(prog='stickslip_bringup', description=__doc__.splitlines()[0])
    ap.add_argument(
        '--record', action='store_true', help='also run bag_recorder (its parameters as usual)'
    )
    ap.add_argument(
        '--identify',
        action='store_true',
        help='also run identification_node (the controller '
        'must then hand over the actuator: set its target_node to controller)',
    )
    opts = ap.parse_args(remove_ros_args(argv)[1:])
    return run(nodes(opts.record, opts.identify), 'stickslip_bringup', args)


if __name__ == '__main__':
    sys.exit(main())
