//! The USV's position, velocity, heading and yaw rate from GNSS and IMU.
//!
//! Position and velocity: [`CvFilter`] on the fixes in the local ENU frame,
//! optionally predicting between them with the IMU's acceleration (turned to
//! ENU by its orientation, gravity removed).
//! Heading and yaw rate: the IMU's orientation and gyro (an AHRS already fuses
//! them on any marine IMU). Surge and sway are the velocity in the body axes.
//!
//! Degraded modes, each logged when entered and left:
//! - GNSS silent past its timeout: dead reckoning, the body-frame velocity of
//!   the last good estimate turned with the IMU heading, for at most
//!   `dead_reckoning_s`; the first fix after it restarts the filter there.
//! - IMU stale, NaN or frozen (identical readings): heading from the GNSS
//!   course over ground while the boat makes way, yaw rate taken as zero.

use std::collections::VecDeque;
use std::time::Duration;

use hal::frame::wrap_angle;
use hal::UsvState;
use hal::{EnuPoint, GnssFix, GnssStatus, ImuSample, Timestamp};

use crate::cv::{CvFilter, Update};
use geodesy::LocalDatum;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UsvEstimatorConfig {
    /// Acceleration noise of the boat, m^2/s^3. *Assumed*: ~0.3 m/s^2 manoeuvres.
    pub accel_noise_m2_s3: f64,
    /// Horizontal std used when a fix carries no covariance, m.
    pub default_gnss_std_m: f64,
    /// A fix older than this starts dead reckoning, s.
    pub gnss_timeout_s: f64,
    /// Dead reckoning lasts at most this long; then the state is stale, s.
    pub dead_reckoning_s: f64,
    /// An IMU sample older than this makes the heading come from the course, s.
    pub imu_timeout_s: f64,
    /// Below this speed the course says nothing of the heading, m/s.
    pub course_min_speed_m_s: f64,
    /// This many bit-identical IMU readings in a row mean a frozen sensor
    /// (a live one always has noise); 0 turns the check off (a noise-free
    /// simulated IMU at rest repeats itself legitimately).
    pub imu_frozen_after: u32,
    /// IMU-aided prediction: between fixes the filter integrates the IMU's
    /// acceleration (turned to ENU by its orientation, gravity removed),
    /// with this noise, m^2/s^3, for what it misses; 0 predicts at constant
    /// velocity with `accel_noise_m2_s3` instead.
    pub imu_accel_noise_m2_s3: f64,
    /// Where the GNSS antenna sits on the hull, m, body (forward, left):
    /// taken out of each fix with the heading of the fix's time.
    pub antenna_m: [f64; 2],
    /// How old a fix is at its stamp, s: a driver that stamps on arrival
    /// (nmea_navsat_driver) leaves the receiver's latency in it; 0 when the
    /// stamp is the measurement's own. The fix is folded in at its stamp
    /// less this, and the state predicted from there to now.
    pub gnss_latency_s: f64,
}

