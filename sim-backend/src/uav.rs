//! The multirotor: a point mass with a bounded, lagging thrust vector, flown
//! by a PX4-like cascade (position P -> velocity PI -> thrust vector with
//! tilt and thrust limits, vertical thrust first, anti-windup).

use config::UavConfig;
use hal::{EnuPoint, EnuVector, UavSetpoint};

/// What the cascade is asked to track, axis by axis (world ENU). An axis
/// without a position is flown on its velocity, one without either on its
/// acceleration alone, as PX4 does with SET_POSITION_TARGET_LOCAL_NED's
/// type mask.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    pub position: [Option<f64>; 3],
    pub velocity: [Option<f64>; 3],
    pub acceleration: [Option<f64>; 3],
    /// Heading to turn to, rad ENU; `None` keeps the current one.
    pub yaw_rad: Option<f64>,
}

impl Target {
    pub fn hold_at(p: [f64; 3]) -> Self {
        Target {
            position: p.map(Some),
            velocity: [Some(0.0); 3],
            acceleration: [Some(0.0); 3],
            yaw_rad: None,
        }
    }

    pub fn from_setpoint(sp: &UavSetpoint) -> Self {
        let v = sp.velocity.unwrap_or_else(EnuVector::zero);
        let a = sp.acceleration.unwrap_or_else(EnuVector::zero);
        Target {
            position: sp.position.to_array().map(Some),
            velocity: v.to_array().map(Some),
            acceleration: a.to_array().map(Some),
            yaw_rad: sp.yaw_rad,
        }
    }

    /// Every given value finite (a non-finite one is refused, as PX4 does).
    pub fn is_finite(&self) -> bool {
        let ok = |a: &[Option<f64>; 3]| a.iter().flatten().all(|v| v.is_finite());
        ok(&self.position)
            && ok(&self.velocity)
            && ok(&self.acceleration)
            && self.yaw_rad.is_none_or(f64::is_finite)
    }

    /// The position target, with `fallback` on the axes that have none.
    pub fn position_or(&self, fallback: [f64; 3]) -> EnuPoint {
        let p = &self.position;
        EnuPoint::new(
            p[0].unwrap_or(fallback[0]),
            p[1].unwrap_or(fallback[1]),
            p[2].unwrap_or(fallback[2]),
        )
    }
}

/// PX4-like flight controller state.
#[derive(Debug, Clone)]
pub struct Px4Like {
    pub armed: bool,
    pub target: Target,
    integral: [f64; 3],
    /// Thrust demand, N, world ENU, held between controller updates.
    pub demand_n: [f64; 3],
    /// Heading, rad ENU (turned at once: the team does not model yaw).
    pub yaw_rad: f64,
}

impl Px4Like {
    pub fn new(hold_at: [f64; 3], hover_n: f64) -> Self {
        Px4Like {
            armed: true,
            target: Target::hold_at(hold_at),
            integral: [0.0; 3],
            demand_n: [0.0, 0.0, hover_n],
            yaw_rad: 0.0,
        }
    }

    /// One controller update; sets `demand_n`.
    pub fn update(&mut self, cfg: &UavConfig, g: f64, p: [f64; 3], v: [f64; 3], dt: f64) {
        if !self.armed {
            self.demand_n = [0.0; 3];
            return;
        }
        let k = &cfg.controller;
        let t = self.target;
        if let Some(y) = t.yaw_rad {
            self.yaw_rad = y;
        }
        // Position loop -> velocity demand, limited as PX4 does. An axis
        // with neither position nor velocity keeps its own velocity (no
        // velocity feedback: acceleration control).
        let kp = [k.position_gain_xy, k.position_gain_xy, k.position_gain_z];
        let mut vs = [0.0; 3];
        for i in 0..3 {
            let vff = t.velocity[i].unwrap_or(0.0);
            vs[i] = match (t.position[i], t.velocity[i]) {
                (Some(ps), _) => vff + kp[i] * (ps - p[i]),
                (None, Some(vv)) => vv,
                (None, None) => v[i],
            };
        }
        let vh = vs[0].hypot(vs[1]);
        if vh > k.max_speed_xy_m_s {
            let s = k.max_speed_xy_m_s / vh;
            vs[0] *= s;
            vs[1] *= s;
        }
        vs[2] = vs[2].clamp(-k.max_descent_m_s, k.max_climb_m_s);
        // Velocity loop -> acceleration demand.
        let gains = [k.velocity_gain_xy, k.velocity_gain_xy, k.velocity_gain_z];
        let igains = [
            k.velocity_integral_xy,
            k.velocity_integral_xy,
            k.velocity_integral_z,
        ];
        let err = [vs[0] - v[0], vs[1] - v[1], vs[2] - v[2]];
        let m = cfg.mass_kg;
        let mut f = [0.0; 3];
        for i in 0..3 {
            let a = t.acceleration[i].unwrap_or(0.0) + gains[i] * err[i] + self.integral[i];
            f[i] = m * a;
        }
        f[2] += m * g;
        // Limits: vertical thrust first, then what is left for tilt.
        let f_max = cfg.max_thrust_n;
        let f_min = k.min_thrust_fraction * f_max;
        let fz = f[2].clamp(f_min, f_max);
        let h_max = (fz * k.max_tilt_rad.tan()).min((f_max * f_max - fz * fz).max(0.0).sqrt());
        let fh = f[0].hypot(f[1]);
        let saturated_z = (fz - f[2]).abs() > 1e-9;
        let saturated_h = fh > h_max;
        if saturated_h {
            let s = h_max / fh;
            f[0] *= s;
            f[1] *= s;
        }
        f[2] = fz;
        // Integrate only while the output is not saturated in that direction.
        for i in 0..3 {
            let sat = if i == 2 { saturated_z } else { saturated_h };
            let winds_up = sat && err[i] * self.integral[i].signum() >= 0.0;
            if !winds_up {
                self.integral[i] += igains[i] * err[i] * dt;
            }
        }
        self.demand_n = f;
    }
}

/// Acceleration of the UAV, m/s^2, for its thrust and the forces on it.
pub fn uav_acceleration(
    cfg: &UavConfig,
    g: f64,
    v: [f64; 3],
    thrust_n: [f64; 3],
    wind: [f64; 2],
    tether_n: [f64; 3],
) -> [f64; 3] {
    let vr = [v[0] - wind[0], v[1] - wind[1], v[2]];
    let speed = (vr[0] * vr[0] + vr[1] * vr[1] + vr[2] * vr[2]).sqrt();
    let kd = cfg.drag_linear_n_s_m + cfg.drag_quadratic_n_s2_m2 * speed;
    let m = cfg.mass_kg;
    [
        (thrust_n[0] - kd * vr[0] + tether_n[0]) / m,
        (thrust_n[1] - kd * vr[1] + tether_n[1]) / m,
        (thrust_n[2] - kd * vr[2] + tether_n[2]) / m - g,
    ]
}
