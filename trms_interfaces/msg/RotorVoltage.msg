# Rotor voltage command, in the model convention: [-2.5, 2.5] V, 0 V = rotor at rest.
# header.stamp: in lock-step simulated time, the stamp of the PlantState this command answers.
# A controller owns one channel; `channels` says which of the two fields carry a command.
uint8 CHANNEL_MAIN = 1
uint8 CHANNEL_TAIL = 2
uint8 CHANNEL_BOTH = 3

std_msgs/Header header
uint8 channels      # bit mask of CHANNEL_MAIN / CHANNEL_TAIL
float64 u_main      # main rotor voltage, V (pitch)
float64 u_tail      # tail rotor voltage, V (yaw)
