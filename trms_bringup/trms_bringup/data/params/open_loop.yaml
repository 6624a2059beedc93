# trms_setpoint_generator in open loop: rotor voltages (model convention, 0 V = rotor at rest).
trms_setpoint_generator:
  ros__parameters:
    mode: open_loop
    relative_time: true
    profiles_yaml: |
      main: {shape: step, initial: 0.5, final: 1.5, t0: 5.0}
      tail: {shape: step, initial: 0.0, final: 0.3, t0: 15.0}
