//! ROS messages <-> `hal` and `team-mpc` types. Pure functions, no I/O:
//! every bad field (NaN, infinities, wrong frame, empty arrays) gives a
//! [`ConvertError`], never a panic.

use hal::{
    EnuPoint, EnuVector, GeodeticPosition, GnssFix, GnssStatus, ImuSample, ObjectFix, Quaternion,
    Timestamp, UsvState,
};
use mission::vessel::TrackPose;

use super::msgs::{
    geometry_msgs, nav_msgs, sensor_msgs, std_msgs, std_srvs, trajectory_msgs, visualization_msgs,
};

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConvertError {
    #[error("{field} is not finite")]
    NotFinite { field: &'static str },
    #[error("{field} = {value} is outside {allowed}")]
    OutOfRange {
        field: &'static str,
        value: f64,
        allowed: &'static str,
    },
    #[error("the IMU gives no orientation (orientation_covariance[0] = -1)")]
    NoOrientation,
    #[error("quaternion has zero length")]
    ZeroQuaternion,
    #[error("frame '{got}' where '{want}' is expected")]
    WrongFrame { got: String, want: String },
    #[error("path stamps do not increase (pose {index})")]
    StampsNotIncreasing { index: usize },
}

fn finite(field: &'static str, v: f64) -> Result<f64, ConvertError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ConvertError::NotFinite { field })
    }
}

/// ROS time (wall clock since the Unix epoch) as a `hal` timestamp.
pub fn stamp(t: rosrust::Time) -> Timestamp {
    Timestamp::from_nanos(u64::from(t.sec) * 1_000_000_000 + u64::from(t.nsec))
}

/// A `hal` timestamp as ROS time (saturates past 2106).
pub fn ros_time(t: Timestamp) -> rosrust::Time {
    let ns = t.as_nanos();
    rosrust::Time {
        sec: u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX),
        nsec: u32::try_from(ns % 1_000_000_000).unwrap_or(0),
    }
}

/// A reading stamped further ahead of our clock than this was stamped by a
/// clock that disagrees with ours (a sender whose host clock stepped
/// forward): it is taken at its receipt. Behind is latency, and kept.
pub const MAX_STAMP_AHEAD_S: f64 = 0.5;

/// The message's stamp, or `received` when the sender left it at zero or
/// stamped it ahead of us (counted, logged at powers of two).
fn stamp_or(h: &std_msgs::Header, received: Timestamp) -> Timestamp {
    static AHEAD: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    if h.stamp.sec == 0 && h.stamp.nsec == 0 {
        return received;
    }
    let t = stamp(h.stamp);
    let ahead_s = t.saturating_since(received).as_secs_f64();
    if ahead_s <= MAX_STAMP_AHEAD_S {
        return t;
    }
    let n = AHEAD.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
    if n.is_power_of_two() {
        tracing::warn!(
            ahead_s,
            count = n,
            "a reading stamped ahead of this host's clock (clocks disagree: see chrony in docs/field.md); taken at its receipt"
        );
    }
    received
}

pub fn header(t: Timestamp, frame_id: &str) -> std_msgs::Header {
    std_msgs::Header {
        seq: 0,
        stamp: ros_time(t),
        frame_id: frame_id.to_owned(),
    }
}

/// sensor_msgs/NavSatFix -> GnssFix. A status of NO_FIX converts (as
/// `GnssStatus::NoFix`); the estimator decides what to do with it.
pub fn gnss_fix(m: &sensor_msgs::NavSatFix, received: Timestamp) -> Result<GnssFix, ConvertError> {
    let lat = finite("latitude", m.latitude)?;
    let lon = finite("longitude", m.longitude)?;
    let alt = finite("altitude", m.altitude)?;
    if !(-90.0..=90.0).contains(&lat) {
        return Err(ConvertError::OutOfRange {
            field: "latitude",
            value: lat,
            allowed: "[-90, 90] degrees",
        });
    }
    if !(-180.0..=180.0).contains(&lon) {
        return Err(ConvertError::OutOfRange {
            field: "longitude",
            value: lon,
            allowed: "[-180, 180] degrees",
        });
    }
    let status = GnssStatus::from_nav_sat_status(m.status.status);
    // Unknown covariance (type 0) or a bad one: zeros, so the estimator
    // uses its configured noise.
    let known =
        m.position_covariance_type > 0 && m.position_covariance.iter().all(|v| v.is_finite());
    let covariance_enu_m2 = if known {
        m.position_covariance
    } else {
        [0.0; 9]
    };
    Ok(GnssFix {
        stamp: stamp_or(&m.header, received),
        position: GeodeticPosition {
            latitude_deg: lat,
            longitude_deg: lon,
            altitude_m: alt,
        },
        covariance_enu_m2,
        status,
    })
}

