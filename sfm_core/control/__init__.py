"""The joints commanded: positions, efforts and trajectories, the loop closed, the arm.

One floor above the joint and the plant (docs/layout.md), free of rclpy:

- :mod:`.command`: a position (the equilibrium point at a stiffness), an effort, a
  trajectory's point, each the two pressures of one joint inverse, the nearest
  reachable where the target is not;
- :mod:`.feedback`: the PID on the angle's error that adds a torque (off by default),
  with anti-windup at the joint's reachable torques;
- :mod:`.loop`: the controller against a simulated joint, tick by tick;
- :mod:`.arm`: every joint of a group file simulated together;
- :mod:`.trajectory`: a joint's trajectory in time, interpolated between its points
  as ROS's controllers do (linear, cubic, quintic).

>>> from sfm_core.joint import load_joint
>>> from sfm_core.control import LoadTorque, position_command
>>> command = position_command(load_joint(), LoadTorque(0.5), 0.2, 30.0)
"""

from .arm import Arm, ArmJoint, ArmReading, ArmStepper, arm_from_group
from .command import (JointCommand, JointDynamics, LoadTorque, effort_command,
                      position_command, trajectory_command, trajectory_flow_feedforward)
from .feedback import (FEEDBACK_SPECS, ControlStep, FeedbackGains, FeedbackState,
                       PositionController, Reference, control_step, regulator_setpoints,
                       shaped_reference)
from .loop import LoopTrace, run_loop
from .trajectory import JointPath, PathSample, joint_path

__all__ = [
    'Arm', 'ArmJoint', 'ArmReading', 'ArmStepper', 'arm_from_group',
    'JointCommand', 'JointDynamics', 'LoadTorque', 'effort_command', 'position_command',
    'trajectory_command', 'trajectory_flow_feedforward',
    'FEEDBACK_SPECS', 'ControlStep', 'FeedbackGains', 'FeedbackState', 'PositionController',
    'Reference', 'control_step', 'regulator_setpoints', 'shaped_reference',
    'LoopTrace', 'run_loop',
    'JointPath', 'PathSample', 'joint_path',
]
