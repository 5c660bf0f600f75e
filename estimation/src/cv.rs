//! A horizontal constant-velocity Kalman filter: state (x, y, vx, vy) in ENU,
//! white-noise acceleration, position measurements with their covariance.

use std::collections::VecDeque;

use hal::Timestamp;
use nalgebra::{Matrix2, Matrix2x4, Matrix4, Vector2, Vector4};

/// What a measurement did to the filter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Update {
    Accepted,
    /// Outside the gate: ignored as an outlier.
    Rejected,
    /// Too many outliers in a row (or the first fix): restarted on it.
    Reset,
    /// Not finite, or older than the filter: ignored.
    Invalid,
}

/// Squared Mahalanobis distance beyond which a fix is an outlier
/// (chi-square, 2 degrees of freedom, p = 0.999).
const GATE_CHI2: f64 = 13.8;
/// The same for position and velocity (4 degrees of freedom, p = 0.999).
const GATE_CHI2_PV: f64 = 18.5;
/// Consecutive outliers after which the filter restarts on the sensor.
const RESET_AFTER: u32 = 8;
/// Covariance growth per consecutive outlier: a real manoeuvre the model
/// missed is accepted after a few fixes, a lone glitch is not.
const INFLATE: f64 = 2.0;
/// Acceleration inputs kept: 5 s of a 100 Hz IMU, past any fix's latency
/// and a GNSS gap's first seconds; older ones are dropped first.
const INPUTS_KEPT: usize = 512;

/// A measured acceleration (ENU, m/s^2) and the noise (m^2/s^3) for what it
/// misses; `None`: constant velocity on the white-acceleration noise.
type Input = Option<([f64; 2], f64)>;

#[derive(Debug, Clone)]
pub struct CvFilter {
    x: Vector4<f64>,
    p: Matrix4<f64>,
    t: Option<Timestamp>,
    /// Acceleration noise spectral density, m^2/s^3.
    q: f64,
    /// Velocity variance when (re)started, (m/s)^2.
    v0_var: f64,
    /// The measured accelerations from their stamps on, oldest first, the
    /// first one in force at `t`: a fix measured before now is reached, and
    /// then now, each stretch on the input of its own time
    /// ([`CvFilter::set_accel_input`]).
    inputs: VecDeque<(Timestamp, Input)>,
    outliers_in_row: u32,
    pub rejected: u64,
}

impl CvFilter {
    pub fn new(accel_noise_m2_s3: f64, initial_speed_std_m_s: f64) -> Self {
        CvFilter {
            x: Vector4::zeros(),
            p: Matrix4::identity(),
            t: None,
            q: accel_noise_m2_s3.max(1e-9),
            v0_var: initial_speed_std_m_s.powi(2).max(1e-9),
            inputs: VecDeque::with_capacity(INPUTS_KEPT),
            outliers_in_row: 0,
            rejected: 0,
        }
    }

    /// Changes the acceleration noise for the predictions from now on.
    pub fn set_accel_noise(&mut self, accel_noise_m2_s3: f64) {
        if accel_noise_m2_s3.is_finite() && accel_noise_m2_s3 > 0.0 {
            self.q = accel_noise_m2_s3;
        }
    }

    /// Predicts with a measured acceleration from `stamp` on (an IMU's, in
    /// ENU), its noise `accel_noise_m2_s3` replacing the white-acceleration
    /// model's; `None` goes back to constant velocity. An input older than
    /// the last is ignored.
    pub fn set_accel_input(&mut self, stamp: Timestamp, input: Input) {
        if self.inputs.back().is_some_and(|(t, _)| stamp < *t) {
            return;
        }
        let input = input.filter(|(a, q)| a.iter().all(|v| v.is_finite()) && *q > 0.0);
        if self.inputs.len() == INPUTS_KEPT {
            self.inputs.pop_front();
        }
        self.inputs.push_back((stamp, input));
        if let Some(t) = self.t {
            self.drop_inputs_before(t);
        }
    }

    /// Forgets the inputs that ended before `t` (the one in force at `t` stays).
    fn drop_inputs_before(&mut self, t: Timestamp) {
        while self.inputs.get(1).is_some_and(|(s, _)| *s <= t) {
            self.inputs.pop_front();
        }
    }

