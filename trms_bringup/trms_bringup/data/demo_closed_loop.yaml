# The demo: the whole graph in simulated time with lock-step. FOPID on pitch, IOPID on yaw (with
# the 2-DOF yaw decoupling from the main rotor's command), step set-points on both axes.
# Each *_controller section is that node's ROS parameter set (names as `ros2 param list` shows).
# The gains were tuned on the nominal nonlinear model (both axes, coupling, trim, decoupling; steps up
# and down; ITAE with penalties beyond 10 % overshoot and 0.1 rad of yaw disturbance) by:
#   trms tune nonlinear --out tuning-nonlinear          (FOPID pitch, IOPID yaw; 20 s here)
# The comparison (trms demo --compare) runs pitch with an IOPID tuned the same way:
#   trms tune nonlinear --pitch-mode iopid --out tuning-nonlinear-iopid
duration_s: 60.0
simulator:
  clock_mode: simulated
  rate_hz: 100.0
  lockstep_channels: [main, tail]
setpoints:
  pitch: {shape: step, initial: 0.0, final: 0.2, t0: 2.0}
  yaw: {shape: step, initial: 0.0, final: 0.5, t0: 20.0}
pitch_controller: {axis: pitch, mode: fopid, kp: 5.248864, ki: 0.2, kd: 10.0, lambda: 0.5, mu: 1.311627, pitch_trim: true,
  derivative_on_measurement: true, sync_setpoint: true}
yaw_controller: {axis: yaw, mode: iopid, kp: 17.027686, ki: 2.781428, kd: 10.0, yaw_decoupling: 3.0, derivative_on_measurement: true,
  sync_setpoint: true}
compare_pitch_iopid: {axis: pitch, mode: iopid, kp: 0.0, ki: 0.2, kd: 1.547144, pitch_trim: true, derivative_on_measurement: true,
  sync_setpoint: true}
