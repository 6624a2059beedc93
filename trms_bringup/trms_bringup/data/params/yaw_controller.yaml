# trms_yaw_controller: IOPID on yaw, with the 2-DOF decoupling from the main rotor's command.
trms_yaw_controller:
  ros__parameters:
    axis: yaw
    mode: iopid
    kp: 3.0
    ki: 1.0
    kd: 2.0
    yaw_decoupling: 1.0
    derivative_on_measurement: true