    pub fn is_started(&self) -> bool {
        self.t.is_some()
    }

    /// Stamp of the last accepted measurement.
    pub fn last_update(&self) -> Option<Timestamp> {
        self.t
    }

    /// The state and covariance at `to`, from the last update's, each
    /// stretch between inputs on its own input (none before the first).
    fn predicted(&self, to: Timestamp) -> (Vector4<f64>, Matrix4<f64>) {
        let Some(from) = self.t else {
            return (self.x, self.p);
        };
        let (mut x, mut p) = (self.x, self.p);
        let mut at = from;
        let mut input = None;
        for &(start, next) in &self.inputs {
            if start > at {
                let end = start.min(to);
                (x, p) = self.step(x, p, end.saturating_since(at).as_secs_f64(), input);
                at = end;
            }
            if start >= to {
                break;
            }
            input = next;
        }
        if to > at {
            (x, p) = self.step(x, p, to.saturating_since(at).as_secs_f64(), input);
        }
        (x, p)
    }

    /// One stretch of `dt` s on one input.
    fn step(
        &self,
        x: Vector4<f64>,
        p: Matrix4<f64>,
        dt: f64,
        input: Input,
    ) -> (Vector4<f64>, Matrix4<f64>) {
        let mut f = Matrix4::identity();
        f[(0, 2)] = dt;
        f[(1, 3)] = dt;
        let (d2, d3) = (dt * dt / 2.0, dt * dt * dt / 3.0);
        let q = input.map_or(self.q, |(_, q)| q);
        let mut qm = Matrix4::zeros();
        for i in 0..2 {
            qm[(i, i)] = d3 * q;
            qm[(i, i + 2)] = d2 * q;
            qm[(i + 2, i)] = d2 * q;
            qm[(i + 2, i + 2)] = dt * q;
        }
        let mut x = f * x;
        if let Some((a, _)) = input {
            x[0] += d2 * a[0];
            x[1] += d2 * a[1];
            x[2] += dt * a[0];
            x[3] += dt * a[1];
        }
        (x, f * p * f.transpose() + qm)
    }

    /// Position (x, y) and velocity (vx, vy) predicted to `now`, with the
    /// position variance trace; `None` before the first fix.
    pub fn at(&self, now: Timestamp) -> Option<([f64; 2], [f64; 2], f64)> {
        self.t?;
        let (x, p) = self.predicted(now);
        Some(([x[0], x[1]], [x[2], x[3]], p[(0, 0)] + p[(1, 1)]))
    }

    fn reset(&mut self, stamp: Timestamp, z: Vector2<f64>, r: Matrix2<f64>, keep_velocity: bool) {
        let v = if keep_velocity {
            (self.x[2], self.x[3])
        } else {
            (0.0, 0.0)
        };
        self.x = Vector4::new(z[0], z[1], v.0, v.1);
        self.p = Matrix4::zeros();
        self.p.fixed_view_mut::<2, 2>(0, 0).copy_from(&r);
        self.p[(2, 2)] = self.v0_var;
        self.p[(3, 3)] = self.v0_var;
        self.t = Some(stamp);
        self.outliers_in_row = 0;
    }

    /// A fix outside the gate: counted, and the covariance inflated; after
    /// a run of them the filter restarts on the fix (`restart`).
    fn outlier(&mut self, restart: impl FnOnce(&mut Self)) -> Update {
        self.rejected += 1;
        self.outliers_in_row += 1;
        if self.outliers_in_row >= RESET_AFTER {
            tracing::warn!(
                outliers = self.outliers_in_row,
                "fixes keep disagreeing with the filter: restarting on them"
            );
            restart(self);
            self.outliers_in_row = 0;
            return Update::Reset;
        }
        self.p *= INFLATE;
        Update::Rejected
    }

    /// Restarts the filter on a state from elsewhere (dead reckoning through
    /// a sensor gap), with isotropic variances.
    pub fn reseed(
        &mut self,
        stamp: Timestamp,
        p: [f64; 2],
        v: [f64; 2],
        pos_var: f64,
        vel_var: f64,
    ) {
        if !(p.iter().chain(&v).all(|x| x.is_finite()) && pos_var > 0.0 && vel_var > 0.0) {
            return;
        }
        self.x = Vector4::new(p[0], p[1], v[0], v[1]);
        self.p = Matrix4::from_diagonal(&Vector4::new(pos_var, pos_var, vel_var, vel_var));
        self.t = Some(stamp);
        self.outliers_in_row = 0;
    }

