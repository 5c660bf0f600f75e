//! Sensor readings and the traits that deliver them.

use crate::clock::Timestamp;
use crate::error::ErrorType;
use crate::frame::{EnuPoint, EnuVector};

/// WGS-84 geodetic position. Degrees in f64: f32 would quantise to 0.4-1.5 m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeodeticPosition {
    pub latitude_deg: f64,
    pub longitude_deg: f64,
    /// Height above the WGS-84 ellipsoid, metres.
    pub altitude_m: f64,
}

/// A WGS-84 position with its height above mean sea level (the geoid), as
/// PX4 and MAVLink give altitudes. Not a [`GeodeticPosition`] (above the
/// ellipsoid): the two differ by the geoid's height, 20-30 m in places,
/// and turn into each other only here.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AmslPosition {
    pub latitude_deg: f64,
    pub longitude_deg: f64,
    /// Height above mean sea level, metres.
    pub altitude_amsl_m: f64,
}

impl AmslPosition {
    /// `[lat, lon]` (altitude 0) or `[lat, lon, alt above mean sea level]`,
    /// as configurations give an origin; `None` as [`GeodeticPosition::from_slice`].
    pub fn from_slice(v: &[f64]) -> Option<Self> {
        GeodeticPosition::from_slice(v).map(|g| AmslPosition {
            latitude_deg: g.latitude_deg,
            longitude_deg: g.longitude_deg,
            altitude_amsl_m: g.altitude_m,
        })
    }

    pub fn is_valid(&self) -> bool {
        self.above_ellipsoid(0.0).is_valid()
    }

    /// Above the ellipsoid, the geoid `geoid_height_m` above it here.
    pub fn above_ellipsoid(self, geoid_height_m: f64) -> GeodeticPosition {
        GeodeticPosition {
            latitude_deg: self.latitude_deg,
            longitude_deg: self.longitude_deg,
            altitude_m: self.altitude_amsl_m + geoid_height_m,
        }
    }
}

impl GeodeticPosition {
    /// Above mean sea level, the geoid `geoid_height_m` above the ellipsoid here.
    pub fn above_mean_sea_level(self, geoid_height_m: f64) -> AmslPosition {
        AmslPosition {
            latitude_deg: self.latitude_deg,
            longitude_deg: self.longitude_deg,
            altitude_amsl_m: self.altitude_m - geoid_height_m,
        }
    }

    pub fn is_valid(&self) -> bool {
        self.latitude_deg.is_finite()
            && self.longitude_deg.is_finite()
            && self.altitude_m.is_finite()
            && (-90.0..=90.0).contains(&self.latitude_deg)
            && (-180.0..=180.0).contains(&self.longitude_deg)
    }

    /// `[lat, lon]` (altitude 0) or `[lat, lon, alt]`, as configurations
    /// give them; `None` for another length or an invalid position.
    pub fn from_slice(v: &[f64]) -> Option<Self> {
        let (lat, lon, alt) = match *v {
            [lat, lon] => (lat, lon, 0.0),
            [lat, lon, alt] => (lat, lon, alt),
            _ => return None,
        };
        let p = GeodeticPosition {
            latitude_deg: lat,
            longitude_deg: lon,
            altitude_m: alt,
        };
        p.is_valid().then_some(p)
    }
}

/// Fix quality, as in sensor_msgs/NavSatStatus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum GnssStatus {
    NoFix,
    Fix,
    /// Satellite-based augmentation.
    SbasFix,
    /// Ground-based augmentation (RTK).
    GbasFix,
}

impl GnssStatus {
    /// sensor_msgs/NavSatStatus's number for it (-1 no fix .. 2 GBAS).
    pub fn nav_sat_status(self) -> i8 {
        match self {
            GnssStatus::NoFix => -1,
            GnssStatus::Fix => 0,
            GnssStatus::SbasFix => 1,
            GnssStatus::GbasFix => 2,
        }
    }

    /// The inverse of [`GnssStatus::nav_sat_status`] (anything above 2 is GBAS).
    pub fn from_nav_sat_status(s: i8) -> GnssStatus {
        match s {
            s if s < 0 => GnssStatus::NoFix,
            0 => GnssStatus::Fix,
            1 => GnssStatus::SbasFix,
            _ => GnssStatus::GbasFix,
        }
    }
}

/// One GNSS fix with its covariance in the local ENU axes (m^2, row-major 3x3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GnssFix {
    pub stamp: Timestamp,
    pub position: GeodeticPosition,
    pub covariance_enu_m2: [f64; 9],
    pub status: GnssStatus,
}

