# The link between the hardware bridge and the rig's gateway, published by the bridge with every measurement.
# header.stamp: the stamp of the PlantState the measurement gave (when the gateway took the sample, on the bridge's clock).
std_msgs/Header header
float64 measurement_age_s   # arrival minus stamp: how much later than the fastest datagram of the last 10 s it came, s
float64 loop_delay_s        # the gateway's measure: from taking a sample to taking the first command that answers it, s
                            # (its own clock; NaN: not known, a version 1 gateway or no command answered yet)
uint32 protocol_version     # of the gateway's measurements (1 or 2)
uint32 measurements         # published since start
uint32 lost_measurements    # never arrived
uint32 late_measurements    # arrived after a newer one (not published)
uint32 bad_datagrams        # not a valid measurement (size, magic, CRC)
uint32 unauthenticated      # with a key: wrong tag, replayed or stale
