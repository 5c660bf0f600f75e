<!-- The vessel computer: the USV reference controller on VRX's topics.
     Respawned when it exits (a killed node, a restarted roscore: rosrust
     cannot register again, so the node exits and comes back). -->
<launch>
  <arg name="launch_prefix" default="" doc="prepended to each node's command line (gdb -ex run --args, nice -n -5, env VAR=value)"/>
  <arg name="config" default="" doc="TOML config file (empty: built-in defaults)"/>
  <arg name="out" default="" doc="a directory: every input and output recorded in usv_node.mcap (usv_node-1.mcap after a respawn, ...)"/>
  <arg name="record" default="false" doc="also rosbag record every topic into out/vessel.bag (beside usv_node.mcap)"/>
  <arg name="datum" default="" doc="[lat, lon] of the local ENU origin (empty: /tether_team/datum, else the first fix)"/>
  <node pkg="tether_team" type="usv_node" name="usv_node" launch-prefix="$(arg launch_prefix)" output="screen"
        respawn="true" respawn_delay="1">
    <param name="config" value="$(arg config)"/>
    <param name="out" value="$(arg out)"/>
    <rosparam param="datum" if="$(eval datum != '')" subst_value="true">$(arg datum)</rosparam>
  </node>
  <node if="$(arg record)" pkg="rosbag" type="record" name="vessel_rosbag" args="--all --lz4 -O $(arg out)/vessel.bag" output="log"/>
</launch>
