# Torque and stiffness targets for named joints of a group (sfm_muscle group_node).

std_msgs/Header header      # stamp: when the targets were set; copied to the commands
string[] name               # the joints' names
float64[] torque            # [N m], positive in flexion, one per name
float64[] stiffness         # [N m/rad], one per name; NaN: the least co-contraction
