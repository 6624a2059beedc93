# trms_setpoint_generator in real time: profile times count from the first plant state it hears
# (the states are stamped with the wall clock).
trms_setpoint_generator:
  ros__parameters:
    relative_time: true
