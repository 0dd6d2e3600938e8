"""The baseline of the node benchmark: a bare rclpy relay with the muscle node's topics.

It subscribes to ``pressure`` and ``force_target`` with the muscle node's QoS and
republishes each message at once on ``force`` and ``pressure_command``, a group's
``pressures`` array on ``forces`` (its names, values and stamp; with the group node's
queue), and a group's ``joint_targets`` on ``pressure_commands`` (its names, its torques
as the values, its stamp), doing nothing else: the floor any Python ROS node on this
machine sits on.
"""

import signal
import sys

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64

from sfm_muscle.msg import JointTargets, MuscleValues
from sfm_ros.node_support import (ARRAY_COMMAND_QOS, ARRAY_QOS, COMMAND_QOS, OUTPUT_QOS,
                                  SENSOR_QOS)


class Relay(Node):
    """Subscribe, republish, nothing else."""

    def __init__(self):
        super().__init__('relay_node')
        self._force = self.create_publisher(Float64, 'force', OUTPUT_QOS)
        self._command = self.create_publisher(FluidPressure, 'pressure_command', OUTPUT_QOS)
        self.create_subscription(FluidPressure, 'pressure', self._on_pressure, SENSOR_QOS)
        self.create_subscription(Float64, 'length', lambda message: None, SENSOR_QOS)
        self.create_subscription(Float64, 'force_target', self._on_target, COMMAND_QOS)
        self._forces = self.create_publisher(MuscleValues, 'forces', OUTPUT_QOS)
        self.create_subscription(MuscleValues, 'pressures', self._forces.publish, ARRAY_QOS)
        self._commands = self.create_publisher(MuscleValues, 'pressure_commands', OUTPUT_QOS)
        self.create_subscription(JointTargets, 'joint_targets', self._on_joint_targets,
                                 ARRAY_COMMAND_QOS)

    def _on_pressure(self, message):
        self._force.publish(Float64(data=message.fluid_pressure))

    def _on_target(self, message):
        self._command.publish(FluidPressure(fluid_pressure=message.data))

    def _on_joint_targets(self, message):
        self._commands.publish(MuscleValues(header=message.header, name=message.name,
                                            value=message.torque))


def main():
    """Run the relay until SIGINT, on the executor the first argument names.

    ``--events``: rclpy's EventsExecutor (the group node's), else rclpy's default one
    (the muscle node's), so that each bench compares a node with a relay on its own
    executor.
    """
    events = sys.argv[1:2] == ['--events']
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = Relay()
    executor = EventsExecutor() if events else SingleThreadedExecutor()
    executor.add_node(node)
    stop = []
    # the stop is a flag: rclpy's handler does not end an EventsExecutor's spin
    signal.signal(signal.SIGINT, lambda *_: stop.append(True))
    try:
        while not stop:
            executor.spin_once(timeout_sec=0.1)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
