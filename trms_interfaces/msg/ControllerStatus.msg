# What one axis controller did at one update.
uint8 AXIS_PITCH = 0
uint8 AXIS_YAW = 1

std_msgs/Header header
uint8 axis
string mode            # "iopid" or "fopid"
float64 setpoint       # rad
float64 measurement    # rad
float64 error          # setpoint - measurement, rad
float64 output         # command sent, after saturation, V
float64 output_unsaturated  # V
float64 p_term         # proportional contribution, V
float64 i_term         # integral contribution, V
float64 d_term         # derivative contribution, V
float64 ff_term        # feed-forward contribution, V
bool saturated         # the output hit a limit
bool active            # false while the controller holds 0 V (no valid data, timeout)
string reason          # why it is inactive, or empty
uint32 skipped_samples # state messages skipped (non-finite, late, out of order) since start
float64 loop_delay_s    # the link's loop delay the bridge last reported, s (NaN: no link, e.g. the simulator)
float64 delay_margin_s  # the delay this loop takes before it goes unstable (phase margin / crossover of the
                        # linearised loop, trms_control.margins), s; computed when the gains change
string warning          # while the loop runs: why it may not hold (the link's delay past the margin); empty otherwise
