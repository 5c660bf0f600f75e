//! `usv_node`, the vessel: GNSS + IMU + the commander's plan in, thrust
//! commands and odometry out, with a watchdog.
//!
//! Timing: the control cycle runs on each IMU sample when the IMU streams at
//! 80 Hz or more (lowest latency from sensor to thrust), else on a 100 Hz
//! timer; with a streaming IMU the timer is only a 15 ms fallback.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use estimation::{LocalDatum, UsvEstimator, UsvEstimatorConfig};
use hal::{Clock, Gnss as _, Imu as _, UsvThrusters as _};
use mission::vessel::{TrackPose, Vessel, VesselSettings};

use super::convert::{self, Odom};
use super::inbox::Inbox;
use super::msgs::{nav_msgs, sensor_msgs, std_msgs, trajectory_msgs};
use super::node::{self, ros_err, NodeError, RosClock};
use super::thrusters::RosThrusters;

pub const GPS_TOPIC: &str = "wamv/sensors/gps/gps/fix";
pub const IMU_TOPIC: &str = "wamv/sensors/imu/imu/data";
pub const REFERENCE_TOPIC: &str = "tether_team/usv/reference";
/// The planner's thrust along the reference (optional; paired by stamp).
pub const THRUST_PLAN_TOPIC: &str = "tether_team/usv/thrust_plan";
pub const LEFT_TOPIC: &str = "wamv/thrusters/left_thrust_cmd";
pub const RIGHT_TOPIC: &str = "wamv/thrusters/right_thrust_cmd";
pub const ODOM_TOPIC: &str = "tether_team/usv/odom";

/// Counts refused messages and logs the 1st, 2nd, 4th, 8th... of each kind.
#[derive(Debug, Default)]
pub struct Rejects(AtomicU64);

impl Rejects {
    pub fn note(&self, topic: &str, why: &dyn std::fmt::Display) {
        let n = self.0.fetch_add(1, Ordering::Relaxed) + 1;
        if n.is_power_of_two() {
            tracing::warn!(topic, refused = n, "message refused: {why}");
        }
    }
    pub fn count(&self) -> u64 {
        self.0.load(Ordering::Relaxed)
    }
}

type Shared<T> = Arc<Mutex<T>>;

pub fn main() -> Result<(), NodeError> {
    node::run_node("usv_node", run)
}

