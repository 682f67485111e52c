<?xml version="1.0"?>
<package format="2">
  <name>flykites</name>
  <version>0.1.0</version>
  <description>
    Human-centric interactive multi-robot exploration and assistance under limited
    communication: the algorithms (ROS-free Python library) and their rospy nodes.
  </description>
  <maintainer email="maintainers@flykites.org">FlyKites maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>

  <exec_depend>rospy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>move_base_msgs</exec_depend>
  <exec_depend>actionlib</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
  <exec_depend>interactive_markers</exec_depend>
  <exec_depend>flykites_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
</package>
