<!-- The whole system closed loop on one machine: simulated world, vessel and
     commander, talking through ROS topics only. -->
<launch>
  <arg name="config" default=""/>
  <arg name="mission" default="" doc="mission TOML (empty: the paper's circle)"/>
  <arg name="mode" default="usv-only"/>
  <arg name="seed" default="1"/>
  <arg name="autostart" default="true"/>
  <node pkg="tether_team" type="sim_node" name="sim_node" output="screen" required="true">
    <param name="config" value="$(arg config)"/>
    <param name="mission" value="$(arg mission)"/>
    <param name="mode" value="$(arg mode)"/>
    <param name="seed" value="$(arg seed)"/>
  </node>
  <include file="$(find tether_team)/launch/vessel.launch">
    <arg name="config" value="$(arg config)"/>
  </include>
  <include file="$(find tether_team)/launch/commander.launch">
    <arg name="config" value="$(arg config)"/>
    <arg name="mission" value="$(arg mission)"/>
    <arg name="mode" value="$(arg mode)"/>
    <arg name="autostart" value="$(arg autostart)"/>
  </include>
</launch>
