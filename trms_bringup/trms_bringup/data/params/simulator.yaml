# trms_simulator, in every configuration (the Feedback 33-220 model, encoder quantisation and noise).
trms_simulator:
  ros__parameters:
    model_file: ""
    rate_hz: 100.0
    substeps: 1
    lockstep_channels: [main, tail]
