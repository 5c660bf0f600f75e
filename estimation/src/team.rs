//! The team's state for the MPC from all three sensors: the USV from GNSS and
//! IMU, the object from the tracker. The UAV's part comes from its autopilot
//! (the loop asks the UAV), so it is left out here.
//!
//! While the tracker is silent the object's filter predicts, and the
//! prediction is kept within the USV tether's reach of the boat's attachment
//! point: a taut tether is a measurement of sorts, and it stops a constant
//! velocity guess from running off on a turn.

use hal::{GnssFix, ImuSample, ObjectFix, Timestamp};
use team_mpc::TeamState;

use crate::object::ObjectEstimator;
use crate::usv::{NotReady, UsvEstimator, UsvEstimatorConfig, UsvSource};
use crate::LocalDatum;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeamEstimatorConfig {
    pub usv: UsvEstimatorConfig,
    /// The object's acceleration noise, m^2/s^3.
    pub object_accel_noise_m2_s3: f64,
    /// Tracker std when a fix has no covariance, m.
    pub object_default_std_m: f64,
    /// Past this age of the last tracker fix the object is unknown, s.
    pub object_timeout_s: f64,
    /// USV tether length, m, and where it is made fast on the boat (body x, m).
    pub tether_length_m: f64,
    pub tether_attach_x_m: f64,
}

impl TeamEstimatorConfig {
    /// From the team's configuration, with the simulated/real tracker's std.
    pub fn from_config(cfg: &config::Config) -> Self {
        TeamEstimatorConfig {
            usv: UsvEstimatorConfig {
                default_gnss_std_m: cfg.sensors.gnss.horizontal_std_m.max(0.01),
                ..UsvEstimatorConfig::default()
            },
            // Measured on the paper's circle with Doppler velocity from the
            // tracker: 0.01 -> 0.56 m mean distance (the gate refuses the
            // object's real jerks), 0.1-1.0 -> 0.276-0.278 m.
            object_accel_noise_m2_s3: 0.3,
            object_default_std_m: cfg.sensors.tracker.position_std_m.max(0.01),
            object_timeout_s: 20.0,
            tether_length_m: cfg.tethers.usv.length_m,
            tether_attach_x_m: cfg.usv.tether_attach_x_m,
        }
    }
}

/// Why the team has no state, or what it runs on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TeamNotReady {
    #[error("USV: {0}")]
    Usv(#[from] NotReady),
    #[error("no object fix yet")]
    NoObject,
    #[error("object fix {age_s:.1} s old")]
    StaleObject { age_s: f64 },
}

/// What the estimate at a time is made of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Health {
    pub usv: UsvSource,
    /// Age of the last accepted tracker fix, s.
    pub object_age_s: f64,
    /// The object's prediction was pulled back within tether reach.
    pub object_constrained: bool,
}

#[derive(Debug, Clone)]
pub struct TeamEstimator {
    cfg: TeamEstimatorConfig,
    pub usv: UsvEstimator,
    pub object: ObjectEstimator,
}

impl TeamEstimator {
    pub fn new(cfg: TeamEstimatorConfig, datum: Option<LocalDatum>) -> Self {
        TeamEstimator {
            usv: UsvEstimator::new(cfg.usv, datum),
            object: ObjectEstimator::new(cfg.object_accel_noise_m2_s3, cfg.object_default_std_m),
            cfg,
        }
    }

    pub fn gnss(&mut self, f: &GnssFix) -> bool {
        self.usv.gnss(f).is_some()
    }
    pub fn imu(&mut self, s: &ImuSample) -> bool {
        self.usv.imu(s)
    }
    pub fn tracker(&mut self, f: &ObjectFix) -> bool {
        self.object.fix(f)
    }

    /// The state at `now` (the UAV part `None`), and what it rests on.
    pub fn state(&self, now: Timestamp) -> Result<(TeamState, Health), TeamNotReady> {
        let usv = self.usv.state(now)?;
        let source = self.usv.source(now)?;
        let (mut p, mut v, age) = self.object.at(now).ok_or(TeamNotReady::NoObject)?;
        if age > self.cfg.object_timeout_s {
            return Err(TeamNotReady::StaleObject { age_s: age });
        }
        let mut constrained = false;
        if age > 0.5 {
            let (s, c) = usv.yaw_rad.sin_cos();
            let ax = usv.position.x + c * self.cfg.tether_attach_x_m;
            let ay = usv.position.y + s * self.cfg.tether_attach_x_m;
            let (dx, dy) = (p.x - ax, p.y - ay);
            let d = dx.hypot(dy);
            let reach = self.cfg.tether_length_m;
            if d > reach && d.is_finite() {
                p.x = ax + dx * reach / d;
                p.y = ay + dy * reach / d;
                // Held at the tether's end, it moves as the boat does.
                let (bvx, bvy) = (
                    c * usv.surge_m_s - s * usv.sway_m_s,
                    s * usv.surge_m_s + c * usv.sway_m_s,
                );
                v.x = bvx;
                v.y = bvy;
                constrained = true;
            }
        }
        Ok((
            TeamState {
                object_position: p,
                object_velocity: v,
                usv,
                uav: None,
            },
            Health {
                usv: source,
                object_age_s: age,
                object_constrained: constrained,
            },
        ))
    }
}
