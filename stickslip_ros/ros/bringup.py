r"""
stickslip_bringup: the rig and the controller in one process.

If asked, the recorder and the identification too. The same node classes as the separate
executables, with the same names, topics, services and parameters, as separate ``Node`` objects on
one executor: the package's component container. Every ``--params-file`` YAML of the separate
executables works here unchanged (each node takes its own ``/**/<node>`` section); ``ros2 param``
and ``ros2 topic`` see the same nodes.

In real time the rig hands each sample to the controller on its sampling thread and takes the
force back there (ros2_control's read, update, write in one loop; ``--through-topics`` keeps the
topics in between): one process, one interpreter lock, and the executor had been the loop's
bottleneck (38.5 % of samples answered late through the topics). Samples and commands still go
out on their topics. While the controller answers, the rig takes no ``effort_command`` from the
topic; disabled (``--identify``), it answers none and the topic is taken again. In lockstep the
loop closes through the topics, as there the rig steps on the command.

    stickslip_bringup [--record] [--identify] [--through-topics] --ros-args \
        --params-file config/rig.yaml --params-file config/controller.yaml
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


def nodes(record: bool = False, identify: bool = False, through_topics: bool = False):
    """
    Return a factory of the bringup's nodes, for :func:`~.runner.run`.

    Rig, controller, then the optional ones; the controller fed by the rig in real time unless
    ``through_topics``.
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
        rig, controller = made[:2]
        if not (through_topics or rig.params.config.lockstep):
            controller.take_samples_from(rig)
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
    ap.add_argument(
        '--through-topics',
        action='store_true',
        help='in real time, too, close the loop through joint_states and effort_command',
    )
    opts = ap.parse_args(remove_ros_args(argv)[1:])
    return run(nodes(opts.record, opts.identify, opts.through_topics), 'stickslip_bringup', args)


if __name__ == '__main__':
    sys.exit(main())
