<!-- The mission minus the robot nodes: parameters, the stand-in simulator, the radio,
     the operator, the monitor, and optionally rviz and rosbag. Included by
     cave.launch, emporium.launch and small.launch, which add one robot.launch per robot. -->
<launch>
  <arg name="world"/>
  <arg name="tasks" default=""/>
  <arg name="robots"/>
  <arg name="agents" doc="comma-separated radio agents: robot_1,...,robot_N,operator"/>
  <arg name="seed" default="0"/>
  <arg name="rate" default="10"/>
  <arg name="config" default="$(dirname)/../../config/flykites.yaml"/>
  <arg name="image_resolution" default="0.1"/>
  <arg name="out" default=""/>
  <arg name="events_out" default="" doc="agent events written by the monitor, one JSON object per line ('' = none)"/>
  <arg name="lockstep" default="true" doc="the clock waits for every agent's step (rate = upper bound)"/>
  <arg name="shutdown_on_done" default="false"/>
  <arg name="time_limit_s" default="6000"/>
  <arg name="scan_beams" default="360"/>
  <arg name="rviz" default="false"/>
  <arg name="record" default="false"/>
  <arg name="bag" default="flykites.bag"/>
  <arg name="record_duration" default="6000"/>
  <arg name="input_wait_s" default="0.1" doc="wall seconds an agent's step waits for its pose and radio neighbours"/>

  <!-- Nodes run in ~/.ros: a relative path is taken from the folder roslaunch was
       started in. '' (and tasks:=none) stay as they are. -->
  <arg name="pwd" value="$(optenv PWD .)"/>
  <arg name="world_path" value="$(eval arg('world') if arg('world').startswith('/') else arg('pwd') + '/' + arg('world'))"/>
  <arg name="tasks_path" value="$(eval arg('tasks') if arg('tasks') in ('', 'none') or arg('tasks').startswith('/') else arg('pwd') + '/' + arg('tasks'))"/>
  <arg name="out_path" value="$(eval arg('out') if arg('out') == '' or arg('out').startswith('/') else arg('pwd') + '/' + arg('out'))"/>
  <arg name="events_path" value="$(eval arg('events_out') if arg('events_out') == '' or arg('events_out').startswith('/') else arg('pwd') + '/' + arg('events_out'))"/>
  <arg name="bag_path" value="$(eval arg('bag') if arg('bag').startswith('/') else arg('pwd') + '/' + arg('bag'))"/>

  <param name="/use_sim_time" value="true"/>
  <!-- The nodes load the file by path like the embedded simulator; /flykites/* mirrors it. -->
  <param name="/flykites_config" value="$(arg config)"/>
  <rosparam file="$(arg config)" command="load"/>
  <!-- actionlib status at 1 Hz of sim time is enough (results carry the outcome). -->
  <param name="/actionlib_status_frequency" value="1.0"/>

  <node pkg="flykites" type="flykites_sim" name="flykites_sim" output="log">
    <param name="world" value="$(arg world_path)"/>
    <param name="tasks" value="$(arg tasks_path)"/>
    <param name="robots" value="$(arg robots)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="rate" value="$(arg rate)"/>
    <param name="image_resolution" value="$(arg image_resolution)"/>
    <param name="time_limit_s" value="$(arg time_limit_s)"/>
    <param name="scan_beams" value="$(arg scan_beams)"/>
    <param name="lockstep" value="$(arg lockstep)"/>
  </node>

  <node pkg="flykites" type="flykites_radio" name="flykites_radio" output="log">
    <param name="agents" value="$(arg agents)"/>
    <param name="neighbours_rate_hz" value="2.0"/>
  </node>

  <group ns="operator">
    <node pkg="flykites" type="flykites_operator" name="flykites_operator" output="log">
      <param name="robots" value="$(arg robots)"/>
      <param name="seed" value="$(arg seed)"/>
      <param name="tasks" value="$(arg tasks_path)"/>
      <param name="input_wait_s" value="$(arg input_wait_s)"/>
    </node>
  </group>

  <node pkg="flykites" type="flykites_monitor" name="flykites_monitor" output="log" required="true">
    <param name="robots" value="$(arg robots)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="out" value="$(arg out_path)"/>
    <param name="events_out" value="$(arg events_path)"/>
    <param name="shutdown_on_done" value="$(arg shutdown_on_done)"/>
    <param name="time_limit_s" value="$(arg time_limit_s)"/>
    <param name="tasks" value="$(arg tasks_path)"/>
    <param name="world_name" value="$(eval arg('world').split('/')[-1].rsplit('.', 1)[0])"/>
  </node>

  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz" args="-d $(dirname)/../../config/operator.rviz"/>

  <node if="$(arg record)" pkg="rosbag" type="record" name="record"
        args="-O $(arg bag_path) --lz4 --duration=$(arg record_duration) --regex '/clock|/world/.*|/flykites/.*|/operator/(odom|ground_truth|flykites/.*)|/robot_[0-9]+/(odom|ground_truth|map|detections|flykites/.*)'"/>
</launch>
