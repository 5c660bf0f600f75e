//! The USV reference controller (100 Hz): tracks the MPC's predicted USV
//! trajectory with the MPC's thrust as feedforward, plus feedback on surge
//! (with along-track position) and heading (with cross-track position),
//! allocated to port and starboard with yaw priority under saturation.

use config::UsvConfig;
use hal::frame::wrap_angle;
use hal::UsvState;
use hal::{ThrustCommand, ThrustLimits};
use team_mpc::UsvWaypoint;

/// Gains, chosen here (*assumed*), in SI per second.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UsvControlGains {
    /// Surge speed error to acceleration, 1/s.
    pub surge: f64,
    /// Along-track position error to surge speed, 1/s.
    pub along_track: f64,
    /// Heading error to yaw acceleration, 1/s^2.
    pub heading: f64,
    /// Yaw-rate error to yaw acceleration, 1/s.
    pub yaw_rate: f64,
    /// Cross-track error to heading correction, rad/m (through atan).
    pub cross_track: f64,
}

impl Default for UsvControlGains {
    fn default() -> Self {
        UsvControlGains {
            surge: 1.5,
            along_track: 0.0,
            heading: 1.2,
            yaw_rate: 2.5,
            cross_track: 0.0,
        }
    }
}

#[derive(Debug, Clone)]
pub struct UsvController {
    gains: UsvControlGains,
    m11: f64,
    m33: f64,
    separation_m: f64,
}

/// The plan interpolated at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UsvSetpoint {
    pub position: [f64; 2],
    pub yaw_rad: f64,
    pub surge_m_s: f64,
    pub yaw_rate_rad_s: f64,
    pub thrust: ThrustCommand,
}

/// The plan at `t_s` after it was made: linear between waypoints, the
/// thrust of the interval containing `t_s` (it is piecewise constant).
pub fn sample_plan(plan: &[UsvWaypoint], t_s: f64) -> Option<UsvSetpoint> {
    let first = plan.first()?;
    let at = |w: &UsvWaypoint| UsvSetpoint {
        position: [w.position.x, w.position.y],
        yaw_rad: w.yaw_rad,
        surge_m_s: w.surge_m_s,
        yaw_rate_rad_s: w.yaw_rate_rad_s,
        thrust: w.thrust,
    };
    if t_s <= first.t_s {
        return Some(at(first));
    }
    let Some(i) = plan.iter().position(|w| w.t_s >= t_s) else {
        return plan.last().map(at);
    };
    let (a, b) = (&plan[i - 1], &plan[i]);
    let f = ((t_s - a.t_s) / (b.t_s - a.t_s).max(1e-9)).clamp(0.0, 1.0);
    let lerp = |x: f64, y: f64| x + f * (y - x);
    Some(UsvSetpoint {
        position: [
            lerp(a.position.x, b.position.x),
            lerp(a.position.y, b.position.y),
        ],
        yaw_rad: wrap_angle(a.yaw_rad + f * wrap_angle(b.yaw_rad - a.yaw_rad)),
        surge_m_s: lerp(a.surge_m_s, b.surge_m_s),
        yaw_rate_rad_s: lerp(a.yaw_rate_rad_s, b.yaw_rate_rad_s),
        thrust: b.thrust,
    })
}

impl UsvController {
    /// Surge inertia with added mass, kg.
    pub fn m11(&self) -> f64 {
        self.m11
    }

    pub fn new(usv: &UsvConfig, gains: UsvControlGains) -> Self {
        let [m11, _, m33] = usv.inertia();
        UsvController {
            gains,
            m11,
            m33,
            separation_m: usv.thruster_separation_m,
        }
    }

    /// Thrust for the setpoint from the current state, saturated to `limits`.
    pub fn command(&self, sp: &UsvSetpoint, st: &UsvState, limits: ThrustLimits) -> ThrustCommand {
        let g = &self.gains;
        let (s, c) = st.yaw_rad.sin_cos();
        let ex = sp.position[0] - st.position.x;
        let ey = sp.position[1] - st.position.y;
        let along = c * ex + s * ey;
        let cross = -s * ex + c * ey;
        let u_cmd = sp.surge_m_s + g.along_track * along;
        let yaw_cmd = sp.yaw_rad + (g.cross_track * cross).atan();
        let half = 0.5 * self.separation_m;
        let x_ff = sp.thrust.port_n + sp.thrust.starboard_n;
        let n_ff = half * (sp.thrust.starboard_n - sp.thrust.port_n);
        let x = x_ff + self.m11 * g.surge * (u_cmd - st.surge_m_s);
        let n = n_ff
            + self.m33
                * (g.heading * wrap_angle(yaw_cmd - st.yaw_rad)
                    + g.yaw_rate * (sp.yaw_rate_rad_s - st.yaw_rate_rad_s));
        allocate(x, n, half, limits)
    }
}

