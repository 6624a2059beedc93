# trms_setpoint_generator: steps on both axes (times from the first plant state the node hears).
trms_setpoint_generator:
  ros__parameters:
    mode: setpoint
    profiles_yaml: |
      pitch: {shape: step, initial: 0.0, final: 0.2, t0: 2.0}
      yaw: {shape: step, initial: 0.0, final: 0.5, t0: 20.0}
