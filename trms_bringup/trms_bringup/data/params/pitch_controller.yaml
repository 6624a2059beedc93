# trms_pitch_controller: FOPID on pitch, with the static trim (feed-forward of the voltage that holds the set-point).
# gains: trms tune nonlinear on the nominal model (the demo's, see ../demo_closed_loop.yaml)
trms_pitch_controller:
  ros__parameters:
    axis: pitch
    mode: fopid
    kp: 5.248864
    ki: 0.2
    kd: 10.0
    lambda: 0.5
    mu: 1.311627
    pitch_trim: true
    derivative_on_measurement: true
