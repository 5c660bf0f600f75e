//! The vessel without its transport: the messages it acted on in, the
//! thrust commands and odometry out. `usv_node` runs it on what its
//! subscribers hear; `tether-team replay` runs it on what `usv_node`
//! recorded, so a replay is this same code on the same inputs.

use std::collections::BTreeMap;

use config::Config;
use estimation::{UsvEstimator, UsvEstimatorConfig};
use geodesy::LocalDatum;
use hal::{GeodeticPosition, Timestamp};
use mission::vessel::{TrackPose, Vessel, VesselSettings};
use serde::{Deserialize, Serialize};

use super::Rejects;
use crate::ros::convert::{self, Odom};
use crate::ros::msgs::{nav_msgs, sensor_msgs, std_msgs, trajectory_msgs};
use crate::ros::node::{self, NodeError};
use crate::ros::thrusters::{self, ThrusterError};
use crate::ros::topics;

/// The node's parameters as it resolved them: read from the parameter
/// server by `usv_node`, from the record by `replay`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VesselParams {
    pub reference_timeout: f64,
    pub surge_integral: f64,
    pub tow_observer_s: f64,
    pub imu_frozen_after: f64,
    pub gnss_timeout: f64,
    pub dead_reckoning: f64,
    pub imu_accel_noise: f64,
    pub imu_timeout: f64,
    pub world_frame: String,
    pub body_frame: String,
    pub rate: f64,
}

/// The libraries' own defaults.
impl Default for VesselParams {
    fn default() -> Self {
        let v = VesselSettings::default();
        let e = UsvEstimatorConfig::default();
        VesselParams {
            reference_timeout: v.plan_timeout_s,
            surge_integral: v.surge_integral,
            tow_observer_s: v.tow_observer_s,
            imu_frozen_after: f64::from(e.imu_frozen_after),
            gnss_timeout: e.gnss_timeout_s,
            dead_reckoning: e.dead_reckoning_s,
            imu_accel_noise: e.imu_accel_noise_m2_s3,
            imu_timeout: e.imu_timeout_s,
            world_frame: "map".into(),
            body_frame: "wamv/base_link".into(),
            rate: 100.0,
        }
    }
}

impl VesselParams {
    /// From the parameter server, each within its range.
    pub fn load() -> Result<VesselParams, NodeError> {
        let d = VesselParams::default();
        let f = node::param_f64;
        Ok(VesselParams {
            reference_timeout: f("~reference_timeout", d.reference_timeout, 0.05, 10.0)?,
            surge_integral: f("~surge_integral", d.surge_integral, 0.0, 20.0)?,
            tow_observer_s: f("~tow_observer_s", d.tow_observer_s, 0.0, 30.0)?,
            imu_frozen_after: f("~imu_frozen_after", d.imu_frozen_after, 0.0, 1e4)?,
            gnss_timeout: f("~gnss_timeout", d.gnss_timeout, 0.1, 10.0)?,
            dead_reckoning: f("~dead_reckoning", d.dead_reckoning, 0.0, 60.0)?,
            imu_accel_noise: f("~imu_accel_noise", d.imu_accel_noise, 0.0, 10.0)?,
            imu_timeout: f("~imu_timeout", d.imu_timeout, 0.02, 10.0)?,
            world_frame: node::param_string("~world_frame", &d.world_frame)?,
            body_frame: node::param_string("~body_frame", &d.body_frame)?,
            rate: f("~rate", d.rate, 10.0, 1000.0)?,
        })
    }
}

/// Everything the vessel runs with.
#[derive(Debug, Clone)]
pub struct Settings {
    pub cfg: Config,
    pub params: VesselParams,
    pub vessel: VesselSettings,
    pub estimator: UsvEstimatorConfig,
}

impl Settings {
    pub fn new(cfg: Config, params: VesselParams) -> Settings {
        let v = VesselSettings::default();
        let e = UsvEstimatorConfig::default();
        let p = &params;
        let vessel = VesselSettings {
            plan_timeout_s: p.reference_timeout,
            surge_integral: p.surge_integral,
            tow_observer_s: p.tow_observer_s,
            ..v
        };
        let estimator = UsvEstimatorConfig {
            gnss_timeout_s: p.gnss_timeout,
            dead_reckoning_s: p.dead_reckoning,
            imu_accel_noise_m2_s3: p.imu_accel_noise,
            // Bounded to [0, 10000] when read and rounded: exact.
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            imu_frozen_after: p.imu_frozen_after.clamp(0.0, 1e4).round() as u32,
            imu_timeout_s: p.imu_timeout,
            default_gnss_std_m: cfg.sensors.gnss.horizontal_std_m,
            antenna_m: cfg.sensors.gnss.antenna_m,
            gnss_latency_s: cfg.estimation.gnss_latency_s,
            ..e
        };
        Settings {
            cfg,
            params,
            vessel,
            estimator,
        }
    }

    /// The record's metadata: what a replay needs to run as the node did.
    pub fn metadata(&self) -> BTreeMap<String, String> {
        let params = serde_json::to_string(&self.params).unwrap_or_default();
        BTreeMap::from([
            ("config".to_owned(), self.cfg.to_toml()),
            ("params".to_owned(), params),
        ])
    }
}

/// One input the vessel acts on, as it came.
#[derive(Debug, Clone)]
pub enum VesselInput {
    Gnss(sensor_msgs::NavSatFix),
    Imu(sensor_msgs::Imu),
    Track(nav_msgs::Path),
    ThrustPlan(trajectory_msgs::JointTrajectory),
    /// The local datum (the node's `~datum`, or the shared one read when
    /// the first fix came), as a fix's position.
    Datum(sensor_msgs::NavSatFix),
}

