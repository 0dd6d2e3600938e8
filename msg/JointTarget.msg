# A torque and stiffness target for an antagonistic joint (sfm_muscle joint_node).
# The node answers with the two pressure commands at the latest measured angle.

std_msgs/Header header      # stamp: when the target was set; copied to the commands
float64 torque              # joint torque [N m], positive in flexion
float64 stiffness           # joint stiffness -dtau/dtheta [N m/rad]; NaN: the least
                            # co-contraction (the antagonist at 0 Pa gauge)
