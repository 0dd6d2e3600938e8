"""sfm_ros: the ROS 2 face of sfm_core: muscle_node, joint_node and the sfm-ros client."""
