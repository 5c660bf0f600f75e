//! `sim_node` (`rosrun tether_team sim_node`): the simulated world on VRX's topics, in real time, so the
//! whole ROS system runs closed loop on one machine without Gazebo.
//!
//! Out: GNSS (NavSatFix), IMU, the object's tracker fix (PointStamped in ENU
//! and NavSatFix) and velocity (TwistStamped), ground truth under `tether_team/sim/truth/`. In: VRX thrust
//! commands. The world's clock is the wall clock (no /clock): stamps are
//! ROS time at start plus simulated time.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use estimation::LocalDatum;
use hal::{Clock as _, Gnss as _, Imu as _, ObjectTracker as _, Timestamp};
use mission::{Mission, Mode};

use drivers::ros::commander_node::{
    OBJECT_FIX_TOPIC, OBJECT_POSITION_TOPIC, OBJECT_VELOCITY_TOPIC,
};
use drivers::ros::convert::{self, Odom};
use drivers::ros::msgs::{geometry_msgs, nav_msgs, sensor_msgs, std_msgs};
use drivers::ros::node::{self, ros_err, NodeError, RosClock};
use drivers::ros::usv_node::{Rejects, GPS_TOPIC, IMU_TOPIC, LEFT_TOPIC, RIGHT_TOPIC};

pub const TRUTH_OBJECT_TOPIC: &str = "tether_team/sim/truth/object";
pub const TRUTH_USV_TOPIC: &str = "tether_team/sim/truth/usv";

fn node_main() -> Result<(), NodeError> {
    node::run_node("sim_node", run)
}

