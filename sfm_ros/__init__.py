"""sfm_ros: the ROS 2 adapter of sfm_core (the node lands with its own issue)."""
