# Both controllers in lock-step: wait for the set-point stamped like each state (deterministic runs).
/**:
  ros__parameters:
    sync_setpoint: true
