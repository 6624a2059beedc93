cmake_minimum_required(VERSION 3.8)
project(trms_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/RotorVoltage.msg"
  "msg/PlantState.msg"
  "msg/AxisSetpoint.msg"
  "msg/ControllerStatus.msg"
  "msg/LinkStatus.msg"
  "srv/ResetSim.srv"
  "srv/StartRecording.srv"
  "srv/StopRecording.srv"
  DEPENDENCIES std_msgs builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