pub fn navsatfix(f: &GnssFix, frame_id: &str) -> sensor_msgs::NavSatFix {
    let status = f.status.nav_sat_status();
    sensor_msgs::NavSatFix {
        header: header(f.stamp, frame_id),
        status: sensor_msgs::NavSatStatus { status, service: 1 },
        latitude: f.position.latitude_deg,
        longitude: f.position.longitude_deg,
        altitude: f.position.altitude_m,
        position_covariance: f.covariance_enu_m2,
        // COVARIANCE_TYPE_DIAGONAL_KNOWN when we know it.
        position_covariance_type: if f.covariance_enu_m2[0] > 0.0 { 2 } else { 0 },
    }
}

fn quaternion(q: &geometry_msgs::Quaternion) -> Result<Quaternion, ConvertError> {
    let (w, x, y, z) = (
        finite("orientation.w", q.w)?,
        finite("orientation.x", q.x)?,
        finite("orientation.y", q.y)?,
        finite("orientation.z", q.z)?,
    );
    // Scaled by the largest component first: squares of huge values overflow.
    let m = w.abs().max(x.abs()).max(y.abs()).max(z.abs());
    if m < 1e-9 {
        return Err(ConvertError::ZeroQuaternion);
    }
    let (w, x, y, z) = (w / m, x / m, y / m, z / m);
    let n = (w * w + x * x + y * y + z * z).sqrt();
    Ok(Quaternion {
        w: w / n,
        x: x / n,
        y: y / n,
        z: z / n,
    })
}

fn ros_quaternion(q: &Quaternion) -> geometry_msgs::Quaternion {
    geometry_msgs::Quaternion {
        x: q.x,
        y: q.y,
        z: q.z,
        w: q.w,
    }
}

pub fn yaw_quaternion(yaw_rad: f64) -> geometry_msgs::Quaternion {
    ros_quaternion(&Quaternion::from_euler(0.0, 0.0, yaw_rad))
}

/// sensor_msgs/Imu (orientation in ENU, rates and acceleration in FLU, as
/// REP 103/145 say) -> ImuSample. An IMU without orientation is refused: the
/// boat's heading comes from it.
pub fn imu_sample(m: &sensor_msgs::Imu, received: Timestamp) -> Result<ImuSample, ConvertError> {
    if m.orientation_covariance[0] == -1.0 {
        return Err(ConvertError::NoOrientation);
    }
    let orientation = quaternion(&m.orientation)?;
    let w = &m.angular_velocity;
    let a = &m.linear_acceleration;
    let angular_velocity_rad_s = [
        finite("angular_velocity.x", w.x)?,
        finite("angular_velocity.y", w.y)?,
        finite("angular_velocity.z", w.z)?,
    ];
    let linear_acceleration_m_s2 = [
        finite("linear_acceleration.x", a.x)?,
        finite("linear_acceleration.y", a.y)?,
        finite("linear_acceleration.z", a.z)?,
    ];
    let clean = |c: &[f64; 9]| {
        if c.iter().all(|v| v.is_finite()) {
            *c
        } else {
            [0.0; 9]
        }
    };
    Ok(ImuSample {
        stamp: stamp_or(&m.header, received),
        orientation,
        orientation_covariance: clean(&m.orientation_covariance),
        angular_velocity_rad_s,
        angular_velocity_covariance: clean(&m.angular_velocity_covariance),
        linear_acceleration_m_s2,
        linear_acceleration_covariance: clean(&m.linear_acceleration_covariance),
    })
}

