# trms_player in the replay configuration: the recorded states and set-points, as recorded (rate 1).
trms_player:
  ros__parameters:
    bag_path: ""
    rate: 1.0
    topics: [/trms/state, /trms/setpoint/pitch, /trms/setpoint/yaw]
