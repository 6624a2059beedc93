# trms_simulator in simulated time: /clock, each period waits for both rotors' commands.
trms_simulator:
  ros__parameters:
    clock_mode: simulated
