//! ROS messages and MAVLink setpoints/telemetry with bad numbers (NaN,
//! infinities, huge values), empty or ragged arrays and wrong frames: a
//! clear error, never a panic, and whatever converts is finite. No ROS or
//! MAVLink peer needed: these are the pure conversions at the driver edge.
#![allow(
    clippy::expect_used,
    clippy::unwrap_used,
    clippy::cast_possible_truncation
)]

use drivers::mavlink::wire::{local_position, setpoint_message, LocalOrigin};
use drivers::ros::convert;
use drivers::ros::msgs::{geometry_msgs, nav_msgs, sensor_msgs, std_msgs, trajectory_msgs};
use hal::{EnuPoint, EnuVector, Timestamp, UavSetpoint};
use proptest::prelude::*;

fn num() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -200.0f64..200.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1e300),
        1 => Just(-1e300),
        1 => Just(f64::MIN_POSITIVE),
        1 => Just(0.0),
        1 => any::<f64>(),
    ]
}

fn frame() -> impl Strategy<Value = String> {
    prop::sample::select(vec!["map", "", "odom", "wamv/base_link", "MAP", "map "])
        .prop_map(String::from)
}

fn header() -> impl Strategy<Value = std_msgs::Header> {
    (any::<u32>(), any::<u32>(), frame()).prop_map(|(sec, nsec, frame_id)| std_msgs::Header {
        seq: 0,
        stamp: rosrust::Time { sec, nsec },
        frame_id,
    })
}

fn quat() -> impl Strategy<Value = geometry_msgs::Quaternion> {
    (num(), num(), num(), num()).prop_map(|(x, y, z, w)| geometry_msgs::Quaternion { x, y, z, w })
}

fn point() -> impl Strategy<Value = geometry_msgs::Point> {
    (num(), num(), num()).prop_map(|(x, y, z)| geometry_msgs::Point { x, y, z })
}

fn vec3() -> impl Strategy<Value = geometry_msgs::Vector3> {
    (num(), num(), num()).prop_map(|(x, y, z)| geometry_msgs::Vector3 { x, y, z })
}

fn cov() -> impl Strategy<Value = [f64; 9]> {
    prop::array::uniform9(num())
}

fn pose_stamped() -> impl Strategy<Value = geometry_msgs::PoseStamped> {
    (header(), point(), quat()).prop_map(|(header, position, orientation)| {
        geometry_msgs::PoseStamped {
            header,
            pose: geometry_msgs::Pose {
                position,
                orientation,
            },
        }
    })
}

fn t0() -> Timestamp {
    Timestamp::from_secs_f64(100.0)
}

