# trms_bridge to the rig emulator of the hil configuration (same machine, UDP port 5600).
trms_bridge:
  ros__parameters:
    rig_host: 127.0.0.1
    rig_port: 5600
