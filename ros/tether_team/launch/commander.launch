<!-- The mission commander (MPC at 10 Hz). Start with: rosservice call /tether_team/start -->
<launch>
  <arg name="config" default=""/>
  <arg name="mission" default="" doc="mission TOML (empty: the paper's circle)"/>
  <arg name="mode" default="usv-only"/>
  <arg name="autostart" default="false"/>
  <arg name="uav_link" default="" doc="team mode: the UAV's MAVLink URL, e.g. udpin:0.0.0.0:14540"/>
  <arg name="uav_arm" default="false"/>
  <node pkg="tether_team" type="commander_node" name="commander_node" output="screen" required="true">
    <param name="config" value="$(arg config)"/>
    <param name="mission" value="$(arg mission)"/>
    <param name="mode" value="$(arg mode)"/>
    <param name="autostart" value="$(arg autostart)"/>
    <param name="uav_link" value="$(arg uav_link)"/>
    <param name="uav_arm" value="$(arg uav_arm)"/>
  </node>
</launch>
