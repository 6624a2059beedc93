# The demo: the whole graph in simulated time with lock-step. FOPID on pitch, IOPID on yaw (with
# the 2-DOF yaw decoupling from the main rotor's command), step set-points on both axes.
# Each *_controller section is that node's ROS parameter set (names as `ros2 param list` shows).
duration_s: 60.0
simulator:
  clock_mode: simulated
  rate_hz: 100.0
  lockstep_channels: [main, tail]
setpoints:                      # trms_control.profiles
  pitch: {shape: step, initial: 0.0, final: 0.2, t0: 2.0}     # rad
  yaw: {shape: step, initial: 0.0, final: 0.5, t0: 20.0}      # rad
pitch_controller:
  axis: pitch
  mode: fopid
  kp: 1.5
  ki: 0.8
  kd: 1.2
  lambda: 0.9
  mu: 1.1
  pitch_trim: true
  derivative_on_measurement: true
  sync_setpoint: true
yaw_controller:
  axis: yaw
  mode: iopid
  kp: 3.0
  ki: 1.0
  kd: 2.0
  yaw_decoupling: 1.0
  derivative_on_measurement: true
  sync_setpoint: true
