# trms_pitch_controller: FOPID on pitch, with the static trim (feed-forward of the voltage that holds the set-point).
trms_pitch_controller:
  ros__parameters:
    axis: pitch
    mode: fopid
    kp: 1.5
    ki: 0.8
    kd: 1.2
    lambda: 0.9
    mu: 1.1
    pitch_trim: true
    derivative_on_measurement: true
