//! The towed object's position and velocity from tracker fixes.

use hal::{EnuPoint, EnuVector, ObjectFix, Timestamp};

use crate::cv::{CvFilter, Update};

/// How the object's filter weighs its fixes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectEstimatorConfig {
    /// Acceleration noise with position-only fixes, m^2/s^3: low, the
    /// object is heavy and towed smoothly (docs/tuning.md).
    pub accel_noise_position_only_m2_s3: f64,
    /// With a measured velocity: higher, so that the gate passes the
    /// object's real jerks (docs/tuning.md).
    pub accel_noise_with_velocity_m2_s3: f64,
    /// The fix std when a fix carries no covariance, m.
    pub default_std_m: f64,
    /// How old a fix is at its stamp, s (as `UsvEstimatorConfig::gnss_latency_s`).
    pub latency_s: f64,
}

impl Default for ObjectEstimatorConfig {
    fn default() -> Self {
        ObjectEstimatorConfig {
            accel_noise_position_only_m2_s3: 0.01,
            accel_noise_with_velocity_m2_s3: 0.3,
            default_std_m: 0.05,
            latency_s: 0.0,
        }
    }
}

#[derive(Debug, Clone)]
pub struct ObjectEstimator {
    filter: CvFilter,
    /// Acceleration noise with position-only fixes, and with velocity too.
    q_position_only: f64,
    q_with_velocity: f64,
    z_m: f64,
    default_std_m: f64,
    latency: std::time::Duration,
    pub refused: u64,
}

impl ObjectEstimator {
    pub fn from_config(c: &ObjectEstimatorConfig) -> Self {
        ObjectEstimator::new(c.accel_noise_position_only_m2_s3, c.default_std_m)
            .with_velocity_accel_noise(c.accel_noise_with_velocity_m2_s3)
            .with_latency(c.latency_s)
    }

    /// Fixes taken as measured `latency_s` before their stamps (a tracker
    /// stamping on arrival); invalid values leave it at 0.
    pub fn with_latency(mut self, latency_s: f64) -> Self {
        self.latency = std::time::Duration::try_from_secs_f64(latency_s).unwrap_or_default();
        self
    }

    /// `default_std_m`: the fix std when a fix carries no covariance.
    pub fn new(accel_noise_m2_s3: f64, default_std_m: f64) -> Self {
        ObjectEstimator {
            filter: CvFilter::new(accel_noise_m2_s3, 1.0),
            q_position_only: accel_noise_m2_s3,
            q_with_velocity: accel_noise_m2_s3,
            z_m: 0.0,
            default_std_m,
            latency: std::time::Duration::ZERO,
            refused: 0,
        }
    }

    /// A different acceleration noise for fixes that carry velocity: a
    /// measured velocity lets the filter follow the object's real jerks
    /// without passing on the position noise.
    pub fn with_velocity_accel_noise(mut self, accel_noise_m2_s3: f64) -> Self {
        self.q_with_velocity = accel_noise_m2_s3;
        self
    }

    pub fn fix(&mut self, f: &ObjectFix) -> bool {
        let stamp = f.stamp.saturating_sub(self.latency);
        let c = &f.covariance_m2;
        let known = c[0] > 0.0 && c[4] > 0.0 && c.iter().all(|v| v.is_finite());
        let cov = if known {
            [c[0], c[1], c[3], c[4]]
        } else {
            let v = self.default_std_m.powi(2);
            [v, 0.0, 0.0, v]
        };
        let ok = f.position.is_finite()
            && matches!(
                match f.velocity.filter(|_| f.velocity_variance_m2_s2 > 0.0) {
                    Some(v) => {
                        self.filter.set_accel_noise(self.q_with_velocity);
                        self.filter.update_with_velocity(
                            stamp,
                            [f.position.x, f.position.y],
                            cov,
                            [v.x, v.y],
                            f.velocity_variance_m2_s2,
                        )
                    }
                    None => {
                        self.filter.set_accel_noise(self.q_position_only);
                        self.filter.update(stamp, [f.position.x, f.position.y], cov)
                    }
                },
                Update::Accepted | Update::Reset
            );
        if ok {
            self.z_m = f.position.z;
        } else {
            self.refused += 1;
        }
        ok
    }

    /// Position, velocity and the age of the last fix at `now`.
    pub fn at(&self, now: Timestamp) -> Option<(EnuPoint, EnuVector, f64)> {
        let (p, v, _) = self.filter.at(now)?;
        let age = now
            .saturating_since(self.filter.last_update()?)
            .as_secs_f64();
        Some((
            EnuPoint::new(p[0], p[1], self.z_m),
            EnuVector::new(v[0], v[1], 0.0),
            age,
        ))
    }
}
