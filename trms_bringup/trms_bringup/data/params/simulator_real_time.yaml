# trms_simulator in real time: a wall-clock timer advances the plant every 10 ms.
trms_simulator:
  ros__parameters:
    clock_mode: real_time
    timing_report_s: 10.0