fn unit(q: &hal::Quaternion) -> bool {
    let n = (q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z).sqrt();
    (n - 1.0).abs() < 1e-9
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    #[test]
    fn navsatfix(h in header(), lat in num(), lon in num(), alt in num(), c in cov(),
                 ct in any::<u8>(), st in any::<i8>()) {
        let m = sensor_msgs::NavSatFix {
            header: h,
            status: sensor_msgs::NavSatStatus { status: st, service: 1 },
            latitude: lat,
            longitude: lon,
            altitude: alt,
            position_covariance: c,
            position_covariance_type: ct,
        };
        if let Ok(f) = convert::gnss_fix(&m, t0()) {
            prop_assert!(f.position.is_valid());
            prop_assert!(f.covariance_enu_m2.iter().all(|v| v.is_finite()));
        }
    }

    #[test]
    fn imu(h in header(), q in quat(), qc in cov(), w in vec3(), a in vec3()) {
        let m = sensor_msgs::Imu {
            header: h,
            orientation: q,
            orientation_covariance: qc,
            angular_velocity: w,
            angular_velocity_covariance: [0.0; 9],
            linear_acceleration: a,
            linear_acceleration_covariance: [0.0; 9],
        };
        if let Ok(s) = convert::imu_sample(&m, t0()) {
            prop_assert!(s.orientation.is_finite() && unit(&s.orientation), "{:?}", s.orientation);
            prop_assert!(s.angular_velocity_rad_s.iter().all(|v| v.is_finite()));
            prop_assert!(s.linear_acceleration_m_s2.iter().all(|v| v.is_finite()));
        }
    }

    #[test]
    fn object_point(h in header(), p in point()) {
        let m = geometry_msgs::PointStamped { header: h.clone(), point: p };
        match convert::object_fix(&m, "map", t0()) {
            Ok(f) => {
                // An empty frame is taken as the world frame (simple publishers).
                prop_assert!(h.frame_id == "map" || h.frame_id.is_empty(), "{}", h.frame_id);
                prop_assert!(f.position.is_finite());
            }
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
    }

    #[test]
    fn object_velocity(h in header(), v in vec3()) {
        let m = geometry_msgs::TwistStamped {
            header: h,
            twist: geometry_msgs::Twist { linear: v, angular: geometry_msgs::Vector3::default() },
        };
        if let Ok((_, v)) = convert::object_velocity(&m, "map", t0()) {
            prop_assert!(v.is_finite() && v.norm() <= 50.0);
        }
    }

    #[test]
    fn usv_path(h in header(), poses in prop::collection::vec(pose_stamped(), 0..30)) {
        let m = nav_msgs::Path { header: h, poses };
        if let Ok(track) = convert::track(&m, "map") {
            prop_assert!(track.iter().all(|p| p.x_m.is_finite() && p.y_m.is_finite() && p.yaw_rad.is_finite()));
            prop_assert!(track.windows(2).all(|w| w[0].stamp < w[1].stamp));
        }
    }

    #[test]
    fn odometry(h in header(), p in point(), q in quat(), v in vec3(), w in vec3()) {
        let mut m = nav_msgs::Odometry { header: h, ..Default::default() };
        m.pose.pose.position = p;
        m.pose.pose.orientation = q;
        m.twist.twist.linear = v;
        m.twist.twist.angular = w;
        if let Ok(o) = convert::odom(&m, "map", t0()) {
            prop_assert!(o.usv.is_finite());
        }
    }

    #[test]
    fn thrust_plan(names in prop::collection::vec(
                        prop::sample::select(vec!["port_thruster", "starboard_thruster", "x", ""]), 0..4),
                   points in prop::collection::vec(prop::collection::vec(num(), 0..4), 0..20)) {
        let m = trajectory_msgs::JointTrajectory {
            joint_names: names.iter().map(|s| (*s).to_owned()).collect(),
            points: points
                .into_iter()
                .map(|effort| trajectory_msgs::JointTrajectoryPoint { effort, ..Default::default() })
                .collect(),
            ..Default::default()
        };
        if let Ok((_, plan)) = convert::thrust_plan(&m) {
            prop_assert!(plan.iter().all(|c| c.port_n.is_finite() && c.starboard_n.is_finite()));
        }
    }

    #[test]
    fn thrust_command(v in num()) {
        let m = std_msgs::Float32 { data: v as f32 };
        if let Ok(x) = convert::thrust_value(&m) {
            prop_assert!(x.is_finite() && (-1.0..=1.0).contains(&x));
        }
        let out = convert::thrust_cmd(v).data;
        prop_assert!(out.is_finite() && (-1.0..=1.0).contains(&out), "{v} -> {out}");
    }

    #[test]
    fn mavlink_setpoint(p in (num(), num(), num()), v in prop::option::of((num(), num(), num())),
                        a in prop::option::of((num(), num(), num())), yaw in prop::option::of(num()),
                        o in (num(), num(), num())) {
        let sp = UavSetpoint {
            position: EnuPoint::new(p.0, p.1, p.2),
            velocity: v.map(|v| EnuVector::new(v.0, v.1, v.2)),
            acceleration: a.map(|a| EnuVector::new(a.0, a.1, a.2)),
            yaw_rad: yaw,
        };
        let origin = LocalOrigin { enu: EnuPoint::new(o.0, o.1, o.2) };
        if let Some(mavlink::dialects::common::MavMessage::SET_POSITION_TARGET_LOCAL_NED(m)) =
            setpoint_message(&sp, &origin, 0, (1, 1))
        {
            for f in [m.x, m.y, m.z, m.vx, m.vy, m.vz, m.afx, m.afy, m.afz, m.yaw] {
                prop_assert!(f.is_finite(), "{sp:?} from {origin:?} -> {m:?}");
            }
        }
    }

    #[test]
    fn mavlink_local_position(x in any::<f32>(), y in any::<f32>(), z in any::<f32>(),
                              vx in any::<f32>(), vy in any::<f32>(), vz in any::<f32>()) {
        let m = mavlink::dialects::common::LOCAL_POSITION_NED_DATA { time_boot_ms: 0, x, y, z, vx, vy, vz };
        let origin = LocalOrigin { enu: EnuPoint::new(1.0, 2.0, 0.0) };
        if let Some((p, v)) = local_position(&m, &origin) {
            prop_assert!(p.is_finite() && v.is_finite());
        }
    }
}
