# trms_bridge to the rig emulator of the hil configuration (same machine, UDP port 5600).
trms_bridge:
  ros__parameters:
    rig_host: 127.0.0.1
    rig_port: 5600
    key_file: ""          # the link's shared key (HMAC-SHA256, mode 0600); the rig's gateway needs the same key
