# trms_bridge to a real rig's gateway: set rig_host and rig_port to your gateway
# (trms launch rig --set trms_bridge.rig_host=192.168.1.20), and the encoder calibration of your rig.
trms_bridge:
  ros__parameters:
    rig_host: 127.0.0.1
    rig_port: 5600
    key_file: ""          # the link's shared key (HMAC-SHA256, mode 0600); the rig's gateway needs the same key
    rest_voltage_v: 2.5
    pitch_counts_per_rev: 4096
    yaw_counts_per_rev: 4096
