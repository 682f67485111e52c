<?xml version="1.0"?>
<package format="2">
  <name>flykites_msgs</name>
  <version>0.1.0</version>
  <description>
    Messages and services of FlyKites: one message per radio body of
    flykites.agents.packets, the radio envelope, and the operator's actions.
  </description>
  <maintainer email="maintainers@flykites.org">FlyKites maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>

  <build_depend>message_generation</build_depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>nav_msgs</depend>
  <exec_depend>message_runtime</exec_depend>
</package>