pub fn imu_msg(s: &ImuSample, frame_id: &str) -> sensor_msgs::Imu {
    let [wx, wy, wz] = s.angular_velocity_rad_s;
    let [ax, ay, az] = s.linear_acceleration_m_s2;
    sensor_msgs::Imu {
        header: header(s.stamp, frame_id),
        orientation: ros_quaternion(&s.orientation),
        orientation_covariance: s.orientation_covariance,
        angular_velocity: geometry_msgs::Vector3 {
            x: wx,
            y: wy,
            z: wz,
        },
        angular_velocity_covariance: s.angular_velocity_covariance,
        linear_acceleration: geometry_msgs::Vector3 {
            x: ax,
            y: ay,
            z: az,
        },
        linear_acceleration_covariance: s.linear_acceleration_covariance,
    }
}

fn point(p: &geometry_msgs::Point) -> Result<EnuPoint, ConvertError> {
    Ok(EnuPoint::new(
        finite("position.x", p.x)?,
        finite("position.y", p.y)?,
        finite("position.z", p.z)?,
    ))
}

pub fn ros_point(p: EnuPoint) -> geometry_msgs::Point {
    geometry_msgs::Point {
        x: p.x,
        y: p.y,
        z: p.z,
    }
}

fn check_frame(h: &std_msgs::Header, world_frame: &str) -> Result<(), ConvertError> {
    // An empty frame is taken as the world frame (many simple publishers).
    let f = h.frame_id.trim_start_matches('/');
    if f.is_empty() || f == world_frame.trim_start_matches('/') {
        Ok(())
    } else {
        Err(ConvertError::WrongFrame {
            got: h.frame_id.clone(),
            want: world_frame.to_owned(),
        })
    }
}

/// geometry_msgs/PointStamped in the world ENU frame -> ObjectFix with an
/// unknown covariance (zeros).
pub fn object_fix(
    m: &geometry_msgs::PointStamped,
    world_frame: &str,
    received: Timestamp,
) -> Result<ObjectFix, ConvertError> {
    check_frame(&m.header, world_frame)?;
    Ok(ObjectFix {
        stamp: stamp_or(&m.header, received),
        position: point(&m.point)?,
        covariance_m2: [0.0; 9],
        velocity: None,
        velocity_variance_m2_s2: 0.0,
    })
}

/// geometry_msgs/TwistStamped in the world ENU frame (a GNSS receiver's
/// Doppler velocity, as nmea_navsat_driver's `vel`) -> stamp and velocity.
pub fn object_velocity(
    m: &geometry_msgs::TwistStamped,
    world_frame: &str,
    received: Timestamp,
) -> Result<(Timestamp, EnuVector), ConvertError> {
    check_frame(&m.header, world_frame)?;
    let v = &m.twist.linear;
    let v = EnuVector::new(
        finite("twist.linear.x", v.x)?,
        finite("twist.linear.y", v.y)?,
        finite("twist.linear.z", v.z)?,
    );
    if v.norm() > 50.0 {
        return Err(ConvertError::OutOfRange {
            field: "twist.linear",
            value: v.norm(),
            allowed: "a speed up to 50 m/s",
        });
    }
    Ok((stamp_or(&m.header, received), v))
}

/// A linear velocity as a twist (no rotation).
fn twist(v: EnuVector) -> geometry_msgs::Twist {
    geometry_msgs::Twist {
        linear: geometry_msgs::Vector3 {
            x: v.x,
            y: v.y,
            z: v.z,
        },
        angular: geometry_msgs::Vector3::default(),
    }
}

pub fn twist_stamped(t: Timestamp, v: EnuVector, frame: &str) -> geometry_msgs::TwistStamped {
    geometry_msgs::TwistStamped {
        header: header(t, frame),
        twist: twist(v),
    }
}

/// The USV as nav_msgs/Odometry reports it: pose in the world frame, twist
/// in the body frame (REP 105: the twist is in `child_frame_id`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Odom {
    pub stamp: Timestamp,
    pub usv: UsvState,
    /// Horizontal position variance (x + y), m^2.
    pub position_variance_m2: f64,
}

