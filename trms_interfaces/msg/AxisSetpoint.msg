# Set-point of one axis.
uint8 AXIS_PITCH = 0
uint8 AXIS_YAW = 1

std_msgs/Header header
uint8 axis        # AXIS_PITCH or AXIS_YAW
float64 value     # reference angle, rad
float64 rate      # reference rate, rad/s (0 when the profile does not define it)