    /// A fix of position (2x2 covariance, row-major, m^2) and velocity
    /// (`v_var`, (m/s)^2 per axis), as a GNSS receiver with Doppler gives.
    pub fn update_with_velocity(
        &mut self,
        stamp: Timestamp,
        xy: [f64; 2],
        cov: [f64; 4],
        v: [f64; 2],
        v_var: f64,
    ) -> Update {
        let z = Vector4::new(xy[0], xy[1], v[0], v[1]);
        let mut r = Matrix4::zeros();
        r[(0, 0)] = cov[0];
        r[(0, 1)] = cov[1];
        r[(1, 0)] = cov[2];
        r[(1, 1)] = cov[3];
        r[(2, 2)] = v_var;
        r[(3, 3)] = v_var;
        if !z.iter().chain(r.iter()).all(|v| v.is_finite())
            || cov[0] <= 0.0
            || cov[3] <= 0.0
            || v_var <= 0.0
        {
            return Update::Invalid;
        }
        let Some(t) = self.t else {
            self.reset(
                stamp,
                z.fixed_rows::<2>(0).into(),
                Matrix2::new(cov[0], cov[1], cov[2], cov[3]),
                false,
            );
            self.x[2] = v[0];
            self.x[3] = v[1];
            self.p[(2, 2)] = v_var;
            self.p[(3, 3)] = v_var;
            return Update::Reset;
        };
        if stamp < t {
            return Update::Invalid;
        }
        let (x, p) = self.predicted(stamp);
        let y = z - x;
        let s = p + r;
        let Some(s_inv) = s.try_inverse() else {
            return Update::Invalid;
        };
        let d2 = (y.transpose() * s_inv * y)[(0, 0)];
        if d2.is_nan() || d2 > GATE_CHI2_PV {
            return self.outlier(|f| {
                f.x = z;
                f.p = r;
                f.t = Some(stamp);
            });
        }
        let k = p * s_inv;
        self.x = x + k * y;
        let i_k = Matrix4::identity() - k;
        self.p = i_k * p * i_k.transpose() + k * r * k.transpose();
        self.t = Some(stamp);
        self.outliers_in_row = 0;
        Update::Accepted
    }