impl Default for UsvEstimatorConfig {
    fn default() -> Self {
        UsvEstimatorConfig {
            accel_noise_m2_s3: 0.1,
            default_gnss_std_m: 0.5,
            gnss_timeout_s: 1.0,
            dead_reckoning_s: 10.0,
            imu_timeout_s: 0.2,
            course_min_speed_m_s: 0.3,
            imu_frozen_after: 20,
            // On: the taut-tether MPC needs the boat's speed without the
            // constant-velocity filter's lag (docs/tuning.md).
            imu_accel_noise_m2_s3: 0.003,
            antenna_m: [0.0, 0.0],
            gnss_latency_s: 0.0,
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
    #[error("GNSS stale ({age_s:.2} s old), past dead reckoning")]
    StaleGnss { age_s: f64 },
    #[error("IMU stale ({age_s:.2} s old) and too slow for a course heading")]
    StaleImu { age_s: f64 },
}

/// Where the estimate comes from now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UsvSource {
    Nominal,
    /// GNSS lost: position from the heading and the last speed.
    DeadReckoning,
    /// IMU lost: heading from the course over ground.
    CourseHeading,
}

/// Speed uncertainty while dead reckoning, m/s (grows the position variance).
const DR_SPEED_STD_M_S: f64 = 0.1;
/// IMU headings kept for the fixes' lever arm: past any fix's latency.
const YAWS_KEPT_S: f64 = 2.0;

#[derive(Debug, Clone, Copy)]
struct DeadReckoning {
    since: Timestamp,
    t: Timestamp,
    p: [f64; 2],
    body_v: [f64; 2],
    var0: f64,
}

/// The course over ground from the GNSS filter, low-passed, so that losing
/// the IMU neither steps the heading nor leaves it to the raw course: at
/// 1 m/s the course is noisy and lags the hull by seconds when the tow
/// holds it, and a heading loop closed on it turns the boat hard. Without
/// the IMU the heading is the last good one moved by how much the smoothed
/// course has turned since, and the yaw rate is the course's rate.
#[derive(Debug, Clone, Copy, Default)]
struct Course {
    last: Option<(Timestamp, f64)>,
    rate_rad_s: f64,
    /// The last good IMU heading and the smoothed course then.
    anchor: Option<(f64, f64)>,
}

/// Time constant of the course's and its rate's low-pass, s.
const COURSE_SMOOTHING_S: f64 = 1.0;

impl Course {
    fn update(&mut self, t: Timestamp, course: f64, heading: Option<f64>) {
        let smooth = match self.last {
            Some((t0, c0)) => {
                let dt = t.saturating_since(t0).as_secs_f64();
                let k = (dt / COURSE_SMOOTHING_S).min(1.0);
                let step = k * wrap_angle(course - c0);
                if dt > 0.0 {
                    self.rate_rad_s += k * (step / dt - self.rate_rad_s);
                }
                wrap_angle(c0 + step)
            }
            None => course,
        };
        self.last = Some((t, smooth));
        if let Some(h) = heading {
            self.anchor = Some((h, smooth));
        }
    }