pub fn odom(
    m: &nav_msgs::Odometry,
    world_frame: &str,
    received: Timestamp,
) -> Result<Odom, ConvertError> {
    check_frame(&m.header, world_frame)?;
    let p = point(&m.pose.pose.position)?;
    let q = quaternion(&m.pose.pose.orientation)?;
    let t = &m.twist.twist;
    Ok(Odom {
        stamp: stamp_or(&m.header, received),
        usv: UsvState {
            position: p,
            yaw_rad: q.yaw_rad(),
            surge_m_s: finite("twist.linear.x", t.linear.x)?,
            sway_m_s: finite("twist.linear.y", t.linear.y)?,
            yaw_rate_rad_s: finite("twist.angular.z", t.angular.z)?,
        },
        position_variance_m2: finite(
            "pose.covariance",
            m.pose.covariance[0] + m.pose.covariance[7],
        )?,
    })
}

pub fn odometry_msg(o: &Odom, world_frame: &str, body_frame: &str) -> nav_msgs::Odometry {
    let mut pose_cov = [0.0; 36];
    let v = (o.position_variance_m2 / 2.0).max(0.0);
    pose_cov[0] = v;
    pose_cov[7] = v;
    nav_msgs::Odometry {
        header: header(o.stamp, world_frame),
        child_frame_id: body_frame.to_owned(),
        pose: geometry_msgs::PoseWithCovariance {
            pose: geometry_msgs::Pose {
                position: ros_point(o.usv.position),
                orientation: yaw_quaternion(o.usv.yaw_rad),
            },
            covariance: pose_cov,
        },
        twist: geometry_msgs::TwistWithCovariance {
            twist: geometry_msgs::Twist {
                linear: geometry_msgs::Vector3 {
                    x: o.usv.surge_m_s,
                    y: o.usv.sway_m_s,
                    z: 0.0,
                },
                angular: geometry_msgs::Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: o.usv.yaw_rate_rad_s,
                },
            },
            covariance: [0.0; 36],
        },
    }
}

/// nav_msgs/Path -> track points with strictly increasing stamps. An empty
/// path is valid: it means "stop".
pub fn track(m: &nav_msgs::Path, world_frame: &str) -> Result<Vec<TrackPose>, ConvertError> {
    check_frame(&m.header, world_frame)?;
    let mut out: Vec<TrackPose> = Vec::with_capacity(m.poses.len());
    for (i, p) in m.poses.iter().enumerate() {
        check_frame(&p.header, world_frame)?;
        let pos = point(&p.pose.position)?;
        let q = quaternion(&p.pose.orientation)?;
        let t = stamp(p.header.stamp);
        if out.last().is_some_and(|l| t <= l.stamp) {
            return Err(ConvertError::StampsNotIncreasing { index: i });
        }
        out.push(TrackPose {
            stamp: t,
            x_m: pos.x,
            y_m: pos.y,
            yaw_rad: q.yaw_rad(),
        });
    }
    Ok(out)
}

pub fn path_msg(stamp_now: Timestamp, points: &[TrackPose], world_frame: &str) -> nav_msgs::Path {
    nav_msgs::Path {
        header: header(stamp_now, world_frame),
        poses: points
            .iter()
            .map(|p| geometry_msgs::PoseStamped {
                header: header(p.stamp, world_frame),
                pose: geometry_msgs::Pose {
                    position: geometry_msgs::Point {
                        x: p.x_m,
                        y: p.y_m,
                        z: 0.0,
                    },
                    orientation: yaw_quaternion(p.yaw_rad),
                },
            })
            .collect(),
    }
}

pub fn pose_stamped(
    t: Timestamp,
    p: EnuPoint,
    yaw_rad: f64,
    frame: &str,
) -> geometry_msgs::PoseStamped {
    geometry_msgs::PoseStamped {
        header: header(t, frame),
        pose: geometry_msgs::Pose {
            position: ros_point(p),
            orientation: yaw_quaternion(yaw_rad),
        },
    }
}

/// geometry_msgs/PoseStamped -> its stamp and position (the orientation
/// checked, then left).
pub fn pose(m: &geometry_msgs::PoseStamped) -> Result<(Timestamp, EnuPoint), ConvertError> {
    quaternion(&m.pose.orientation)?;
    Ok((stamp(m.header.stamp), point(&m.pose.position)?))
}

pub fn point_stamped(t: Timestamp, p: EnuPoint, frame: &str) -> geometry_msgs::PointStamped {
    geometry_msgs::PointStamped {
        header: header(t, frame),
        point: ros_point(p),
    }
}

