# One value for each named muscle (or joint) of a group (sfm_muscle group_node), as
# sensor_msgs/JointState carries a robot's joints: by name, so that order is never
# guessed. A message may name some of the group only: the others keep their last values.

std_msgs/Header header      # stamp: when the values hold (outputs: their input's stamp)
string[] name               # the muscles' (or joints') names, as the group's file lists them
float64[] value             # one value per name, in the topic's unit
