<!-- One FlyKites robot node in namespace robot_<id> (its topics: /robot_<id>/...). -->
<launch>
  <arg name="id" doc="robot index 1..N"/>
  <arg name="robots" default="8" doc="fleet size N"/>
  <arg name="seed" default="0"/>
  <arg name="config" default="$(dirname)/../../config/flykites.yaml"/>
  <arg name="pose_source" default="odom" doc="odom (stand-in) or tf (map -> robot_i/base_link)"/>
  <arg name="map_offset" default="[0.0, 0.0]" doc="origin of the robot's map frame in the mission frame [m]"/>
  <arg name="input_wait_s" default="0.1" doc="wall seconds a step waits for its pose and radio neighbours"/>
  <group ns="robot_$(arg id)">
    <node pkg="flykites" type="flykites_robot" name="flykites_robot" output="log">
      <param name="name" value="robot_$(arg id)"/>
      <param name="robots" value="$(arg robots)"/>
      <param name="seed" value="$(arg seed)"/>
      <param name="config" value="$(arg config)"/>
      <param name="pose_source" value="$(arg pose_source)"/>
      <param name="input_wait_s" value="$(arg input_wait_s)"/>
      <rosparam param="map_offset" subst_value="true">$(arg map_offset)</rosparam>
    </node>
  </group>
</launch>