    /// The heading without the IMU, if there was a good one to start from.
    fn heading(&self) -> Option<f64> {
        let (h, c0) = self.anchor?;
        let (_, c) = self.last?;
        Some(wrap_angle(h + wrap_angle(c - c0)))
    }
}

#[derive(Debug, Clone)]
pub struct UsvEstimator {
    cfg: UsvEstimatorConfig,
    course: Course,
    datum: Option<LocalDatum>,
    filter: CvFilter,
    yaw_rad: f64,
    yaw_rate_rad_s: f64,
    imu_stamp: Option<Timestamp>,
    last_raw: Option<[f64; 7]>,
    repeats: u32,
    dr: Option<DeadReckoning>,
    /// The IMU's headings of the last [`YAWS_KEPT_S`], oldest first.
    yaws: VecDeque<(Timestamp, f64)>,
    /// Readings refused (not finite, no fix, outliers, frozen).
    pub refused: u64,
}

fn rotate(yaw: f64, v: [f64; 2]) -> [f64; 2] {
    let (s, c) = yaw.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

impl UsvEstimator {
    /// `datum`: the local frame's origin; `None` takes the first fix.
    pub fn new(cfg: UsvEstimatorConfig, datum: Option<LocalDatum>) -> Self {
        UsvEstimator {
            filter: CvFilter::new(cfg.accel_noise_m2_s3, 1.0),
            course: Course::default(),
            cfg,
            datum,
            yaw_rad: 0.0,
            yaw_rate_rad_s: 0.0,
            imu_stamp: None,
            last_raw: None,
            repeats: 0,
            dr: None,
            yaws: VecDeque::new(),
            refused: 0,
        }
    }

    /// The IMU's heading at `t`: the last sample at or before it, the
    /// oldest kept, or the latest when none is kept.
    fn yaw_at(&self, t: Timestamp) -> f64 {
        let before = self.yaws.iter().rev().find(|(s, _)| *s <= t);
        before
            .or(self.yaws.front())
            .map_or(self.yaw_rad, |&(_, y)| y)
    }

    fn keep_yaw(&mut self, t: Timestamp, yaw: f64) {
        let horizon = t.saturating_sub(Duration::from_secs_f64(YAWS_KEPT_S));
        while self.yaws.get(1).is_some_and(|(s, _)| *s <= horizon) {
            self.yaws.pop_front();
        }
        self.yaws.push_back((t, yaw));
    }

    pub fn datum(&self) -> Option<LocalDatum> {
        self.datum
    }

    /// Sets the local frame's origin if it is not set yet (another node's
    /// datum, learnt after start-up); `false` when it already was.
    pub fn adopt_datum(&mut self, d: LocalDatum) -> bool {
        if self.datum.is_some() {
            return false;
        }
        self.datum = Some(d);
        true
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
        let antenna = datum.to_enu(&fix.position)?;
        let stamp = fix.stamp.saturating_sub(
            Duration::try_from_secs_f64(self.cfg.gnss_latency_s).unwrap_or_default(),
        );
        let arm = rotate(self.yaw_at(stamp), self.cfg.antenna_m);
        let p = EnuPoint::new(antenna.x - arm[0], antenna.y - arm[1], antenna.z);
        let c = &fix.covariance_enu_m2;
        let known = c[0] > 0.0 && c[4] > 0.0 && c.iter().all(|v| v.is_finite());
        let cov = if known {
            [c[0], c[1], c[3], c[4]]
        } else {
            let v = self.cfg.default_gnss_std_m.powi(2);
            [v, 0.0, 0.0, v]
        };
        if let Some(dr) = self.dr.take() {
            // Restart where dead reckoning says the boat is, so the first fix
            // back is weighed against that and not a straight-line guess.
            let (p_dr, var) = self.dead_reckoned(&dr, stamp);
            let v = rotate(self.yaw_rad, dr.body_v);
            self.filter
                .reseed(stamp, p_dr, v, var / 2.0, DR_SPEED_STD_M_S.powi(2));
            tracing::info!(
                after_s = stamp.saturating_since(dr.since).as_secs_f64(),
                "GNSS back: dead reckoning ended"
            );
        }
        match self.filter.update(stamp, [p.x, p.y], cov) {
            Update::Accepted | Update::Reset => {
                self.track_course(stamp);
                Some(p)
            }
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
        // A live sensor never repeats itself to the last bit.
        let q = s.orientation;
        let w = s.angular_velocity_rad_s;
        let raw = [q.w, q.x, q.y, q.z, w[0], w[1], w[2]];
        let frozen_after = self.cfg.imu_frozen_after;
        if self.last_raw == Some(raw) && frozen_after > 0 {
            self.repeats += 1;
            if self.repeats == frozen_after {
                tracing::warn!(
                    repeats = frozen_after,
                    "IMU frozen (identical readings): ignoring it"
                );
            }
            if self.repeats >= frozen_after {
                self.refused += 1;
                return false;
            }
        } else {
            if frozen_after > 0 && self.repeats >= frozen_after {
                tracing::info!("IMU alive again");
            }
            self.repeats = 0;
            self.last_raw = Some(raw);
        }
        self.yaw_rad = yaw;
        self.yaw_rate_rad_s = r;
        self.imu_stamp = Some(s.stamp);
        self.keep_yaw(s.stamp, yaw);
        self.dead_reckon(s.stamp);
        if self.cfg.imu_accel_noise_m2_s3 > 0.0 {
            let a = s.orientation.rotate(s.linear_acceleration_m_s2);
            // Horizontal only; beyond 2 g it is a knock, not the boat.
            let input =
                (a[0].hypot(a[1]) < 20.0).then_some(([a[0], a[1]], self.cfg.imu_accel_noise_m2_s3));
            self.filter.set_accel_input(s.stamp, input);
        }
        true
    }

    /// Starts or advances dead reckoning when GNSS has gone quiet.
    fn dead_reckon(&mut self, now: Timestamp) {
        let Some(last_fix) = self.filter.last_update() else {
            return;
        };
        if now.saturating_since(last_fix).as_secs_f64() <= self.cfg.gnss_timeout_s {
            return;
        }
        match &mut self.dr {
            Some(dr) => {
                let dt = now.saturating_since(dr.t).as_secs_f64();
                let v = rotate(self.yaw_rad, dr.body_v);
                dr.p = [dr.p[0] + v[0] * dt, dr.p[1] + v[1] * dt];
                dr.t = now;
            }
            None => {
                let Some((p, v, var)) = self.filter.at(now) else {
                    return;
                };
                let (s, c) = self.yaw_rad.sin_cos();
                let body_v = [c * v[0] + s * v[1], -s * v[0] + c * v[1]];
                tracing::warn!(
                    speed_m_s = v[0].hypot(v[1]),
                    "GNSS silent: dead reckoning on the IMU heading"
                );
                self.dr = Some(DeadReckoning {
                    since: now,
                    t: now,
                    p,
                    body_v,
                    var0: var,
                });
            }
        }
    }

    /// After each fix: the course, and the drift while the IMU is good.
    fn track_course(&mut self, t: Timestamp) {
        let Some((_, v, _)) = self.filter.at(t) else {
            return;
        };
        if v[0].hypot(v[1]) < self.cfg.course_min_speed_m_s {
            self.course = Course::default();
            return;
        }
        let imu_ok = self
            .imu_stamp
            .is_some_and(|i| t.saturating_since(i).as_secs_f64() <= self.cfg.imu_timeout_s);
        // Not from a reading that has started to repeat: it may be frozen.
        let heading = (imu_ok && self.repeats == 0).then_some(self.yaw_rad);
        self.course.update(t, v[1].atan2(v[0]), heading);
    }

    fn dead_reckoned(&self, dr: &DeadReckoning, now: Timestamp) -> ([f64; 2], f64) {
        let dt = now.saturating_since(dr.t).as_secs_f64();
        let v = rotate(self.yaw_rad, dr.body_v);
        let age = now.saturating_since(dr.since).as_secs_f64();
        (
            [dr.p[0] + v[0] * dt, dr.p[1] + v[1] * dt],
            dr.var0 + 2.0 * (DR_SPEED_STD_M_S * age).powi(2),
        )
    }

    /// The state predicted to `now`, or why there is none.
    pub fn state(&self, now: Timestamp) -> Result<UsvState, NotReady> {
        self.estimate(now).map(|(s, _)| s)
    }

    /// Where the estimate at `now` comes from (or why there is none).
    pub fn source(&self, now: Timestamp) -> Result<UsvSource, NotReady> {
        self.estimate(now).map(|(_, s)| s)
    }

    fn estimate(&self, now: Timestamp) -> Result<(UsvState, UsvSource), NotReady> {
        let imu_t = self.imu_stamp.ok_or(NotReady::NoImu)?;
        let gnss_t = self.filter.last_update().ok_or(NotReady::NoFix)?;
        let gnss_age = now.saturating_since(gnss_t).as_secs_f64();
        let imu_age = now.saturating_since(imu_t).as_secs_f64();
        let imu_ok = imu_age <= self.cfg.imu_timeout_s;
        let (p, v, mut source) = if gnss_age <= self.cfg.gnss_timeout_s || self.dr.is_none() {
            if gnss_age > self.cfg.gnss_timeout_s + self.cfg.imu_timeout_s {
                // No IMU to reckon on (dead reckoning starts from IMU samples).
                return Err(NotReady::StaleGnss { age_s: gnss_age });
            }
            let (p, v, _) = self.filter.at(now).ok_or(NotReady::NoFix)?;
            (p, v, UsvSource::Nominal)
        } else {
            let dr = self.dr.as_ref().ok_or(NotReady::NoFix)?;
            if now.saturating_since(dr.since).as_secs_f64() > self.cfg.dead_reckoning_s || !imu_ok {
                return Err(NotReady::StaleGnss { age_s: gnss_age });
            }
            let (p, _) = self.dead_reckoned(dr, now);
            (p, rotate(self.yaw_rad, dr.body_v), UsvSource::DeadReckoning)
        };
        let (yaw, r) = if imu_ok {
            (self.yaw_rad, self.yaw_rate_rad_s)
        } else if source == UsvSource::Nominal && v[0].hypot(v[1]) >= self.cfg.course_min_speed_m_s
        {
            source = UsvSource::CourseHeading;
            let yaw = self.course.heading().unwrap_or_else(|| v[1].atan2(v[0]));
            (yaw, self.course.rate_rad_s)
        } else {
            return Err(NotReady::StaleImu { age_s: imu_age });
        };
        let (s, c) = yaw.sin_cos();
        Ok((
            UsvState {
                position: EnuPoint::new(p[0], p[1], 0.0),
                yaw_rad: yaw,
                surge_m_s: c * v[0] + s * v[1],
                sway_m_s: -s * v[0] + c * v[1],
                yaw_rate_rad_s: r,
            },
            source,
        ))
    }

    /// World-frame velocity at `now`, m/s (for odometry).
    pub fn velocity(&self, now: Timestamp) -> Option<[f64; 2]> {
        match (self.dr, self.source(now)) {
            (Some(dr), Ok(UsvSource::DeadReckoning)) => Some(rotate(self.yaw_rad, dr.body_v)),
            _ => self.filter.at(now).map(|(_, v, _)| v),
        }
    }

    /// Horizontal position variance (trace), m^2.
    pub fn position_variance(&self, now: Timestamp) -> Option<f64> {
        match (self.dr, self.source(now)) {
            (Some(dr), Ok(UsvSource::DeadReckoning)) => Some(self.dead_reckoned(&dr, now).1),
            _ => self.filter.at(now).map(|(_, _, var)| var),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hal::{GeodeticPosition, Quaternion};

    fn ts(s: f64) -> Timestamp {
        Timestamp::from_secs_f64(s)
    }

    fn datum() -> LocalDatum {
        LocalDatum {
            origin: GeodeticPosition {
                latitude_deg: 45.0,
                longitude_deg: 7.0,
                altitude_m: 0.0,
            },
        }
    }

    fn fix(t: f64, e: f64, n: f64) -> GnssFix {
        GnssFix {
            stamp: ts(t),
            position: datum().to_geodetic(EnuPoint::new(e, n, 0.0)),
            covariance_enu_m2: [0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.01],
            status: GnssStatus::Fix,
        }
    }

    fn imu(t: f64, yaw: f64, r: f64) -> ImuSample {
        ImuSample {
            stamp: ts(t),
            orientation: Quaternion::from_euler(0.0, 0.0, yaw),
            orientation_covariance: [0.0; 9],
            angular_velocity_rad_s: [0.0, 0.0, r],
            angular_velocity_covariance: [0.0; 9],
            linear_acceleration_m_s2: [0.0, 0.0, 9.81],
            linear_acceleration_covariance: [0.0; 9],
        }
    }

    #[test]
    fn the_antennas_lever_arm_is_taken_out_of_each_fix() {
        let cfg = UsvEstimatorConfig {
            antenna_m: [1.0, 0.5],
            ..UsvEstimatorConfig::default()
        };
        let mut e = UsvEstimator::new(cfg, Some(datum()));
        // The boat still at (3, 4) heading north: the antenna 1 m north and
        // 0.5 m west of it.
        let north = std::f64::consts::FRAC_PI_2;
        for k in 0..=300 {
            let t = f64::from(k) * 0.01;
            e.imu(&imu(t, north + 1e-6 * f64::from(k % 7), 0.0));
            if k % 10 == 0 {
                e.gnss(&fix(t, 2.5, 5.0));
            }
        }
        let st = e.state(ts(3.0)).expect("a state");
        assert!((st.position.x - 3.0).abs() < 1e-3, "{:?}", st.position);
        assert!((st.position.y - 4.0).abs() < 1e-3, "{:?}", st.position);
    }

    /// A boat turning on the spot at 0.5 rad/s, its antenna 1 m forward,
    /// its fixes stamped on arrival 0.1 s after they were measured: told
    /// the latency, the estimator takes the lever arm out with the heading
    /// of the fix's time and the boat stays put; not told, it is off by
    /// the arm's swing in those 0.1 s.
    #[test]
    fn a_late_fix_takes_the_lever_arm_at_its_own_time() {
        let off = |latency_s: f64| {
            let cfg = UsvEstimatorConfig {
                antenna_m: [1.0, 0.0],
                gnss_latency_s: latency_s,
                ..UsvEstimatorConfig::default()
            };
            let mut e = UsvEstimator::new(cfg, Some(datum()));
            let yaw = |t: f64| 0.5 * t;
            for k in 0..=400 {
                let t = f64::from(k) * 0.01;
                e.imu(&imu(t, yaw(t), 0.5));
                if k % 10 == 0 && t >= 0.1 {
                    let then = yaw(t - 0.1);
                    e.gnss(&fix(t, 3.0 + then.cos(), 4.0 + then.sin()));
                }
            }
            let st = e.state(ts(4.0)).expect("a state");
            (st.position.x - 3.0).hypot(st.position.y - 4.0)
        };
        assert!(off(0.1) < 0.01, "told: {} m", off(0.1));
        assert!(off(0.0) > 0.03, "not told: {} m", off(0.0));
    }

    /// 1 m/s east for 10 s: GNSS at 10 Hz, IMU at 100 Hz with tiny jitter.
    fn cruising() -> UsvEstimator {
        let mut e = UsvEstimator::new(UsvEstimatorConfig::default(), Some(datum()));
        for k in 0..=1000 {
            let t = f64::from(k) * 0.01;
            if k % 10 == 0 {
                e.gnss(&fix(t, t, 0.0));
            }
            e.imu(&imu(t, 1e-6 * f64::from(k % 7), 0.0));
        }
        e
    }

    /// A boat crabbing 0.2 rad off its course (a tow on a turn) loses its
    /// IMU: the heading does not step to the course, and follows the
    /// course's turn afterwards.
    #[test]
    fn losing_the_imu_does_not_step_the_heading_to_the_course() {
        let mut e = UsvEstimator::new(UsvEstimatorConfig::default(), Some(datum()));
        let course = |t: f64| 0.05 * t;
        let pos = |t: f64| [20.0 * course(t).sin(), 20.0 - 20.0 * course(t).cos()];
        for k in 0..=1000 {
            let t = f64::from(k) * 0.01;
            if k % 10 == 0 {
                let [x, y] = pos(t);
                e.gnss(&fix(t, x, y));
            }
            let wobble = 1e-6 * f64::from(k % 7);
            e.imu(&imu(t, course(t) + 0.2 + wobble, 0.05));
        }
        // The IMU goes silent; the course keeps turning at 0.05 rad/s.
        for k in 1..=30 {
            let t = 10.0 + f64::from(k) * 0.1;
            let [x, y] = pos(t);
            e.gnss(&fix(t, x, y));
        }
        assert_eq!(e.source(ts(13.0)), Ok(UsvSource::CourseHeading));
        let s = e.state(ts(13.0)).expect("course heading");
        let want = course(13.0) + 0.2;
        assert!(
            (s.yaw_rad - want).abs() < 0.06,
            "heading {} (the course is {}, the hull {want})",
            s.yaw_rad,
            course(13.0)
        );
        assert!(
            (s.yaw_rate_rad_s - 0.05).abs() < 0.03,
            "{}",
            s.yaw_rate_rad_s
        );
    }

    #[test]
    fn gnss_silence_is_bridged_by_dead_reckoning_then_declared_stale() {
        let mut e = cruising();
        // GNSS goes silent; the boat turns north-east at 0.1 rad/s by the IMU.
        let mut yaw = 0.0;
        for k in 1..=500 {
            let t = 10.0 + f64::from(k) * 0.01;
            yaw = (0.1 * (t - 10.0)).min(std::f64::consts::FRAC_PI_4);
            e.imu(&imu(t, yaw, 0.1));
        }
        assert_eq!(e.source(ts(15.0)), Ok(UsvSource::DeadReckoning));
        let s = e.state(ts(15.0)).expect("dead reckoning");
        // Along the turned heading, not straight on east.
        assert!(
            s.position.y > 0.5 && s.position.x > 14.0 && s.position.x < 15.0,
            "{s:?}"
        );
        assert!((s.yaw_rad - yaw).abs() < 1e-6 && (s.surge_m_s - 1.0).abs() < 0.05);
        // The first fix back restarts the filter there.
        let back = e.state(ts(15.0)).expect("dr").position;
        assert!(e.gnss(&fix(15.0, back.x + 0.05, back.y)).is_some());
        assert_eq!(e.source(ts(15.0)), Ok(UsvSource::Nominal));
        // A longer silence ends in a stale state, not a made-up one.
        for k in 1..=1200 {
            e.imu(&imu(15.0 + f64::from(k) * 0.01, yaw, 0.0));
        }
        assert!(matches!(e.state(ts(27.0)), Err(NotReady::StaleGnss { .. })));
    }

    #[test]
    fn the_imus_acceleration_carries_the_velocity_between_fixes() {
        // From rest, 0.5 m/s^2 east for 4 s: fixes at 2 Hz, the IMU at 100 Hz.
        let run = |aided: f64| {
            let cfg = UsvEstimatorConfig {
                imu_accel_noise_m2_s3: aided,
                ..UsvEstimatorConfig::default()
            };
            let mut e = UsvEstimator::new(cfg, Some(datum()));
            for k in 0..=400 {
                let t = f64::from(k) * 0.01;
                if k % 50 == 0 {
                    e.gnss(&fix(t, 0.25 * t * t, 0.0));
                }
                let mut s = imu(t, 1e-6 * f64::from(k % 7), 0.0);
                s.linear_acceleration_m_s2 = [0.5, 0.0, 9.81];
                e.imu(&s);
            }
            let s = e.state(ts(4.0)).expect("state");
            ((s.surge_m_s - 2.0).abs(), (s.position.x - 4.0).abs())
        };
        let (v_aided, p_aided) = run(0.003);
        let (v_cv, _) = run(0.0);
        assert!(
            v_aided < 0.05 && p_aided < 0.05,
            "aided: {v_aided} m/s, {p_aided} m"
        );
        assert!(
            v_cv > 3.0 * v_aided,
            "constant velocity lags: {v_cv} vs {v_aided} m/s"
        );
    }

    #[test]
    fn a_frozen_or_nan_imu_hands_the_heading_to_the_course() {
        let mut e = cruising();
        let refused = e.refused;
        // The same reading over and over: frozen after a few.
        let frozen = imu(10.0, 0.3, 0.02);
        for k in 1..=50 {
            let t = 10.0 + f64::from(k) * 0.01;
            if k % 10 == 0 {
                e.gnss(&fix(t, t, 0.0));
            }
            e.imu(&ImuSample {
                stamp: ts(t),
                ..frozen
            });
        }
        assert!(e.refused >= refused + 25, "frozen samples refused");
        assert_eq!(e.source(ts(10.5)), Ok(UsvSource::CourseHeading));
        let s = e.state(ts(10.5)).expect("course heading");
        assert!(
            s.yaw_rad.abs() < 0.05,
            "the last live heading (east), not the frozen 0.3 rad: {s:?}"
        );
        // NaN the same way; and when too slow for a course, no state.
        let mut e = UsvEstimator::new(UsvEstimatorConfig::default(), Some(datum()));
        e.gnss(&fix(0.0, 0.0, 0.0));
        e.imu(&imu(0.0, 0.0, 0.0));
        let mut nan = imu(0.1, 0.0, 0.0);
        nan.orientation.w = f64::NAN;
        assert!(!e.imu(&nan));
        e.gnss(&fix(0.5, 0.0, 0.0));
        assert!(matches!(e.state(ts(0.5)), Err(NotReady::StaleImu { .. })));
    }
}