    /// A position fix `(x, y)` with its 2x2 covariance (row-major, m^2).
    pub fn update(&mut self, stamp: Timestamp, xy: [f64; 2], cov: [f64; 4]) -> Update {
        let z = Vector2::new(xy[0], xy[1]);
        let r = Matrix2::new(cov[0], cov[1], cov[2], cov[3]);
        if !z.iter().chain(r.iter()).all(|v| v.is_finite()) || r[(0, 0)] <= 0.0 || r[(1, 1)] <= 0.0
        {
            return Update::Invalid;
        }
        let Some(t) = self.t else {
            self.reset(stamp, z, r, false);
            return Update::Reset;
        };
        if stamp < t {
            return Update::Invalid;
        }
        let (x, p) = self.predicted(stamp);
        let h = Matrix2x4::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
        let y = z - h * x;
        let s = h * p * h.transpose() + r;
        let Some(s_inv) = s.try_inverse() else {
            return Update::Invalid;
        };
        let d2 = (y.transpose() * s_inv * y)[(0, 0)];
        if d2.is_nan() || d2 > GATE_CHI2 {
            return self.outlier(|f| f.reset(stamp, z, r, true));
        }
        let k = p * h.transpose() * s_inv;
        self.x = x + k * y;
        // Joseph form keeps P symmetric positive semi-definite.
        let i_kh = Matrix4::identity() - k * h;
        self.p = i_kh * p * i_kh.transpose() + k * r * k.transpose();
        self.t = Some(stamp);
        self.outliers_in_row = 0;
        Update::Accepted
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ts(s: f64) -> Timestamp {
        Timestamp::from_secs_f64(s)
    }

    #[test]
    fn converges_on_constant_velocity_and_gates_a_jump() {
        let mut f = CvFilter::new(0.05, 2.0);
        for i in 0..100 {
            let t = f64::from(i) * 0.1;
            f.update(ts(t), [1.5 * t, -0.5 * t], [0.01, 0.0, 0.0, 0.01]);
        }
        let (p, v, _) = f.at(ts(9.9)).unwrap();
        assert!(
            (v[0] - 1.5).abs() < 0.05 && (v[1] + 0.5).abs() < 0.05,
            "{v:?}"
        );
        assert!((p[0] - 14.85).abs() < 0.05);
        assert_eq!(
            f.update(ts(10.0), [100.0, 0.0], [0.01, 0.0, 0.0, 0.01]),
            Update::Rejected
        );
        assert_eq!(
            f.update(ts(10.0), [f64::NAN, 0.0], [0.01, 0.0, 0.0, 0.01]),
            Update::Invalid
        );
        assert_eq!(
            f.update(ts(10.1), [15.15, -5.05], [0.01, 0.0, 0.0, 0.01]),
            Update::Accepted
        );
    }

    #[test]
    fn restarts_after_a_run_of_outliers() {
        let mut f = CvFilter::new(0.05, 2.0);
        f.update(ts(0.0), [0.0, 0.0], [0.01, 0.0, 0.0, 0.01]);
        f.update(ts(0.1), [0.0, 0.0], [0.01, 0.0, 0.0, 0.01]);
        let mut last = Update::Accepted;
        for i in 0..RESET_AFTER {
            last = f.update(
                ts(0.2 + f64::from(i) * 0.1),
                [50.0, 50.0],
                [0.01, 0.0, 0.0, 0.01],
            );
        }
        assert_eq!(last, Update::Reset);
        let (p, _, _) = f.at(ts(0.7)).unwrap();
        assert!((p[0] - 50.0).abs() < 1e-9);
    }

    /// A fix measured before an acceleration began and folded in after it
    /// came: the filter predicts to the fix on the input of the fix's
    /// time, then to now on the later one, as if the fix had come at once.
    #[test]
    fn a_late_fix_is_folded_in_at_its_own_time() {
        let q = 0.01;
        let at_once = |late: bool| {
            let mut f = CvFilter::new(0.05, 2.0);
            f.update(ts(0.0), [0.0, 0.0], [1e-4, 0.0, 0.0, 1e-4]);
            f.set_accel_input(ts(0.0), Some(([0.0, 0.0], q)));
            let fix = |f: &mut CvFilter| f.update(ts(1.0), [0.0, 0.0], [1e-4, 0.0, 0.0, 1e-4]);
            if !late {
                assert_eq!(fix(&mut f), Update::Accepted);
            }
            f.set_accel_input(ts(1.05), Some(([1.0, 0.0], q)));
            if late {
                assert_eq!(fix(&mut f), Update::Accepted);
            }
            f.at(ts(1.25)).unwrap()
        };
        let (p_late, v_late, _) = at_once(true);
        let (p_now, v_now, _) = at_once(false);
        // 0.2 s of 1 m/s^2 since the input began: 0.02 m and 0.2 m/s.
        assert!((p_now[0] - 0.02).abs() < 1e-3, "{p_now:?}");
        assert!((v_now[0] - 0.2).abs() < 1e-3, "{v_now:?}");
        assert!((p_late[0] - p_now[0]).abs() < 1e-12, "{p_late:?} {p_now:?}");
        assert!((v_late[0] - v_now[0]).abs() < 1e-12, "{v_late:?} {v_now:?}");
    }

    /// The inputs kept are bounded, and an input older than the last is
    /// refused.
    #[test]
    fn the_inputs_kept_are_bounded_and_in_order() {
        let mut f = CvFilter::new(0.05, 2.0);
        for i in 0..3 * INPUTS_KEPT {
            f.set_accel_input(ts(i as f64 * 0.01), Some(([0.1, 0.0], 0.01)));
        }
        assert_eq!(f.inputs.len(), INPUTS_KEPT);
        let last = f.inputs.back().copied();
        f.set_accel_input(ts(0.0), None);
        assert_eq!(f.inputs.back().copied(), last);
    }
}
