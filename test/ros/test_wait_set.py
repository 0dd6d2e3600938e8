"""The nodes' wait sets hold no QoS event handlers of their own (docs/nodes.md, QoS).

rclpy gives each publisher and subscription two handlers that only log a mismatch; the
default executor adds them to its wait set again for every message it takes. The
nodes leave them to the other side of each topic.
"""

import importlib

import pytest
import rclpy

from rostest_support import CONFIG

#: Each node, and the arguments it is configured with (the group node needs its file).
NODES = [('muscle_node', 'MuscleNode', []), ('joint_node', 'JointNode', []),
         ('group_node', 'GroupNode', ['--params-file', str(CONFIG.with_name('arm.yaml'))]),
         ('plant_node', 'PlantNode', []), ('arm_plant_node', 'ArmPlantNode', [])]


@pytest.mark.parametrize('module, name, arguments', NODES)
def test_a_node_adds_no_event_handlers_to_its_wait_set(module, name, arguments):
    node_class = getattr(importlib.import_module(f'sfm_ros.{module}'), name)
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = node_class(context=context, cli_args=['--ros-args', *arguments])
        try:
            # configured and active: every topic it has is made by then
            node.trigger_configure()
            node.trigger_activate()
            assert list(node.publishers) and list(node.subscriptions)
            assert list(node.waitables) == []
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
