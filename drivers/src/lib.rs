//! ROS 1 and MAVLink drivers (issues 5 and 6). Not built yet: empty placeholder.
