//! The message types, generated at build time from `drivers/msg` (copies of
//! the standard definitions, so no ROS install is needed to build).
#![allow(clippy::all, missing_debug_implementations)]

rosrust::rosmsg_include!(
    std_msgs / Header,
    std_msgs / Float32,
    std_msgs / Float64,
    std_msgs / ColorRGBA,
    std_msgs / String,
    sensor_msgs / NavSatFix,
    sensor_msgs / NavSatStatus,
    sensor_msgs / Imu,
    geometry_msgs / Point,
    geometry_msgs / PointStamped,
    geometry_msgs / Pose,
    geometry_msgs / PoseStamped,
    geometry_msgs / PoseWithCovariance,
    geometry_msgs / Quaternion,
    geometry_msgs / Twist,
    geometry_msgs / TwistStamped,
    geometry_msgs / TwistWithCovariance,
    geometry_msgs / Vector3,
    nav_msgs / Path,
    nav_msgs / Odometry,
    visualization_msgs / Marker,
    visualization_msgs / MarkerArray,
    std_srvs / Trigger,
    trajectory_msgs / JointTrajectory,
    trajectory_msgs / JointTrajectoryPoint
);