/// A thrust command in VRX's normalised range [-1, 1].
pub fn thrust_cmd(v: f64) -> std_msgs::Float32 {
    #[allow(clippy::cast_possible_truncation)]
    let data = if v.is_finite() {
        v.clamp(-1.0, 1.0) as f32
    } else {
        0.0
    };
    std_msgs::Float32 { data }
}

/// A received thrust command, checked: non-finite is refused, outside
/// [-1, 1] is refused (VRX clamps; we would rather know).
pub fn thrust_value(m: &std_msgs::Float32) -> Result<f64, ConvertError> {
    let v = f64::from(m.data);
    let v = finite("data", v)?;
    if (-1.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(ConvertError::OutOfRange {
            field: "data",
            value: v,
            allowed: "[-1, 1]",
        })
    }
}

/// The joints of a thrust plan, in this order.
pub const THRUSTER_JOINTS: [&str; 2] = ["port_thruster", "starboard_thruster"];

/// The MPC's planned thrust per track pose as trajectory_msgs/JointTrajectory:
/// joints `port_thruster`, `starboard_thruster`, effort in newtons,
/// `time_from_start` from the header stamp (the plan's time).
pub fn thrust_plan_msg(
    plan_stamp: Timestamp,
    points: &[(f64, hal::ThrustCommand)],
    frame: &str,
) -> trajectory_msgs::JointTrajectory {
    trajectory_msgs::JointTrajectory {
        header: header(plan_stamp, frame),
        joint_names: THRUSTER_JOINTS.iter().map(|s| (*s).to_owned()).collect(),
        points: points
            .iter()
            .map(|(t, c)| trajectory_msgs::JointTrajectoryPoint {
                effort: vec![c.port_n, c.starboard_n],
                time_from_start: rosrust::Duration::from_nanos(
                    i64::try_from(Timestamp::from_secs_f64(*t).as_nanos()).unwrap_or(i64::MAX),
                ),
                ..Default::default()
            })
            .collect(),
    }
}

