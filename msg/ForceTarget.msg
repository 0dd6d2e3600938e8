# A force target at an instant, for a flow valve's feed-forward (sfm_muscle muscle_node):
# the node answers each with a valve_command from the target, its rate since the last
# one (by their stamps) and the latest measured length.

std_msgs/Header header      # stamp: when the target holds; their differences give its rate
float64 force               # the pull [N], >= 0
