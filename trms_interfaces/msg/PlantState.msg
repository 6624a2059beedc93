# State of the TRMS as measured (hardware bridge) or simulated, model conventions.
# header.stamp: plant time of the sample (simulated time in lock-step mode).
uint8 FLAG_CLIPPED = 1           # a command outside [-2.5, 2.5] V was clipped during the last period
uint8 FLAG_REJECTED = 2          # a non-finite command was rejected during the last period (last good one held)
uint8 FLAG_COMMAND_TIMEOUT = 4   # no command within the timeout: 0 V applied on at least one channel
uint8 FLAG_LOCKSTEP_TIMEOUT = 8  # lock-step advanced without a complete command set (wall-clock timeout)

std_msgs/Header header
float64 pitch          # psi, rad (0 where gravity torque is zero, positive up)
float64 pitch_rate     # rad/s
float64 yaw            # phi, rad
float64 yaw_rate       # rad/s
bool has_rotor_states  # false on hardware: tau_main, tau_tail, x_cross are then meaningless
float64 tau_main       # main rotor state ("motor momentum"), dimensionless
float64 tau_tail       # tail rotor state, dimensionless
float64 x_cross        # state of the main-rotor to yaw cross-reaction filter, dimensionless
float64 u_main         # main rotor voltage applied during the period that ends at this sample, V
float64 u_tail         # tail rotor voltage applied during the period that ends at this sample, V
uint8 flags            # FLAG_* bits
uint32 rejected_commands  # non-finite commands rejected since start or reset
uint32 clipped_commands   # commands clipped to the voltage range since start or reset
