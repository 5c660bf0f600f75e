//! Frame-typed points and vectors, so an NED value cannot reach an ENU consumer.
//!
//! ENU (REP 103) is the frame of everything inside the stack. NED appears only
//! at the PX4 edge; [`EnuPoint::to_ned`] and friends are the one place where the
//! axes are swapped, and the MAVLink driver is their only user.

use core::fmt;
use core::marker::PhantomData;
use core::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

/// A coordinate frame marker.
pub trait Frame: Copy + Default + fmt::Debug + PartialEq {
    const NAME: &'static str;
}

/// World frame: x east, y north, z up (REP 103). Local tangent plane at the datum.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Enu;
/// PX4's local frame: x north, y east, z down.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Ned;

impl Frame for Enu {
    const NAME: &'static str = "ENU";
}
impl Frame for Ned {
    const NAME: &'static str = "NED";
}

/// A position in frame `F`, metres.
#[derive(Clone, Copy, Default, PartialEq)]
pub struct Point3<F: Frame> {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    frame: PhantomData<F>,
}

/// A free vector in frame `F` (velocity m/s, acceleration m/s^2, force N: the
/// field name at the use site says which).
#[derive(Clone, Copy, Default, PartialEq)]
pub struct Vector3<F: Frame> {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    frame: PhantomData<F>,
}

pub type EnuPoint = Point3<Enu>;
pub type EnuVector = Vector3<Enu>;
pub type NedPoint = Point3<Ned>;
pub type NedVector = Vector3<Ned>;

impl<F: Frame> fmt::Debug for Point3<F> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}Point({}, {}, {})", F::NAME, self.x, self.y, self.z)
    }
}
impl<F: Frame> fmt::Debug for Vector3<F> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}Vector({}, {}, {})", F::NAME, self.x, self.y, self.z)
    }
}

impl<F: Frame> Point3<F> {
    pub const fn new(x: f64, y: f64, z: f64) -> Self {
        Point3 {
            x,
            y,
            z,
            frame: PhantomData,
        }
    }
    pub fn origin() -> Self {
        Self::new(0.0, 0.0, 0.0)
    }
    /// The vector from the origin to this point.
    pub fn coords(self) -> Vector3<F> {
        Vector3::new(self.x, self.y, self.z)
    }
    pub fn to_array(self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }
    pub fn from_array(a: [f64; 3]) -> Self {
        Self::new(a[0], a[1], a[2])
    }
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }
    /// Distance in the horizontal (x, y) plane.
    pub fn horizontal_distance(self, other: Self) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }
    pub fn distance(self, other: Self) -> f64 {
        (self - other).norm()
    }
}

impl<F: Frame> Vector3<F> {
    pub const fn new(x: f64, y: f64, z: f64) -> Self {
        Vector3 {
            x,
            y,
            z,
            frame: PhantomData,
        }
    }
    pub fn zero() -> Self {
        Self::new(0.0, 0.0, 0.0)
    }
    pub fn to_array(self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }
    pub fn from_array(a: [f64; 3]) -> Self {
        Self::new(a[0], a[1], a[2])
    }
    pub fn dot(self, o: Self) -> f64 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    pub fn norm(self) -> f64 {
        self.dot(self).sqrt()
    }
    pub fn horizontal_norm(self) -> f64 {
        self.x.hypot(self.y)
    }
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }
}

