# trms_yaw_controller: IOPID on yaw, with the 2-DOF decoupling from the main rotor's command.
# gains: trms tune nonlinear on the nominal model (the demo's, see ../demo_closed_loop.yaml)
trms_yaw_controller:
  ros__parameters:
    axis: yaw
    mode: iopid
    kp: 17.027686
    ki: 2.781428
    kd: 10.0
    yaw_decoupling: 3.0
    derivative_on_measurement: true
