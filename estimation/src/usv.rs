//! The USV's position, velocity, heading and yaw rate from GNSS and IMU.
//!
//! Position and velocity: [`CvFilter`] on the fixes in the local ENU frame.
//! Heading and yaw rate: the IMU's orientation and gyro (an AHRS already fuses
//! them on any marine IMU). Surge and sway are the velocity in the body axes.

use hal::{EnuPoint, GnssFix, GnssStatus, ImuSample, Timestamp};
use team_mpc::UsvState;

use crate::cv::{CvFilter, Update};
use crate::geodesy::LocalDatum;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UsvEstimatorConfig {
    /// Acceleration noise of the boat, m^2/s^3. *Assumed*: ~0.3 m/s^2 manoeuvres.
    pub accel_noise_m2_s3: f64,
    /// Horizontal std used when a fix carries no covariance, m.
    pub default_gnss_std_m: f64,
    /// A fix older than this makes the state stale, s.
    pub gnss_timeout_s: f64,
    /// An IMU sample older than this makes the state stale, s.
    pub imu_timeout_s: f64,
}

impl Default for UsvEstimatorConfig {
    fn default() -> Self {
        UsvEstimatorConfig {
            accel_noise_m2_s3: 0.1,
            default_gnss_std_m: 0.5,
            gnss_timeout_s: 1.0,
            imu_timeout_s: 0.2,
        }
    }
}

/// Why there is no state to control on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NotReady {
    #[error("no GNSS fix yet")]
    NoFix,
    #[error("no IMU sample yet")]
    NoImu,
    #[error("GNSS stale ({age_s:.2} s old)")]
    StaleGnss { age_s: f64 },
    #[error("IMU stale ({age_s:.2} s old)")]
    StaleImu { age_s: f64 },
}

#[derive(Debug, Clone)]
pub struct UsvEstimator {
    cfg: UsvEstimatorConfig,
    datum: Option<LocalDatum>,
    filter: CvFilter,
    yaw_rad: f64,
    yaw_rate_rad_s: f64,
    imu_stamp: Option<Timestamp>,
    /// Readings refused (not finite, no fix, outliers).
    pub refused: u64,
}

impl UsvEstimator {
    /// `datum`: the local frame's origin; `None` takes the first fix.
    pub fn new(cfg: UsvEstimatorConfig, datum: Option<LocalDatum>) -> Self {
        UsvEstimator {
            filter: CvFilter::new(cfg.accel_noise_m2_s3, 1.0),
            cfg,
            datum,
            yaw_rad: 0.0,
            yaw_rate_rad_s: 0.0,
            imu_stamp: None,
            refused: 0,
        }
    }

    pub fn datum(&self) -> Option<LocalDatum> {
        self.datum
    }

    /// Feeds a fix; returns its ENU position when it was used.
    pub fn gnss(&mut self, fix: &GnssFix) -> Option<EnuPoint> {
        if fix.status == GnssStatus::NoFix || !fix.position.is_valid() {
            self.refused += 1;
            return None;
        }
        let datum = *self.datum.get_or_insert_with(|| {
            tracing::info!(
                lat = fix.position.latitude_deg,
                lon = fix.position.longitude_deg,
                "local ENU datum taken from the first fix"
            );
            LocalDatum {
                origin: fix.position,
            }
        });
        let p = datum.to_enu(&fix.position)?;
        let c = &fix.covariance_enu_m2;
        let known = c[0] > 0.0 && c[4] > 0.0 && c.iter().all(|v| v.is_finite());
        let cov = if known {
            [c[0], c[1], c[3], c[4]]
        } else {
            let v = self.cfg.default_gnss_std_m.powi(2);
            [v, 0.0, 0.0, v]
        };
        match self.filter.update(fix.stamp, [p.x, p.y], cov) {
            Update::Accepted | Update::Reset => Some(p),
            Update::Rejected | Update::Invalid => {
                self.refused += 1;
                None
            }
        }
    }

    /// Feeds an IMU sample; `false` when it was refused.
    pub fn imu(&mut self, s: &ImuSample) -> bool {
        let yaw = s.orientation.yaw_rad();
        let r = s.angular_velocity_rad_s[2];
        let stale = self.imu_stamp.is_some_and(|t| s.stamp < t);
        if !s.orientation.is_finite() || !yaw.is_finite() || !r.is_finite() || stale {
            self.refused += 1;
            return false;
        }
        self.yaw_rad = yaw;
        self.yaw_rate_rad_s = r;
        self.imu_stamp = Some(s.stamp);
        true
    }

    /// The state predicted to `now`, or why there is none.
    pub fn state(&self, now: Timestamp) -> Result<UsvState, NotReady> {
        let imu_t = self.imu_stamp.ok_or(NotReady::NoImu)?;
        let gnss_t = self.filter.last_update().ok_or(NotReady::NoFix)?;
        let imu_age = now.saturating_since(imu_t).as_secs_f64();
        if imu_age > self.cfg.imu_timeout_s {
            return Err(NotReady::StaleImu { age_s: imu_age });
        }
        let gnss_age = now.saturating_since(gnss_t).as_secs_f64();
        if gnss_age > self.cfg.gnss_timeout_s {
            return Err(NotReady::StaleGnss { age_s: gnss_age });
        }
        let (p, v, _) = self.filter.at(now).ok_or(NotReady::NoFix)?;
        let (s, c) = self.yaw_rad.sin_cos();
        Ok(UsvState {
            position: EnuPoint::new(p[0], p[1], 0.0),
            yaw_rad: self.yaw_rad,
            surge_m_s: c * v[0] + s * v[1],
            sway_m_s: -s * v[0] + c * v[1],
            yaw_rate_rad_s: self.yaw_rate_rad_s,
        })
    }

    /// World-frame velocity at `now`, m/s (for odometry).
    pub fn velocity(&self, now: Timestamp) -> Option<[f64; 2]> {
        self.filter.at(now).map(|(_, v, _)| v)
    }

    /// Horizontal position variance (trace), m^2.
    pub fn position_variance(&self, now: Timestamp) -> Option<f64> {
        self.filter.at(now).map(|(_, _, var)| var)
    }
}
