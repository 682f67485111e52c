cmake_minimum_required(VERSION 3.0.2)
project(flykites_msgs)

find_package(catkin REQUIRED COMPONENTS message_generation std_msgs geometry_msgs nav_msgs)

add_message_files(FILES
  NamedTime.msg
  PlanEvent.msg
  RobotState.msg
  TaskNews.msg
  OperatorState.msg
  RelayAssignment.msg
  RingChange.msg
  ChainPing.msg
  ChainNotice.msg
  DataExchange.msg
  MeetingAgreement.msg
  RadioPacket.msg
  Neighbours.msg
  MissionStatus.msg
  TaskDetection.msg
  AgentEvent.msg
)

add_service_files(FILES
  ConfirmTask.srv
  SetTaskDuration.srv
  DeclareTaskDone.srv
  RejectTask.srv
  MoveOperator.srv
)

generate_messages(DEPENDENCIES std_msgs geometry_msgs nav_msgs)

catkin_package(CATKIN_DEPENDS message_runtime std_msgs geometry_msgs nav_msgs)
