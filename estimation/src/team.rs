//! The team's state for the MPC from all three sensors: the USV from GNSS and
//! IMU, the object from the tracker. The UAV's part comes from its autopilot
//! (the loop asks the UAV), so it is left out here.
//!
//! While the tracker is silent the object's filter predicts, and the
//! prediction is kept within the USV tether's reach of the boat's attachment
//! point: a taut tether is a measurement of sorts, and it stops a constant
//! velocity guess from running off on a turn.

use hal::TeamState;
use hal::{GnssFix, ImuSample, ObjectFix, Timestamp};

use crate::object::{ObjectEstimator, ObjectEstimatorConfig};
use crate::usv::{NotReady, UsvEstimator, UsvEstimatorConfig, UsvSource};
use geodesy::LocalDatum;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeamEstimatorConfig {
    pub usv: UsvEstimatorConfig,
    pub object: ObjectEstimatorConfig,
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
                antenna_m: cfg.sensors.gnss.antenna_m,
                gnss_latency_s: cfg.estimation.gnss_latency_s,
                ..UsvEstimatorConfig::default()
            },
            object: ObjectEstimatorConfig {
                default_std_m: cfg.sensors.tracker.position_std_m.max(0.01),
                latency_s: cfg.estimation.tracker_latency_s,
                ..ObjectEstimatorConfig::default()
            },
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
            object: ObjectEstimator::from_config(&cfg.object),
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
                uav_line_m: None,
            },
            Health {
                usv: source,
                object_age_s: age,
                object_constrained: constrained,
            },
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hal::{EnuPoint, EnuVector, GeodeticPosition, GnssStatus, Quaternion};

    fn ts(s: f64) -> Timestamp {
        Timestamp::from_secs_f64(s)
    }

    fn setup() -> (TeamEstimator, LocalDatum) {
        let datum = LocalDatum {
            origin: GeodeticPosition {
                latitude_deg: 45.0,
                longitude_deg: 7.0,
                altitude_m: 0.0,
            },
        };
        let cfg = TeamEstimatorConfig::from_config(&config::Config::default());
        (TeamEstimator::new(cfg, Some(datum)), datum)
    }

    #[test]
    fn a_silent_tracker_leaves_the_object_within_the_tethers_reach() {
        let (mut e, datum) = setup();
        let reach = e.cfg.tether_length_m;
        // Boat and object both at 1 m/s east, the object a tether behind.
        for k in 0..=300 {
            let t = f64::from(k) * 0.01;
            if k % 10 == 0 {
                let p = datum.to_geodetic(EnuPoint::new(t, 0.0, 0.0));
                e.gnss(&GnssFix {
                    stamp: ts(t),
                    position: p,
                    covariance_enu_m2: [0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.01],
                    status: GnssStatus::Fix,
                });
                // The object drifts north across the tow (a current).
                let v = 0.5;
                e.tracker(&ObjectFix {
                    stamp: ts(t),
                    position: EnuPoint::new(t - 0.9 * reach, v * t, 0.0),
                    covariance_m2: [0.0025, 0.0, 0.0, 0.0, 0.0025, 0.0, 0.0, 0.0, 0.0025],
                    velocity: Some(EnuVector::new(1.0, v, 0.0)),
                    velocity_variance_m2_s2: 0.0025,
                });
            }
            e.imu(&ImuSample {
                stamp: ts(t),
                orientation: Quaternion::from_euler(0.0, 0.0, 1e-6 * f64::from(k % 5)),
                orientation_covariance: [0.0; 9],
                angular_velocity_rad_s: [0.0, 0.0, 1e-6 * f64::from(k % 3)],
                angular_velocity_covariance: [0.0; 9],
                linear_acceleration_m_s2: [0.0, 0.0, 9.81],
                linear_acceleration_covariance: [0.0; 9],
            });
        }
        // Fresh: the fixes are believed.
        let (_, h) = e.state(ts(3.0)).expect("state");
        assert!(!h.object_constrained);
        // Silent for 5 s more (the IMU goes on): a constant-velocity guess
        // drifts on north; the tether keeps it within reach of the boat.
        for k in 301..=800 {
            let t = f64::from(k) * 0.01;
            e.imu(&ImuSample {
                stamp: ts(t),
                orientation: Quaternion::from_euler(0.0, 0.0, 1e-6 * f64::from(k % 5)),
                orientation_covariance: [0.0; 9],
                angular_velocity_rad_s: [0.0, 0.0, 0.0],
                angular_velocity_covariance: [0.0; 9],
                linear_acceleration_m_s2: [0.0, 0.0, 9.81],
                linear_acceleration_covariance: [0.0; 9],
            });
        }
        let (s, h) = e.state(ts(8.0)).expect("dead reckoning, object predicted");
        assert!(h.object_constrained && h.object_age_s > 4.9, "{h:?}");
        let attach = s.usv.position.x + e.cfg.tether_attach_x_m;
        let d = (s.object_position.x - attach).hypot(s.object_position.y - s.usv.position.y);
        assert!(d <= reach + 1e-9, "{d} m from the boat, reach {reach} m");
    }
}