/// Unit quaternion (w, x, y, z) rotating body FLU vectors into world ENU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quaternion {
    pub w: f64,
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl Quaternion {
    pub const IDENTITY: Quaternion = Quaternion {
        w: 1.0,
        x: 0.0,
        y: 0.0,
        z: 0.0,
    };

    /// From roll, pitch, yaw (ZYX intrinsic), radians.
    pub fn from_euler(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> Self {
        let (sr, cr) = (roll_rad * 0.5).sin_cos();
        let (sp, cp) = (pitch_rad * 0.5).sin_cos();
        let (sy, cy) = (yaw_rad * 0.5).sin_cos();
        Quaternion {
            w: cr * cp * cy + sr * sp * sy,
            x: sr * cp * cy - cr * sp * sy,
            y: cr * sp * cy + sr * cp * sy,
            z: cr * cp * sy - sr * sp * cy,
        }
    }

    /// Yaw (rotation about world z), radians, from east counter-clockwise.
    pub fn yaw_rad(&self) -> f64 {
        let siny = 2.0 * (self.w * self.z + self.x * self.y);
        let cosy = 1.0 - 2.0 * (self.y * self.y + self.z * self.z);
        siny.atan2(cosy)
    }

    /// `v` (body FLU) in the world frame (ENU).
    pub fn rotate(&self, v: [f64; 3]) -> [f64; 3] {
        let (w, x, y, z) = (self.w, self.x, self.y, self.z);
        // v + 2 q_v x (q_v x v + w v)
        let t = [
            y * v[2] - z * v[1] + w * v[0],
            z * v[0] - x * v[2] + w * v[1],
            x * v[1] - y * v[0] + w * v[2],
        ];
        [
            v[0] + 2.0 * (y * t[2] - z * t[1]),
            v[1] + 2.0 * (z * t[0] - x * t[2]),
            v[2] + 2.0 * (x * t[1] - y * t[0]),
        ]
    }

    pub fn is_finite(&self) -> bool {
        self.w.is_finite() && self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }
}

/// One IMU sample, body frame FLU, as in sensor_msgs/Imu.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    pub stamp: Timestamp,
    pub orientation: Quaternion,
    /// Row-major 3x3 covariance of roll, pitch, yaw errors, rad^2.
    pub orientation_covariance: [f64; 9],
    /// Body angular rate, rad/s.
    pub angular_velocity_rad_s: [f64; 3],
    pub angular_velocity_covariance: [f64; 9],
    /// Specific force in the body frame, m/s^2 (reads +9.81 on z at rest).
    pub linear_acceleration_m_s2: [f64; 3],
    pub linear_acceleration_covariance: [f64; 9],
}

/// A position fix of the towed object, already in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectFix {
    pub stamp: Timestamp,
    pub position: EnuPoint,
    /// Row-major 3x3 covariance, m^2.
    pub covariance_m2: [f64; 9],
    /// Velocity, when the tracker measures it (a GNSS receiver's Doppler).
    pub velocity: Option<EnuVector>,
    /// Variance of each horizontal velocity component, (m/s)^2; 0: unknown.
    pub velocity_variance_m2_s2: f64,
}

/// A GNSS receiver.
pub trait Gnss: ErrorType {
    /// The oldest fix not yet returned, if any.
    fn poll_fix(&mut self) -> Result<Option<GnssFix>, Self::Error>;
}

/// An inertial measurement unit.
pub trait Imu: ErrorType {
    /// The oldest sample not yet returned, if any.
    fn poll_sample(&mut self) -> Result<Option<ImuSample>, Self::Error>;
}

/// Whatever locates the towed object (its own GNSS, a camera on a robot).
pub trait ObjectTracker: ErrorType {
    /// The oldest fix not yet returned, if any.
    fn poll_fix(&mut self) -> Result<Option<ObjectFix>, Self::Error>;
}

impl<T: Gnss + ?Sized> Gnss for &mut T {
    fn poll_fix(&mut self) -> Result<Option<GnssFix>, Self::Error> {
        (**self).poll_fix()
    }
}
impl<T: Imu + ?Sized> Imu for &mut T {
    fn poll_sample(&mut self) -> Result<Option<ImuSample>, Self::Error> {
        (**self).poll_sample()
    }
}
impl<T: ObjectTracker + ?Sized> ObjectTracker for &mut T {
    fn poll_fix(&mut self) -> Result<Option<ObjectFix>, Self::Error> {
        (**self).poll_fix()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_yaw_round_trip() {
        for yaw in [-3.0, -1.2, 0.0, 0.7, 3.1] {
            let q = Quaternion::from_euler(0.0, 0.0, yaw);
            assert!((q.yaw_rad() - yaw).abs() < 1e-12);
        }
    }

    #[test]
    fn rotation_takes_body_forward_to_the_heading_and_levels_a_pitch() {
        let q = Quaternion::from_euler(0.0, 0.0, core::f64::consts::FRAC_PI_2);
        let v = q.rotate([1.0, 0.0, 0.0]);
        assert!(v[0].abs() < 1e-12 && (v[1] - 1.0).abs() < 1e-12, "{v:?}");
        // Nose down 0.1 rad (pitch +0.1 in FLU): gravity's reading rotates back to up.
        let q = Quaternion::from_euler(0.0, 0.1, 0.0);
        let g_body = [-9.81 * 0.1f64.sin(), 0.0, 9.81 * 0.1f64.cos()];
        let w = q.rotate(g_body);
        assert!(
            w[0].abs() < 1e-9 && w[1].abs() < 1e-9 && (w[2] - 9.81).abs() < 1e-9,
            "{w:?}"
        );
    }

    #[test]
    fn geodetic_validity() {
        let ok = GeodeticPosition {
            latitude_deg: -33.7,
            longitude_deg: 150.7,
            altitude_m: 0.0,
        };
        assert!(ok.is_valid());
        assert!(!GeodeticPosition {
            latitude_deg: 91.0,
            ..ok
        }
        .is_valid());
        assert!(!GeodeticPosition {
            longitude_deg: f64::NAN,
            ..ok
        }
        .is_valid());
    }

    #[test]
    fn mean_sea_level_and_the_ellipsoid_differ_by_the_geoid_only() {
        let g = GeodeticPosition {
            latitude_deg: -33.7,
            longitude_deg: 150.7,
            altitude_m: 30.0,
        };
        let a = g.above_mean_sea_level(22.5);
        assert_eq!(a.altitude_amsl_m, 7.5);
        assert_eq!((a.latitude_deg, a.longitude_deg), (-33.7, 150.7));
        assert_eq!(a.above_ellipsoid(22.5), g);
        let parsed = AmslPosition::from_slice(&[-33.7, 150.7, 7.5]).expect("valid");
        assert_eq!(parsed, a);
        assert!(AmslPosition::from_slice(&[91.0, 0.0]).is_none());
    }
}
