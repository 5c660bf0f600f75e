//! The VRX thruster command curve and its inverse.
//!
//! VRX maps a command in [-1, 1] to thrust with a generalised logistic per
//! direction (osrf/vrx `usv_gazebo_thrust_plugin.cc`). Drivers invert it to
//! send newtons as commands; the simulator applies it forward.

use serde::{Deserialize, Serialize};

/// A + (K - A) / (C + exp(-B (x - M)))^(1/v)
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Logistic {
    pub a: f64,
    pub k: f64,
    pub b: f64,
    pub v: f64,
    pub c: f64,
    pub m: f64,
}

impl Logistic {
    pub fn eval(&self, x: f64) -> f64 {
        self.a + (self.k - self.a) / (self.c + (-self.b * (x - self.m)).exp()).powf(1.0 / self.v)
    }

    /// The x giving `y`, if `y` lies strictly inside the curve's range.
    pub fn invert(&self, y: f64) -> Option<f64> {
        let ratio = (self.k - self.a) / (y - self.a);
        if !(ratio.is_finite() && ratio > 0.0) {
            return None;
        }
        let e = ratio.powf(self.v) - self.c;
        if !(e.is_finite() && e > 0.0) {
            return None;
        }
        let x = self.m - e.ln() / self.b;
        x.is_finite().then_some(x)
    }
}

/// Command-to-thrust curve of one WAM-V thruster, with VRX's dead band and clamp.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ThrustCurve {
    /// Source: VRX forward fit, A 0.01, K 59.82, B 5.0, v 0.38, C 0.56, M 0.28.
    pub forward: Logistic,
    /// Source: VRX reverse fit, A -199.13, K -0.09, B 8.84, v 5.34, C 0.99, M -0.57.
    pub reverse: Logistic,
    /// Commands with |x| at or below this give no thrust. Source: VRX, 0.01.
    pub dead_band: f64,
    /// Thrust clamp, N. Source: VRX `maxForceFwd` 250.
    pub max_forward_n: f64,
    /// Thrust clamp, N (negative). Source: VRX `maxForceRev` -100.
    pub max_reverse_n: f64,
}

impl Default for ThrustCurve {
    fn default() -> Self {
        ThrustCurve {
            forward: Logistic {
                a: 0.01,
                k: 59.82,
                b: 5.0,
                v: 0.38,
                c: 0.56,
                m: 0.28,
            },
            reverse: Logistic {
                a: -199.13,
                k: -0.09,
                b: 8.84,
                v: 5.34,
                c: 0.99,
                m: -0.57,
            },
            dead_band: 0.01,
            max_forward_n: 250.0,
            max_reverse_n: -100.0,
        }
    }
}

impl ThrustCurve {
    /// Thrust, N, for a command; the command is clamped to [-1, 1], NaN gives 0.
    pub fn thrust_n(&self, command: f64) -> f64 {
        if command.is_nan() {
            return 0.0;
        }
        let x = command.clamp(-1.0, 1.0);
        let t = if x > self.dead_band {
            self.forward.eval(x)
        } else if x < -self.dead_band {
            self.reverse.eval(x)
        } else {
            0.0
        };
        // Not `clamp`: it panics on NaN bounds, and this runs while a bad
        // file is being checked.
        let (lo, hi) = (self.max_reverse_n, self.max_forward_n);
        if lo <= hi {
            t.clamp(lo, hi)
        } else {
            0.0
        }
    }

    /// Largest forward thrust reachable, N (at command 1, after the clamp).
    pub fn reachable_forward_n(&self) -> f64 {
        self.thrust_n(1.0)
    }

    /// Largest reverse thrust reachable, N (negative).
    pub fn reachable_reverse_n(&self) -> f64 {
        self.thrust_n(-1.0)
    }

    /// The command in [-1, 1] whose thrust is closest to `thrust_n`.
    /// Thrust beyond the reachable range saturates; NaN gives 0.
    pub fn command_for(&self, thrust_n: f64) -> f64 {
        if thrust_n.is_nan() {
            return 0.0;
        }
        let (branch, edge, limit, sign) = if thrust_n > 0.0 {
            (&self.forward, self.reachable_forward_n(), 1.0, 1.0)
        } else if thrust_n < 0.0 {
            (&self.reverse, self.reachable_reverse_n(), -1.0, -1.0)
        } else {
            return 0.0;
        };
        if thrust_n.abs() >= edge.abs() {
            return limit;
        }
        // Smallest thrust just outside the dead band; below half of it send 0.
        let least = branch.eval(sign * self.dead_band);
        if thrust_n.abs() <= least.abs() {
            return if thrust_n.abs() < 0.5 * least.abs() {
                0.0
            } else {
                sign * self.dead_band * 1.0001
            };
        }
        match branch.invert(thrust_n) {
            Some(x) => x.clamp(-1.0, 1.0),
            None => limit,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_published_evaluations() {
        let c = ThrustCurve::default();
        // vehicle-parameters.md: 1 -> 242.7 N, 0.5 -> 80.6, -0.5 -> -15.3, -1 -> -101.9 clamped to -100.
        assert!((c.thrust_n(1.0) - 242.7).abs() < 0.1, "{}", c.thrust_n(1.0));
        assert!((c.thrust_n(0.5) - 80.6).abs() < 0.1, "{}", c.thrust_n(0.5));
        assert!(
            (c.thrust_n(-0.5) + 15.3).abs() < 0.1,
            "{}",
            c.thrust_n(-0.5)
        );
        assert_eq!(c.thrust_n(-1.0), -100.0);
        assert_eq!(c.thrust_n(0.005), 0.0);
        assert_eq!(c.thrust_n(f64::NAN), 0.0);
    }

    #[test]
    fn inverse_round_trips_over_the_reachable_range() {
        let c = ThrustCurve::default();
        let mut t = -99.0;
        while t < 242.0 {
            let x = c.command_for(t);
            assert!((-1.0..=1.0).contains(&x));
            if t.abs() > 2.0 {
                let back = c.thrust_n(x);
                assert!(
                    (back - t).abs() < 1e-6 * t.abs().max(1.0),
                    "{t} -> {x} -> {back}"
                );
            }
            t += 0.37;
        }
        assert_eq!(c.command_for(400.0), 1.0);
        assert_eq!(c.command_for(-400.0), -1.0);
        assert_eq!(c.command_for(0.0), 0.0);
        assert_eq!(c.command_for(f64::NAN), 0.0);
    }
}
