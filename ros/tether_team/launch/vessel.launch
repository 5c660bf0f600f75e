<!-- The vessel computer: the USV reference controller on VRX's topics. -->
<launch>
  <arg name="config" default="" doc="TOML config file (empty: built-in defaults)"/>
  <arg name="datum" default="" doc="[lat, lon] of the local ENU origin (empty: the first fix)"/>
  <node pkg="tether_team" type="usv_node" name="usv_node" output="screen" required="true">
    <param name="config" value="$(arg config)"/>
    <rosparam param="datum" if="$(eval datum != '')" subst_value="true">$(arg datum)</rosparam>
  </node>
</launch>