/// Surge force `x` and yaw moment `n` to port/starboard thrust; under
/// saturation the moment is kept first (a boat that cannot turn cannot tow).
pub fn allocate(x: f64, n: f64, half_separation_m: f64, limits: ThrustLimits) -> ThrustCommand {
    let (lo, hi) = (limits.max_reverse_n, limits.max_forward_n);
    let clean = |v: f64| if v.is_finite() { v } else { 0.0 };
    let span = hi - lo;
    // starboard - port
    let diff = clean(n / half_separation_m).clamp(-span, span);
    let mean_lo = lo + 0.5 * diff.abs();
    let mean_hi = hi - 0.5 * diff.abs();
    let mean = clean(0.5 * x).clamp(mean_lo, mean_hi.max(mean_lo));
    ThrustCommand {
        port_n: limits.clamp(mean - 0.5 * diff),
        starboard_n: limits.clamp(mean + 0.5 * diff),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hal::{EnuPoint, EnuVector};

    const LIM: ThrustLimits = ThrustLimits {
        max_forward_n: 242.7,
        max_reverse_n: -100.0,
    };

    #[test]
    fn allocation_keeps_the_moment_under_saturation() {
        let t = allocate(1000.0, 100.0, 1.0, LIM);
        assert!((t.starboard_n - t.port_n - 100.0).abs() < 1e-9, "{t:?}");
        assert!(t.starboard_n <= 242.7 && t.port_n >= -100.0);
        let t = allocate(f64::NAN, f64::INFINITY, 1.0, LIM);
        assert!(t.port_n.is_finite() && t.starboard_n.is_finite());
    }

    #[test]
    fn feedback_turns_towards_the_plan_and_speeds_up_behind_it() {
        let c = UsvController::new(&UsvConfig::default(), UsvControlGains::default());
        let st = UsvState {
            position: EnuPoint::new(0.0, 0.0, 0.0),
            yaw_rad: 0.0,
            surge_m_s: 1.0,
            sway_m_s: 0.0,
            yaw_rate_rad_s: 0.0,
        };
        let sp = UsvSetpoint {
            position: [2.0, 0.0],
            yaw_rad: 0.3,
            surge_m_s: 1.0,
            yaw_rate_rad_s: 0.0,
            thrust: ThrustCommand {
                port_n: 60.0,
                starboard_n: 60.0,
            },
        };
        let t = c.command(&sp, &st, LIM);
        assert!(
            t.starboard_n > t.port_n,
            "left turn needs more starboard thrust: {t:?}"
        );
        assert!(
            t.port_n + t.starboard_n > 120.0,
            "behind the plan: more thrust {t:?}"
        );
    }

    #[test]
    fn plan_sampling_interpolates_and_holds_the_interval_thrust() {
        let w = |t: f64, x: f64, th: f64| UsvWaypoint {
            t_s: t,
            position: EnuPoint::new(x, 0.0, 0.0),
            yaw_rad: 0.0,
            velocity: EnuVector::zero(),
            surge_m_s: x,
            yaw_rate_rad_s: 0.0,
            thrust: ThrustCommand {
                port_n: th,
                starboard_n: th,
            },
        };
        let plan = [w(0.1, 1.0, 10.0), w(0.2, 2.0, 20.0), w(0.4, 4.0, 40.0)];
        let s = sample_plan(&plan, 0.3).expect("sample");
        assert!((s.position[0] - 3.0).abs() < 1e-12);
        assert_eq!(s.thrust.port_n, 40.0);
        assert_eq!(sample_plan(&plan, 0.05).expect("s").thrust.port_n, 10.0);
        assert_eq!(sample_plan(&plan, 9.0).expect("s").position[0], 4.0);
        assert!(sample_plan(&[], 0.1).is_none());
    }
}
