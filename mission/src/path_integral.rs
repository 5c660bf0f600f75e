//! Integral action on the object's path error: a steady push the model
//! does not know (the current's drag, the wind, a heavier object swinging
//! wide on an arc) leaves a steady offset that no weight removes. As in
//! integral line-of-sight guidance for vessels in a current (Børhaug,
//! Pavlov and Pettersen, "Integral LOS control for path following of
//! underactuated marine surface vessels in the presence of constant ocean
//! currents", CDC 2008), the error is integrated in the path's own frame
//! (along, across) and the MPC aims that far beyond the path, so the
//! object settles on it. Only while the object is near its path (no windup
//! through the approach or a hit): from when it has stayed within
//! `within_m` for [`SETTLE_S`], so a return from a hit is not integrated
//! as if it were a steady offset. Bounded.

use hal::{EnuPoint, EnuVector};

use crate::path::ReferenceSample;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathIntegralSettings {
    /// The integrator's time constant, s (0: off).
    pub time_s: f64,
    /// Its bound per axis, m.
    pub max_m: f64,
    /// It integrates only while the object is within this of its reference, m.
    pub within_m: f64,
}

impl PathIntegralSettings {
    pub fn from_config(m: &config::MpcConfig) -> Self {
        PathIntegralSettings {
            time_s: m.path_integral_time_s,
            max_m: m.path_integral_max_m,
            within_m: m.path_integral_within_m,
        }
    }
}

/// How long the object must stay near its path before the error is
/// integrated, s: the approach's own 5 s.
pub const SETTLE_S: f64 = 5.0;

#[derive(Debug, Clone)]
pub struct PathIntegral {
    s: PathIntegralSettings,
    /// Along and across the path (left positive), m.
    offset: [f64; 2],
    /// How long the object has been within `within_m`, s.
    near_s: f64,
}

/// The path's tangent and left normal at a reference sample.
fn axes(r: &ReferenceSample) -> ([f64; 2], [f64; 2]) {
    let (s, c) = r.heading_rad.sin_cos();
    ([c, s], [-s, c])
}

impl PathIntegral {
    pub fn new(s: PathIntegralSettings) -> PathIntegral {
        PathIntegral {
            s,
            offset: [0.0; 2],
            near_s: 0.0,
        }
    }

    /// One step of `dt` with the object at `object` and its reference `r`.
    pub fn update(&mut self, dt: f64, object: EnuPoint, r: &ReferenceSample) {
        if self.s.time_s <= 0.0 || dt.is_nan() || dt <= 0.0 {
            return;
        }
        let (dx, dy) = (r.position.x - object.x, r.position.y - object.y);
        let d = dx.hypot(dy);
        if d.is_nan() || d > self.s.within_m {
            self.near_s = 0.0;
            return;
        }
        self.near_s += dt;
        if self.near_s < SETTLE_S {
            return;
        }
        let (t, n) = axes(r);
        let e = [dx * t[0] + dy * t[1], dx * n[0] + dy * n[1]];
        for (o, e) in self.offset.iter_mut().zip(e) {
            *o = (*o + e * dt / self.s.time_s).clamp(-self.s.max_m, self.s.max_m);
        }
    }

    /// Where the MPC should aim for a stage whose reference is `r`.
    pub fn shift(&self, r: &ReferenceSample) -> EnuVector {
        let (t, n) = axes(r);
        let [a, c] = self.offset;
        EnuVector::new(a * t[0] + c * n[0], a * t[1] + c * n[1], 0.0)
    }

    pub fn offset_m(&self) -> [f64; 2] {
        self.offset
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn east(x: f64) -> ReferenceSample {
        ReferenceSample {
            position: EnuPoint::new(x, 0.0, 0.0),
            velocity: EnuVector::new(1.0, 0.0, 0.0),
            heading_rad: 0.0,
        }
    }

    fn settings() -> PathIntegralSettings {
        PathIntegralSettings {
            time_s: 10.0,
            max_m: 0.5,
            within_m: 1.0,
        }
    }

    #[test]
    fn a_steady_offset_to_the_right_aims_left_and_saturates() {
        let mut p = PathIntegral::new(settings());
        // The object 0.2 m right of its path for 5 s to settle, then 10 s:
        // 0.2 m of aim to the left.
        for k in 0..150 {
            p.update(
                0.1,
                EnuPoint::new(f64::from(k) * 0.1, -0.2, 0.0),
                &east(f64::from(k) * 0.1),
            );
        }
        let s = p.shift(&east(0.0));
        assert!((s.y - 0.2).abs() < 1e-9 && s.x.abs() < 1e-9, "{s:?}");
        for _ in 0..10_000 {
            p.update(0.1, EnuPoint::new(0.0, -0.2, 0.0), &east(0.0));
        }
        assert!((p.offset_m()[1] - 0.5).abs() < 1e-12);
    }

    #[test]
    fn a_return_from_a_hit_is_not_integrated_until_settled() {
        let mut p = PathIntegral::new(settings());
        for k in 0..49 {
            // Within 1 m, closing: not yet 5 s near.
            let y = -0.9 + f64::from(k) * 0.01;
            p.update(0.1, EnuPoint::new(0.0, y, 0.0), &east(0.0));
        }
        assert_eq!(p.offset_m(), [0.0; 2]);
    }

    #[test]
    fn far_off_or_off_it_does_nothing() {
        let mut p = PathIntegral::new(settings());
        p.update(0.1, EnuPoint::new(0.0, -3.0, 0.0), &east(0.0));
        assert_eq!(p.offset_m(), [0.0; 2]);
        let mut off = PathIntegral::new(PathIntegralSettings {
            time_s: 0.0,
            ..settings()
        });
        off.update(0.1, EnuPoint::new(0.0, -0.2, 0.0), &east(0.0));
        assert_eq!(off.offset_m(), [0.0; 2]);
    }

    #[test]
    fn the_aim_turns_with_the_path() {
        let mut p = PathIntegral::new(settings());
        for _ in 0..100 {
            p.update(0.1, EnuPoint::new(0.0, -0.2, 0.0), &east(0.0));
        }
        let north = ReferenceSample {
            heading_rad: std::f64::consts::FRAC_PI_2,
            ..east(0.0)
        };
        // Left of a northbound path is west.
        let s = p.shift(&north);
        assert!((s.x + 0.1).abs() < 1e-9 && s.y.abs() < 1e-9, "{s:?}");
    }
}