fn run() -> Result<(), NodeError> {
    let cfg = node::load_config()?;
    let world_frame = node::param_string("~world_frame", "map")?;
    let body_frame = node::param_string("~body_frame", "wamv/base_link")?;
    let settings = VesselSettings {
        plan_timeout_s: node::param_f64("~reference_timeout", 0.5, 0.05, 10.0)?,
        surge_integral: node::param_f64(
            "~surge_integral",
            VesselSettings::default().surge_integral,
            0.0,
            20.0,
        )?,
        tow_observer_s: node::param_f64(
            "~tow_observer_s",
            VesselSettings::default().tow_observer_s,
            0.0,
            30.0,
        )?,
        ..VesselSettings::default()
    };
    let est_cfg = UsvEstimatorConfig {
        gnss_timeout_s: node::param_f64("~gnss_timeout", 1.0, 0.1, 10.0)?,
        dead_reckoning_s: node::param_f64("~dead_reckoning", 10.0, 0.0, 60.0)?,
        imu_accel_noise_m2_s3: node::param_f64(
            "~imu_accel_noise",
            UsvEstimatorConfig::default().imu_accel_noise_m2_s3,
            0.0,
            10.0,
        )?,
        // Bounded to [0, 10000] and rounded: the conversion is exact.
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        imu_frozen_after: node::param_f64("~imu_frozen_after", 20.0, 0.0, 10_000.0)?.round() as u32,
        imu_timeout_s: node::param_f64("~imu_timeout", 0.2, 0.02, 10.0)?,
        default_gnss_std_m: cfg.sensors.gnss.horizontal_std_m,
        ..UsvEstimatorConfig::default()
    };
    let rate_hz = node::param_f64("~rate", 100.0, 10.0, 1000.0)?;
    let datum = node::datum()?.and_then(LocalDatum::new);
    if let Some(d) = &datum {
        node::publish_shared_datum(&d.origin);
    }

    let inbox = Inbox::default();
    let rejects = Arc::new(Rejects::default());
    let track: Shared<Option<(Vec<TrackPose>, hal::Timestamp, hal::Timestamp)>> = Arc::default();
    let thrust_plan: Shared<Option<(hal::Timestamp, Vec<hal::ThrustCommand>)>> = Arc::default();
    let clock = RosClock;

    let _gps_sub =
        {
            let (inbox, rejects) = (inbox.clone(), rejects.clone());
            rosrust::subscribe(GPS_TOPIC, 10, move |m: sensor_msgs::NavSatFix| {
                match convert::gnss_fix(&m, RosClock.now()) {
                    Ok(f) => inbox.push_gnss(f),
                    Err(e) => rejects.note(GPS_TOPIC, &e),
                }
            })
            .map_err(ros_err)?
        };
    let _imu_sub = {
        let (inbox, rejects) = (inbox.clone(), rejects.clone());
        rosrust::subscribe(
            IMU_TOPIC,
            10,
            move |m: sensor_msgs::Imu| match convert::imu_sample(&m, RosClock.now()) {
                Ok(s) => inbox.push_imu(s),
                Err(e) => rejects.note(IMU_TOPIC, &e),
            },
        )
        .map_err(ros_err)?
    };
    let _ref_sub = {
        let (inbox, rejects, track, wf) = (
            inbox.clone(),
            rejects.clone(),
            track.clone(),
            world_frame.clone(),
        );
        rosrust::subscribe(
            REFERENCE_TOPIC,
            2,
            move |m: nav_msgs::Path| match convert::track(&m, &wf) {
                Ok(points) => {
                    let poses = points
                        .iter()
                        .map(|p| TrackPose {
                            stamp: p.stamp,
                            x_m: p.x_m,
                            y_m: p.y_m,
                            yaw_rad: p.yaw_rad,
                        })
                        .collect();
                    *node::lock(&track) =
                        Some((poses, convert::stamp(m.header.stamp), RosClock.now()));
                    inbox.wake();
                }
                Err(e) => rejects.note(REFERENCE_TOPIC, &e),
            },
        )
        .map_err(ros_err)?
    };
    let _thrust_sub = {
        let (rejects, thrust_plan) = (rejects.clone(), thrust_plan.clone());
        rosrust::subscribe(
            THRUST_PLAN_TOPIC,
            2,
            move |m: trajectory_msgs::JointTrajectory| match convert::thrust_plan(&m) {
                Ok(p) => *node::lock(&thrust_plan) = Some(p),
                Err(e) => rejects.note(THRUST_PLAN_TOPIC, &e),
            },
        )
        .map_err(ros_err)?
    };
    let left = rosrust::publish::<std_msgs::Float32>(LEFT_TOPIC, 10).map_err(ros_err)?;
    let right = rosrust::publish::<std_msgs::Float32>(RIGHT_TOPIC, 10).map_err(ros_err)?;
    let odom_pub = rosrust::publish::<nav_msgs::Odometry>(ODOM_TOPIC, 10).map_err(ros_err)?;
    let mut thrusters = RosThrusters::new(left, right, cfg.usv.thrust_curve);

    let mut estimator = UsvEstimator::new(est_cfg, datum);
    let mut vessel = Vessel::new(&cfg, settings, thrusters.limits());
    let mut gnss = inbox.gnss();
    let mut imu = inbox.imu();
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let fallback = period.mul_f64(1.5);
    let min_spacing = period.mul_f64(0.5);
    let mut last_cycle = Instant::now();
    let mut deadline = last_cycle + period;
    let mut imu_interval_s = f64::INFINITY;
    let mut last_imu: Option<hal::Timestamp> = None;
    let mut datum_shared = datum.is_some();
    tracing::info!(rate_hz, %world_frame, "usv_node running; thrust 0 until a reference arrives");

    while rosrust::is_ok() {
        let woken = inbox.wait_until(deadline);
        let now_i = Instant::now();
        let streaming = imu_interval_s <= 1.0 / 80.0;
        if woken
            && !(streaming && now_i.duration_since(last_cycle) >= min_spacing)
            && now_i < deadline
        {
            continue;
        }
        let now = clock.now();
        while let Ok(Some(f)) = gnss.poll_fix() {
            estimator.gnss(&f);
        }
        while let Ok(Some(s)) = imu.poll_sample() {
            if let Some(prev) = last_imu {
                let dt = s.stamp.saturating_since(prev).as_secs_f64();
                if dt > 0.0 {
                    imu_interval_s = if imu_interval_s.is_finite() {
                        0.8 * imu_interval_s + 0.2 * dt
                    } else {
                        dt
                    };
                }
            }
            last_imu = Some(s.stamp);
            if estimator.imu(&s) {
                if let Ok(st) = estimator.state(s.stamp) {
                    vessel.measure_surge_accel(
                        s.stamp,
                        s.linear_acceleration_m_s2[0],
                        st.surge_m_s,
                    );
                }
            }
        }
        if !datum_shared {
            if let Some(d) = estimator.datum() {
                node::publish_shared_datum(&d.origin);
                datum_shared = true;
            }
        }
        if let Some((poses, stamp, received)) = node::lock(&track).take() {
            let th = node::lock(&thrust_plan);
            let ff = th
                .as_ref()
                .filter(|(t, _)| *t == stamp)
                .map(|(_, v)| v.as_slice());
            vessel.set_track(received, &poses, ff);
        }
        if let Some((t, th)) = node::lock(&thrust_plan).as_ref() {
            vessel.attach_thrust(*t, th);
        }
        let state = estimator.state(now);
        let step = vessel.step(now, state.clone().map_err(|e| e.to_string()));
        if step.changed {
            match &step.stopped {
                Some(r) => tracing::warn!(reason = %r, "thrusters stopped"),
                None => tracing::info!("reference fresh and state good: thrusters running"),
            }
        }
        if let Err(e) = thrusters.set_thrust(step.thrust) {
            tracing::error!(error = %e, "thrust command not sent");
        }
        if let Ok(s) = state {
            let v = estimator.position_variance(now).unwrap_or(0.0);
            let o = Odom {
                stamp: now,
                position: s.position,
                yaw_rad: s.yaw_rad,
                surge_m_s: s.surge_m_s,
                sway_m_s: s.sway_m_s,
                yaw_rate_rad_s: s.yaw_rate_rad_s,
                position_variance_m2: v,
            };
            if let Err(e) = odom_pub.send(convert::odometry_msg(&o, &world_frame, &body_frame)) {
                tracing::warn!(error = %e, "odometry not sent");
            }
        }
        last_cycle = now_i;
        deadline = if imu_interval_s <= 1.0 / 80.0 {
            now_i + fallback
        } else if deadline + period > now_i {
            deadline + period
        } else {
            // Fell behind by more than a period: resynchronise, don't burst.
            now_i + period
        };
    }
    tracing::info!(
        refused = rejects.count(),
        dropped = inbox.dropped(),
        estimator_refused = estimator.refused,
        "usv_node shutting down"
    );
    // Leave the engines stopped.
    let _ = thrusters.set_thrust(hal::ThrustCommand::ZERO);
    Ok(())
}