/// A thrust plan back: its stamp and the thrust per point.
pub fn thrust_plan(
    m: &trajectory_msgs::JointTrajectory,
) -> Result<(Timestamp, Vec<hal::ThrustCommand>), ConvertError> {
    let names: Vec<&str> = m.joint_names.iter().map(String::as_str).collect();
    if names != THRUSTER_JOINTS {
        return Err(ConvertError::WrongFrame {
            got: names.join(","),
            want: THRUSTER_JOINTS.join(","),
        });
    }
    let mut out = Vec::with_capacity(m.points.len());
    for p in &m.points {
        match p.effort.as_slice() {
            [a, b] => out.push(hal::ThrustCommand {
                port_n: finite("effort[0]", *a)?,
                starboard_n: finite("effort[1]", *b)?,
            }),
            _ => {
                return Err(ConvertError::OutOfRange {
                    field: "effort.len()",
                    value: p.effort.len() as f64,
                    allowed: "2 (port, starboard)",
                })
            }
        }
    }
    Ok((stamp(m.header.stamp), out))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stamp_ahead_of_our_clock_is_taken_at_receipt_and_latency_is_kept() {
        let received = Timestamp::from_secs_f64(1000.0);
        let at = |s: f64| std_msgs::Header {
            seq: 0,
            stamp: ros_time(Timestamp::from_secs_f64(s)),
            frame_id: String::new(),
        };
        assert_eq!(stamp_or(&at(1005.0), received), received);
        let near = Timestamp::from_secs_f64(1000.2);
        assert_eq!(stamp_or(&at(1000.2), received), near);
        let late = Timestamp::from_secs_f64(995.0);
        assert_eq!(stamp_or(&at(995.0), received), late);
    }

    fn fix() -> sensor_msgs::NavSatFix {
        sensor_msgs::NavSatFix {
            latitude: -33.7,
            longitude: 150.7,
            position_covariance: [0.09, 0.0, 0.0, 0.0, 0.09, 0.0, 0.0, 0.0, 0.25],
            position_covariance_type: 2,
            ..Default::default()
        }
    }

    #[test]
    fn navsatfix_checks_and_round_trips() {
        let t = Timestamp::from_secs_f64(5.0);
        let f = gnss_fix(&fix(), t).unwrap();
        assert_eq!(f.stamp, t, "a zero stamp takes the receive time");
        assert_eq!(f.status, GnssStatus::Fix);
        let back = gnss_fix(&navsatfix(&f, "gps"), t).unwrap();
        assert_eq!(back.position, f.position);
        for bad in [
            sensor_msgs::NavSatFix {
                latitude: f64::NAN,
                ..fix()
            },
            sensor_msgs::NavSatFix {
                longitude: 200.0,
                ..fix()
            },
            sensor_msgs::NavSatFix {
                altitude: f64::INFINITY,
                ..fix()
            },
        ] {
            assert!(gnss_fix(&bad, t).is_err());
        }
        let unknown = sensor_msgs::NavSatFix {
            position_covariance_type: 0,
            ..fix()
        };
        assert_eq!(gnss_fix(&unknown, t).unwrap().covariance_enu_m2, [0.0; 9]);
    }

    #[test]
    fn imu_needs_orientation_and_finite_values() {
        let t = Timestamp::from_secs_f64(1.0);
        let mut m = sensor_msgs::Imu::default();
        m.orientation.w = 2.0; // not unit: normalised
        let s = imu_sample(&m, t).unwrap();
        assert!((s.orientation.w - 1.0).abs() < 1e-12);
        let mut none = m.clone();
        none.orientation_covariance[0] = -1.0;
        assert_eq!(imu_sample(&none, t), Err(ConvertError::NoOrientation));
        let mut zero = m.clone();
        zero.orientation.w = 0.0;
        assert_eq!(imu_sample(&zero, t), Err(ConvertError::ZeroQuaternion));
        let mut nan = m;
        nan.angular_velocity.z = f64::NAN;
        assert!(imu_sample(&nan, t).is_err());
    }

    #[test]
    fn paths_need_increasing_stamps_and_the_world_frame() {
        let pts: Vec<TrackPose> = (0..3)
            .map(|i| TrackPose {
                stamp: Timestamp::from_secs_f64(10.0 + f64::from(i)),
                x_m: f64::from(i),
                y_m: 0.0,
                yaw_rad: 0.5,
            })
            .collect();
        let m = path_msg(pts[0].stamp, &pts, "map");
        let back = track(&m, "map").unwrap();
        assert_eq!(back.len(), 3);
        assert!((back[2].yaw_rad - 0.5).abs() < 1e-12 && back[2].stamp == pts[2].stamp);
        assert!(matches!(
            track(&m, "odom"),
            Err(ConvertError::WrongFrame { .. })
        ));
        let mut dup = m.clone();
        dup.poses[2].header.stamp = dup.poses[1].header.stamp;
        assert_eq!(
            track(&dup, "map"),
            Err(ConvertError::StampsNotIncreasing { index: 2 })
        );
        let mut nan = m;
        nan.poses[1].pose.position.x = f64::NAN;
        assert!(track(&nan, "map").is_err());
        assert!(track(&path_msg(pts[0].stamp, &[], "map"), "map")
            .unwrap()
            .is_empty());
    }

    #[test]
    fn thrust_values_are_checked_both_ways() {
        assert_eq!(thrust_cmd(f64::NAN).data, 0.0);
        assert_eq!(thrust_cmd(3.0).data, 1.0);
        assert!(thrust_value(&std_msgs::Float32 { data: 1.5 }).is_err());
        assert!(thrust_value(&std_msgs::Float32 { data: f32::NAN }).is_err());
        assert_eq!(
            thrust_value(&std_msgs::Float32 { data: -0.5 }).unwrap(),
            -0.5
        );
        let plan = [
            (
                0.0,
                hal::ThrustCommand {
                    port_n: 10.0,
                    starboard_n: -5.0,
                },
            ),
            (0.1, hal::ThrustCommand::ZERO),
        ];
        let m = thrust_plan_msg(Timestamp::from_secs_f64(3.0), &plan, "map");
        let (t, back) = thrust_plan(&m).unwrap();
        assert_eq!(t, Timestamp::from_secs_f64(3.0));
        assert_eq!(back[0].starboard_n, -5.0);
        let mut short = m;
        short.points[0].effort.pop();
        assert!(thrust_plan(&short).is_err());
    }

    #[test]
    fn odometry_round_trips_in_enu() {
        let o = Odom {
            stamp: Timestamp::from_secs_f64(2.0),
            usv: UsvState {
                position: EnuPoint::new(1.0, 10.0, 0.0),
                yaw_rad: 1.0,
                surge_m_s: 0.8,
                sway_m_s: -0.1,
                yaw_rate_rad_s: 0.05,
            },
            position_variance_m2: 0.2,
        };
        let m = odometry_msg(&o, "map", "wamv/base_link");
        let back = odom(&m, "map", Timestamp::ZERO).unwrap();
        assert!((back.usv.yaw_rad - 1.0).abs() < 1e-12 && back.usv.position == o.usv.position);
        assert!(
            (back.usv.surge_m_s - 0.8).abs() < 1e-12
                && (back.position_variance_m2 - 0.2).abs() < 1e-12
        );
    }
}