/// An input with when the node received it.
#[derive(Debug, Clone)]
pub struct Received {
    pub at: Timestamp,
    pub input: VesselInput,
}

/// What one cycle sends.
#[derive(Debug)]
pub struct CycleOutput {
    /// Port (VRX's left) and starboard commands, or why none was sent.
    pub thrust: Result<(std_msgs::Float32, std_msgs::Float32), ThrusterError>,
    pub odom: Option<nav_msgs::Odometry>,
    /// The stop state changed: `Some(reason)` stopped, `None` running.
    pub changed: Option<Option<String>>,
}

type Track = (Vec<TrackPose>, Timestamp, Timestamp);

/// The vessel's state between cycles.
pub struct VesselCore {
    s: Settings,
    estimator: UsvEstimator,
    vessel: Vessel,
    track: Option<Track>,
    thrust_plan: Option<(Timestamp, Vec<hal::ThrustCommand>)>,
    pub rejects: Rejects,
    /// The last IMU sample's stamp (the node's cadence follows it).
    pub last_imu: Option<Timestamp>,
}

impl std::fmt::Debug for VesselCore {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VesselCore").finish_non_exhaustive()
    }
}

impl VesselCore {
    pub fn new(s: Settings) -> VesselCore {
        let limits = thrusters::limits(&s.cfg.usv.thrust_curve);
        VesselCore {
            estimator: UsvEstimator::new(s.estimator, None),
            vessel: Vessel::new(&s.cfg, s.vessel, limits),
            track: None,
            thrust_plan: None,
            rejects: Rejects::default(),
            last_imu: None,
            s,
        }
    }

    pub fn settings(&self) -> &Settings {
        &self.s
    }

    pub fn datum(&self) -> Option<LocalDatum> {
        self.estimator.datum()
    }

    pub fn estimator_refused(&self) -> u64 {
        self.estimator.refused
    }

    /// Folds one input in; a bad message is counted and logged.
    pub fn apply(&mut self, r: &Received) {
        match &r.input {
            VesselInput::Gnss(m) => match convert::gnss_fix(m, r.at) {
                Ok(f) => {
                    self.estimator.gnss(&f);
                }
                Err(e) => self.rejects.note(topics::GPS.name, &e),
            },
            VesselInput::Imu(m) => match convert::imu_sample(m, r.at) {
                Ok(s) => self.imu(&s),
                Err(e) => self.rejects.note(topics::IMU.name, &e),
            },
            VesselInput::Track(m) => match convert::track(m, &self.s.params.world_frame) {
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
                    self.track = Some((poses, convert::stamp(m.header.stamp), r.at));
                }
                Err(e) => self.rejects.note(topics::USV_REFERENCE.name, &e),
            },
            VesselInput::ThrustPlan(m) => match convert::thrust_plan(m) {
                Ok(p) => self.thrust_plan = Some(p),
                Err(e) => self.rejects.note(topics::USV_THRUST_PLAN.name, &e),
            },
            VesselInput::Datum(m) => self.adopt_datum(m),
        }
    }

    fn imu(&mut self, s: &hal::ImuSample) {
        self.last_imu = Some(s.stamp);
        if self.estimator.imu(s) {
            if let Ok(st) = self.estimator.state(s.stamp) {
                let ax = s.linear_acceleration_m_s2[0];
                self.vessel.measure_surge_accel(s.stamp, ax, st.surge_m_s);
            }
        }
    }

    fn adopt_datum(&mut self, m: &sensor_msgs::NavSatFix) {
        let p = GeodeticPosition::from_slice(&[m.latitude, m.longitude, m.altitude]);
        match p.and_then(LocalDatum::new) {
            Some(d) => {
                if self.estimator.adopt_datum(d) {
                    tracing::info!(
                        latitude = m.latitude,
                        longitude = m.longitude,
                        "local ENU datum"
                    );
                }
            }
            None => tracing::warn!(
                latitude = m.latitude,
                longitude = m.longitude,
                "datum refused"
            ),
        }
    }

    /// The latest plan (older ones that came between two cycles are
    /// superseded), with the planner's thrust when it is this plan's.
    fn take_plan(&mut self) {
        if let Some((poses, stamp, received)) = self.track.take() {
            let ff = self
                .thrust_plan
                .as_ref()
                .filter(|(t, _)| *t == stamp)
                .map(|(_, v)| v.as_slice());
            self.vessel.set_track(received, &poses, ff);
        }
        if let Some((t, th)) = self.thrust_plan.as_ref() {
            self.vessel.attach_thrust(*t, th);
        }
    }

    /// One control cycle at `now`.
    pub fn cycle(&mut self, now: Timestamp) -> CycleOutput {
        self.take_plan();
        let state = self.estimator.state(now);
        let step = self
            .vessel
            .step(now, state.clone().map_err(|e| e.to_string()));
        let changed = step
            .changed
            .then(|| step.stopped.as_ref().map(ToString::to_string));
        let thrust = thrusters::commands(&self.s.cfg.usv.thrust_curve, step.thrust);
        let odom = state.ok().map(|usv| {
            let o = Odom {
                stamp: now,
                usv,
                position_variance_m2: self.estimator.position_variance(now).unwrap_or(0.0),
            };
            let p = &self.s.params;
            convert::odometry_msg(&o, &p.world_frame, &p.body_frame)
        });
        CycleOutput {
            thrust,
            odom,
            changed,
        }
    }
}

/// The datum as the record and the core carry it.
pub fn datum_msg(p: &GeodeticPosition) -> sensor_msgs::NavSatFix {
    sensor_msgs::NavSatFix {
        latitude: p.latitude_deg,
        longitude: p.longitude_deg,
        altitude: p.altitude_m,
        ..Default::default()
    }
}
