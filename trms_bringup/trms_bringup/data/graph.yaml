# The TRMS node graph, one description for trms launch, the demo and the generated launch files.
#
# nodes:          every node the graph can run: its ROS name, the package and executable that start it
#                 (`ros2 run PACKAGE EXECUTABLE` on a full install), and the Python module (NODE_CLASS) a
#                 container composes.
# processes:      programs that are not ROS nodes (the rig emulator); {node.param} in args is replaced
#                 by that parameter's value in the configuration.
# configurations: which nodes run, each with its parameter files (in params/, the ROS 2 format, later files
#                 override earlier ones), whether they are composed in one process, and parameters that
#                 must be given (--set NODE.PARAM=VALUE).
nodes:
  simulator:
    name: trms_simulator
    package: trms_sim
    executable: simulator
    module: trms_sim.nodes.simulator
    description: the nonlinear TRMS model behind trms/state and trms/rotor_voltage
  bridge:
    name: trms_bridge
    package: trms_sim
    executable: bridge
    module: trms_sim.nodes.bridge
    description: the real rig (or its emulator) behind the same topics, over the gateway's UDP protocol
  pitch_controller:
    name: trms_pitch_controller
    package: trms_control
    executable: controller
    module: trms_control.nodes.controller
    description: FOPID/IOPID on pitch, drives the main rotor
  yaw_controller:
    name: trms_yaw_controller
    package: trms_control
    executable: controller
    module: trms_control.nodes.controller
    description: FOPID/IOPID on yaw, drives the tail rotor
  setpoint_generator:
    name: trms_setpoint_generator
    package: trms_control
    executable: setpoint_generator
    module: trms_control.nodes.setpoint_generator
    description: set-point profiles per axis (or rotor voltages, open loop), in step with the plant
  recorder:
    name: trms_recorder
    package: trms_identification
    executable: recorder
    module: trms_identification.nodes.recorder
    description: the experiment's topics to a rosbag2 bag (MCAP or SQLite3)
  player:
    name: trms_player
    package: trms_identification
    executable: player
    module: trms_identification.nodes.player
    description: replays a bag's topics with their recorded timing
  live_view:
    name: trms_live_view
    package: trms_bringup
    executable: live_view
    module: trms_bringup.nodes.live_view
    description: the running graph in Foxglove (WebSocket, ws://localhost:8765), controllers' parameters included

processes:
  rig_emulator:
    executable: trms rig emulator
    module: trms_sim.emulator
    args: ["--port", "{trms_bridge.rig_port}", "--host", "127.0.0.1", "--key-file", "{trms_bridge.key_file}"]
    ready: "listening on "
    description: a rig gateway in software (the nominal model behind the bridge's UDP protocol)

configurations:
  sim:
    description: the simulator in real time (100 Hz), FOPID pitch, IOPID yaw, set-point steps
    composed: false
    nodes:
      simulator: [simulator.yaml, simulator_real_time.yaml]
      pitch_controller: [pitch_controller.yaml]
      yaw_controller: [yaw_controller.yaml]
      setpoint_generator: [setpoints.yaml, setpoints_real_time.yaml]
  sim_lockstep:
    description: the same graph in simulated time, lock-step (/clock), as fast as the machine allows, bit-for-bit repeatable
    composed: true
    nodes:
      simulator: [simulator.yaml, simulator_lockstep.yaml]
      pitch_controller: [pitch_controller.yaml, controller_lockstep.yaml]
      yaw_controller: [yaw_controller.yaml, controller_lockstep.yaml]
      setpoint_generator: [setpoints.yaml]
  hil:
    description: the hardware bridge against the rig emulator over UDP (hardware in the loop without hardware)
    composed: false
    processes: [rig_emulator]
    nodes:
      bridge: [bridge.yaml]
      pitch_controller: [pitch_controller.yaml]
      yaw_controller: [yaw_controller.yaml]
      setpoint_generator: [setpoints.yaml, setpoints_real_time.yaml]
  rig:
    description: the hardware bridge to the rig's gateway (set trms_bridge.rig_host and rig_port)
    composed: false
    nodes:
      bridge: [bridge.yaml, bridge_rig.yaml]
      pitch_controller: [pitch_controller.yaml]
      yaw_controller: [yaw_controller.yaml]
      setpoint_generator: [setpoints.yaml, setpoints_real_time.yaml]
  replay:
    description: the player feeds a bag's recorded states and set-points to the controllers (no plant)
    composed: false
    required: [trms_player.bag_path]
    nodes:
      player: [player.yaml]
      pitch_controller: [pitch_controller.yaml]
      yaw_controller: [yaw_controller.yaml]
  open_loop:
    description: the simulator in real time with rotor voltages from the set-point generator's open-loop profiles
    composed: false
    nodes:
      simulator: [simulator.yaml, simulator_real_time.yaml]
      setpoint_generator: [open_loop.yaml]
