# The demo: the simulator in simulated time with lock-step, and an open-loop experiment that
# steps both rotors (model convention, V). Each section is the parameter set of one node.
simulator:
  clock_mode: simulated
  rate_hz: 100.0
  substeps: 1
  lockstep_channels: [main, tail]
  lockstep_timeout_s: 2.0
  initial_state: [0.0, 0.0, 0.0, 0.0]
experiment:
  times_s: [0.0, 1.0, 15.0, 25.0]
  u_main_v: [0.0, 1.0, 1.5, 1.5]
  u_tail_v: [0.0, 0.0, 0.0, 0.5]
  duration_s: 40.0
