<?xml version="1.0"?>
<package format="2">
  <name>tether_team</name>
  <version>0.1.0</version>
  <description>
    A UAV and a USV tethered to one floating object move it along a path:
    the vessel node (USV reference controller), the commander (mission and
    MPC) and a simulated world on VRX's topics. Built with cargo, not catkin;
    scripts/ros-install links the nodes into this package.
  </description>
  <maintainer email="tether-team@example.invalid">tether-team</maintainer>
  <license>MIT OR Apache-2.0</license>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
</package>