impl<F: Frame> Sub for Point3<F> {
    type Output = Vector3<F>;
    fn sub(self, o: Self) -> Vector3<F> {
        Vector3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}
impl<F: Frame> Add<Vector3<F>> for Point3<F> {
    type Output = Point3<F>;
    fn add(self, v: Vector3<F>) -> Point3<F> {
        Point3::new(self.x + v.x, self.y + v.y, self.z + v.z)
    }
}
impl<F: Frame> Sub<Vector3<F>> for Point3<F> {
    type Output = Point3<F>;
    fn sub(self, v: Vector3<F>) -> Point3<F> {
        Point3::new(self.x - v.x, self.y - v.y, self.z - v.z)
    }
}
impl<F: Frame> Add for Vector3<F> {
    type Output = Vector3<F>;
    fn add(self, o: Self) -> Self {
        Vector3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}
impl<F: Frame> AddAssign for Vector3<F> {
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}
impl<F: Frame> Sub for Vector3<F> {
    type Output = Vector3<F>;
    fn sub(self, o: Self) -> Self {
        Vector3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}
impl<F: Frame> SubAssign for Vector3<F> {
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}
impl<F: Frame> Neg for Vector3<F> {
    type Output = Vector3<F>;
    fn neg(self) -> Self {
        Vector3::new(-self.x, -self.y, -self.z)
    }
}
impl<F: Frame> Mul<f64> for Vector3<F> {
    type Output = Vector3<F>;
    fn mul(self, s: f64) -> Self {
        Vector3::new(self.x * s, self.y * s, self.z * s)
    }
}

// The one place where ENU and NED meet. x_ned = y_enu, y_ned = x_enu, z_ned = -z_enu.
impl EnuPoint {
    pub fn to_ned(self) -> NedPoint {
        NedPoint::new(self.y, self.x, -self.z)
    }
}
impl NedPoint {
    pub fn to_enu(self) -> EnuPoint {
        EnuPoint::new(self.y, self.x, -self.z)
    }
}
impl EnuVector {
    pub fn to_ned(self) -> NedVector {
        NedVector::new(self.y, self.x, -self.z)
    }
}
impl NedVector {
    pub fn to_enu(self) -> EnuVector {
        EnuVector::new(self.y, self.x, -self.z)
    }
}

/// NED components that may each be absent (MAVLink's type mask ignores
/// fields axis by axis) as ENU components, by the same swap as `to_enu`.
pub fn ned_axes_to_enu(ned: [Option<f64>; 3]) -> [Option<f64>; 3] {
    [ned[1], ned[0], ned[2].map(|z| -z)]
}

/// ENU yaw (from east, counter-clockwise) to NED yaw (from north, clockwise),
/// wrapped to (-pi, pi].
pub fn yaw_enu_to_ned(yaw_enu_rad: f64) -> f64 {
    wrap_angle(core::f64::consts::FRAC_PI_2 - yaw_enu_rad)
}

/// NED yaw to ENU yaw; the map is its own inverse.
pub fn yaw_ned_to_enu(yaw_ned_rad: f64) -> f64 {
    wrap_angle(core::f64::consts::FRAC_PI_2 - yaw_ned_rad)
}

/// A body attitude in FLU about ENU (roll, pitch, yaw: yaw from east,
/// counter-clockwise) as PX4's FRD about NED. Roll keeps its sign (both
/// lower the right side), pitch flips (FLU's positive pitch lowers the
/// nose), yaw as [`yaw_enu_to_ned`].
pub fn attitude_flu_to_frd(roll_rad: f64, pitch_rad: f64, yaw_enu_rad: f64) -> (f64, f64, f64) {
    (roll_rad, -pitch_rad, yaw_enu_to_ned(yaw_enu_rad))
}

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    use core::f64::consts::{PI, TAU};
    let mut w = a.rem_euclid(TAU);
    if w > PI {
        w -= TAU;
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::{FRAC_PI_2, PI};

    #[test]
    fn enu_ned_swap_axes_and_invert_up() {
        let p = EnuPoint::new(1.0, 2.0, 3.0);
        let n = p.to_ned();
        assert_eq!((n.x, n.y, n.z), (2.0, 1.0, -3.0));
        assert_eq!(n.to_enu(), p);
        let v = EnuVector::new(-4.0, 5.0, -6.0).to_ned();
        assert_eq!((v.x, v.y, v.z), (5.0, -4.0, 6.0));
    }

    #[test]
    fn masked_axes_swap_as_the_vectors_do() {
        let v = NedVector::new(5.0, -4.0, 6.0).to_enu();
        assert_eq!(
            ned_axes_to_enu([Some(5.0), Some(-4.0), Some(6.0)]),
            [Some(v.x), Some(v.y), Some(v.z)]
        );
        // North ignored: ENU y is absent; down ignored: up is absent.
        assert_eq!(
            ned_axes_to_enu([None, Some(2.0), None]),
            [Some(2.0), None, None]
        );
    }

    #[test]
    fn yaw_conventions() {
        // Facing east in ENU (0) is facing east in NED (pi/2).
        assert!((yaw_enu_to_ned(0.0) - FRAC_PI_2).abs() < 1e-12);
        // Facing north: ENU pi/2, NED 0.
        assert!(yaw_enu_to_ned(FRAC_PI_2).abs() < 1e-12);
        // Facing west: ENU pi, NED -pi/2.
        assert!((yaw_enu_to_ned(PI) + FRAC_PI_2).abs() < 1e-12);
        for a in [-3.0, -1.0, 0.3, 2.9] {
            assert!((yaw_ned_to_enu(yaw_enu_to_ned(a)) - a).abs() < 1e-12);
        }
    }

    #[test]
    fn attitude_in_frd() {
        // Nose down in FLU (positive pitch) is a negative pitch in FRD.
        let (r, p, y) = attitude_flu_to_frd(0.1, 0.2, 0.0);
        assert_eq!((r, p), (0.1, -0.2));
        assert!((y - FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn wrap_is_in_half_open_interval() {
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(0.5 + 4.0 * PI) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn point_vector_algebra() {
        let a = EnuPoint::new(1.0, 1.0, 0.0);
        let b = EnuPoint::new(4.0, 5.0, 0.0);
        assert_eq!((b - a).norm(), 5.0);
        assert_eq!(a + (b - a), b);
        assert_eq!(a.horizontal_distance(b), 5.0);
    }
}