pub fn float64(data: f64) -> std_msgs::Float64 {
    std_msgs::Float64 { data }
}

pub fn text(data: String) -> std_msgs::String {
    std_msgs::String { data }
}

pub fn trigger_response(success: bool, message: &str) -> std_srvs::TriggerRes {
    std_srvs::TriggerRes {
        success,
        message: message.to_owned(),
    }
}

/// The UAV as nav_msgs/Odometry: pose and twist both in the world frame
/// (the autopilot reports its velocity in its local frame, not the body's).
pub fn uav_odometry(
    t: Timestamp,
    p: EnuPoint,
    v: EnuVector,
    yaw_rad: f64,
    world_frame: &str,
) -> nav_msgs::Odometry {
    nav_msgs::Odometry {
        header: header(t, world_frame),
        child_frame_id: world_frame.to_owned(),
        pose: geometry_msgs::PoseWithCovariance {
            pose: geometry_msgs::Pose {
                position: ros_point(p),
                orientation: yaw_quaternion(yaw_rad),
            },
            covariance: [0.0; 36],
        },
        twist: geometry_msgs::TwistWithCovariance {
            twist: twist(v),
            covariance: [0.0; 36],
        },
    }
}

/// What RViz draws of the team.
#[derive(Debug, Clone, Copy)]
pub struct TeamPicture {
    pub usv: EnuPoint,
    pub object: EnuPoint,
    pub uav: Option<EnuPoint>,
}

/// The path (a polyline sampled once), the tethers and the three bodies.
pub fn markers(
    now: Timestamp,
    frame: &str,
    path: &[geometry_msgs::Point],
    team: &TeamPicture,
) -> visualization_msgs::MarkerArray {
    use visualization_msgs::Marker;
    let marker =
        |id: i32, kind: u8, scale: f64, rgb: [f32; 3], points: Vec<geometry_msgs::Point>| Marker {
            header: header(now, frame),
            ns: "tether_team".into(),
            id,
            type_: i32::from(kind),
            action: Marker::ADD as i32,
            pose: geometry_msgs::Pose {
                orientation: yaw_quaternion(0.0),
                ..Default::default()
            },
            scale: geometry_msgs::Vector3 {
                x: scale,
                y: scale,
                z: scale,
            },
            color: std_msgs::ColorRGBA {
                r: rgb[0],
                g: rgb[1],
                b: rgb[2],
                a: 1.0,
            },
            points,
            ..Default::default()
        };
    let o = ros_point(team.object);
    let mut tethers = vec![ros_point(team.usv), o.clone()];
    let mut bodies = vec![ros_point(team.usv), o.clone()];
    if let Some(u) = team.uav {
        tethers.extend([o, ros_point(u)]);
        bodies.push(ros_point(u));
    }
    visualization_msgs::MarkerArray {
        markers: vec![
            marker(0, Marker::LINE_STRIP, 0.2, [0.2, 0.6, 1.0], path.to_vec()),
            marker(1, Marker::LINE_LIST, 0.05, [0.9, 0.9, 0.2], tethers),
            marker(2, Marker::SPHERE_LIST, 1.0, [1.0, 0.3, 0.2], bodies),
        ],
    }
}
