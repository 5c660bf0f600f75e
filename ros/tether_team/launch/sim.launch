<!-- The whole system closed loop on one machine: the simulated world
     (and, in team mode, its UAV as a PX4 over MAVLink, sending from 14580
     to 14540 as PX4 SITL does), the vessel and the commander, talking
     through ROS topics and MAVLink only. Runs the mission to its end and
     exits; with out:=DIR the commander writes run.mcap and summary.json
     there, the vessel usv_node.mcap (every input, for replay) and the
     world truth.json. -->
<launch>
  <arg name="launch_prefix" default="" doc="prepended to each node's command line (gdb -ex run --args, nice -n -5, env VAR=value)"/>
  <arg name="config" default=""/>
  <arg name="mission" default="" doc="mission TOML (empty: the paper's circle)"/>
  <arg name="mode" default="usv-only" doc="usv-only or team"/>
  <arg name="seed" default="1"/>
  <arg name="autostart" default="true"/>
  <arg name="out" default=""/>
  <arg name="record" default="false" doc="rosbag record every topic into out/vessel.bag too"/>
  <arg name="uav_link" default="udpin:0.0.0.0:14540" doc="the commander's side of the UAV's MAVLink link"/>
  <arg name="vehicle_link" default="udpout:127.0.0.1:14540" doc="the simulated PX4's side: where it sends (or serial:PATH:BAUD)"/>
  <arg name="vehicle_bind" default="0.0.0.0:14580" doc="where the simulated PX4 sends from (udpout)"/>
  <arg name="vehicle_radio_latency" default="0.0" doc="the simulated radio's latency each way, s"/>
  <node pkg="tether_team" type="sim_node" name="sim_node" launch-prefix="$(arg launch_prefix)" output="screen" required="true">
    <param name="config" value="$(arg config)"/>
    <param name="mission" value="$(arg mission)"/>
    <param name="mode" value="$(arg mode)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="out" value="$(arg out)"/>
    <param name="uav_link" value="$(arg vehicle_link)"/>
    <param name="uav_bind" value="$(arg vehicle_bind)"/>
    <param name="uav_radio_latency" value="$(arg vehicle_radio_latency)"/>
  </node>
  <include file="$(find tether_team)/launch/vessel.launch">
    <arg name="config" value="$(arg config)"/>
    <arg name="out" value="$(arg out)"/>
    <arg name="record" value="$(arg record)"/>
    <arg name="launch_prefix" value="$(arg launch_prefix)"/>
  </include>
  <include file="$(find tether_team)/launch/commander.launch">
    <arg name="config" value="$(arg config)"/>
    <arg name="launch_prefix" value="$(arg launch_prefix)"/>
    <arg name="mission" value="$(arg mission)"/>
    <arg name="mode" value="$(arg mode)"/>
    <arg name="autostart" value="$(arg autostart)"/>
    <arg name="out" value="$(arg out)"/>
    <arg name="uav_link" value="$(arg uav_link)"/>
  </include>
</launch>