fn run() -> Result<(), NodeError> {
    let cfg = node::load_config()?;
    let p = node::param_string("~mission", "")?;
    let mission = if p.is_empty() {
        Mission::paper_circle()
    } else {
        Mission::load(std::path::Path::new(&p))?
    };
    let mode = match node::param_string("~mode", "usv-only")?.as_str() {
        "usv-only" => Mode::UsvOnly,
        other => {
            return Err(NodeError::Param {
                name: "~mode".into(),
                why: format!(
                "'{other}': only usv-only is simulated over ROS (the UAV needs the MAVLink driver)"
            ),
            })
        }
    };
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let seed = node::param_f64("~seed", 1.0, 0.0, 1e9)? as u64;
    let world_frame = node::param_string("~world_frame", "map")?;
    let (cfg, _reference, sim) = runner::build_sim(&cfg, &mission, mode, seed, true)
        .map_err(|e| NodeError::Other(e.to_string()))?;
    let d = &cfg.sensors.gnss.datum;
    let datum = LocalDatum::new(hal::GeodeticPosition {
        latitude_deg: d.latitude_deg,
        longitude_deg: d.longitude_deg,
        altitude_m: d.altitude_m,
    })
    .ok_or_else(|| NodeError::Other("config datum is not a valid position".into()))?;
    // Everyone else agrees on the simulated world's datum.
    node::publish_shared_datum(&datum.origin);

    let commands: Arc<Mutex<(Option<f64>, Option<f64>)>> = Arc::default();
    let rejects = Arc::new(Rejects::default());
    let _left =
        {
            let (c, r) = (commands.clone(), rejects.clone());
            rosrust::subscribe(LEFT_TOPIC, 10, move |m: std_msgs::Float32| {
                match convert::thrust_value(&m) {
                    Ok(v) => node::lock(&c).0 = Some(v),
                    Err(e) => r.note(LEFT_TOPIC, &e),
                }
            })
            .map_err(ros_err)?
        };
    let _right =
        {
            let (c, r) = (commands.clone(), rejects.clone());
            rosrust::subscribe(RIGHT_TOPIC, 10, move |m: std_msgs::Float32| {
                match convert::thrust_value(&m) {
                    Ok(v) => node::lock(&c).1 = Some(v),
                    Err(e) => r.note(RIGHT_TOPIC, &e),
                }
            })
            .map_err(ros_err)?
        };
    let gps_pub = rosrust::publish::<sensor_msgs::NavSatFix>(GPS_TOPIC, 10).map_err(ros_err)?;
    let imu_pub = rosrust::publish::<sensor_msgs::Imu>(IMU_TOPIC, 10).map_err(ros_err)?;
    let obj_pub = rosrust::publish::<geometry_msgs::PointStamped>(OBJECT_POSITION_TOPIC, 10)
        .map_err(ros_err)?;
    let obj_fix_pub =
        rosrust::publish::<sensor_msgs::NavSatFix>(OBJECT_FIX_TOPIC, 10).map_err(ros_err)?;
    let obj_vel_pub = rosrust::publish::<geometry_msgs::TwistStamped>(OBJECT_VELOCITY_TOPIC, 10)
        .map_err(ros_err)?;
    let truth_obj =
        rosrust::publish::<geometry_msgs::PointStamped>(TRUTH_OBJECT_TOPIC, 10).map_err(ros_err)?;
    let truth_usv = rosrust::publish::<nav_msgs::Odometry>(TRUTH_USV_TOPIC, 10).map_err(ros_err)?;

    let (mut gnss, mut imu, mut tracker) = (sim.gnss(), sim.imu(), sim.tracker());
    let sim_clock = sim.clock();
    let t0_ros = RosClock.now();
    let t0 = Instant::now();
    let at = |t: Timestamp| t0_ros.saturating_add(Duration::from_nanos(t.as_nanos()));
    let step = Duration::from_millis(5);
    let mut next = t0 + step;
    let mut last_truth = Timestamp::ZERO;
    tracing::info!(mission = %mission.name, seed, "sim_node running in real time");

    while rosrust::is_ok() {
        let (l, r) = std::mem::take(&mut *node::lock(&commands));
        if l.is_some() || r.is_some() {
            let mut w = sim.world();
            let (pl, pr) = w.thruster_commands();
            w.set_thruster_commands(l.unwrap_or(pl), r.unwrap_or(pr));
        }
        let elapsed = Instant::now().saturating_duration_since(t0);
        sim.world().advance_to(Timestamp::from_nanos(
            u64::try_from(elapsed.as_nanos()).unwrap_or(u64::MAX),
        ));
        let now = sim_clock.now();
        while let Ok(Some(mut f)) = gnss.poll_fix() {
            f.stamp = at(f.stamp);
            let _ = gps_pub.send(convert::navsatfix(&f, "wamv/gps_wamv_link"));
        }
        while let Ok(Some(mut s)) = imu.poll_sample() {
            s.stamp = at(s.stamp);
            let _ = imu_pub.send(convert::imu_msg(&s, "wamv/imu_wamv_link"));
        }
        while let Ok(Some(f)) = tracker.poll_fix() {
            let stamp = at(f.stamp);
            // The velocity first: the commander pairs it with the next fix.
            if let Some(v) = f.velocity {
                let _ = obj_vel_pub.send(convert::twist_stamped(stamp, v, &world_frame));
            }
            let _ = obj_pub.send(convert::point_stamped(stamp, f.position, &world_frame));
            let g = hal::GnssFix {
                stamp,
                position: datum.to_geodetic(f.position),
                covariance_enu_m2: f.covariance_m2,
                status: hal::GnssStatus::Fix,
            };
            let _ = obj_fix_pub.send(convert::navsatfix(&g, "object_gps_link"));
        }
        if now.saturating_since(last_truth) >= Duration::from_millis(50) {
            last_truth = now;
            let w = sim.world();
            let stamp = at(now);
            let _ = truth_obj.send(convert::point_stamped(
                stamp,
                w.object_position(),
                &world_frame,
            ));
            let p = w.usv_pose();
            let o = Odom {
                stamp,
                position: hal::EnuPoint::new(p.x_m, p.y_m, 0.0),
                yaw_rad: p.yaw_rad,
                surge_m_s: p.u_m_s,
                sway_m_s: p.v_m_s,
                yaw_rate_rad_s: p.r_rad_s,
                position_variance_m2: 0.0,
            };
            let _ = truth_usv.send(convert::odometry_msg(&o, &world_frame, "wamv/base_link"));
        }
        let now_i = Instant::now();
        if next > now_i {
            std::thread::sleep(next - now_i);
            next += step;
        } else {
            next = now_i + step;
        }
    }
    tracing::info!(refused = rejects.count(), "sim_node shutting down");
    Ok(())
}

fn main() -> std::process::ExitCode {
    node::exit_code("sim_node", node_main())
}
