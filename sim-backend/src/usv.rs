//! Fossen's 3-DOF surface vessel with the WAM-V figures of VRX.
//!
//! Body frame FLU, yaw from east counter-clockwise. Unlike VRX's plugin (which
//! computes a Coriolis matrix and never applies it) the rigid-body and
//! added-mass Coriolis terms are applied: without them a turning hull in body
//! coordinates gains or loses energy it should not.

use config::UsvConfig;

/// Planar pose and body velocity.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UsvPose {
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
    /// Surge, m/s.
    pub u_m_s: f64,
    /// Sway, m/s.
    pub v_m_s: f64,
    /// Yaw rate, rad/s.
    pub r_rad_s: f64,
}

#[derive(Debug, Clone)]
pub struct UsvModel {
    m11: f64,
    m22: f64,
    m33: f64,
    cfg: UsvConfig,
}

/// What acts on the hull besides its thrusters.
#[derive(Debug, Clone, Copy, Default)]
pub struct UsvLoads {
    /// Force at the tether attachment, N, world ENU (horizontal part used).
    pub tether_world: [f64; 2],
    /// Water current, m/s, world.
    pub current_world: [f64; 2],
    /// Wind, m/s, world.
    pub wind_world: [f64; 2],
    /// The waves' orbital acceleration, m/s^2, world: the Froude-Krylov
    /// and added-mass force (M a) of the long-wave limit.
    pub water_accel_world: [f64; 2],
    /// Any other force on the hull's centre, N, world (the waves' mean drift).
    pub force_world: [f64; 2],
}

impl UsvModel {
    pub fn new(cfg: &UsvConfig) -> Self {
        let [m11, m22, m33] = cfg.inertia();
        UsvModel {
            m11,
            m22,
            m33,
            cfg: cfg.clone(),
        }
    }

    pub fn config(&self) -> &UsvConfig {
        &self.cfg
    }

    /// Attachment point of the tether in the world, and its velocity.
    pub fn attachment(&self, s: &UsvPose) -> ([f64; 3], [f64; 3]) {
        self.attachment_with(s, s.yaw_rad.sin_cos())
    }

    /// As [`UsvModel::attachment`], with (sin, cos) of the yaw already computed.
    pub fn attachment_with(&self, s: &UsvPose, (sn, cs): (f64, f64)) -> ([f64; 3], [f64; 3]) {
        let ax = self.cfg.tether_attach_x_m;
        let rx = cs * ax;
        let ry = sn * ax;
        let vx = cs * s.u_m_s - sn * s.v_m_s - s.r_rad_s * ry;
        let vy = sn * s.u_m_s + cs * s.v_m_s + s.r_rad_s * rx;
        (
            [s.x_m + rx, s.y_m + ry, self.cfg.tether_attach_z_m],
            [vx, vy, 0.0],
        )
    }

    /// Time derivative of the pose for port and starboard thrust (N).
    pub fn derivative(
        &self,
        s: &UsvPose,
        port_n: f64,
        starboard_n: f64,
        loads: &UsvLoads,
    ) -> UsvPose {
        self.derivative_with(s, s.yaw_rad.sin_cos(), port_n, starboard_n, loads)
    }

    /// As [`UsvModel::derivative`], with (sin, cos) of the yaw already computed.
    pub fn derivative_with(
        &self,
        s: &UsvPose,
        (sn, cs): (f64, f64),
        port_n: f64,
        starboard_n: f64,
        loads: &UsvLoads,
    ) -> UsvPose {
        let c = &self.cfg;
        // World vectors into the body frame: R^T.
        let to_body = |w: [f64; 2]| [cs * w[0] + sn * w[1], -sn * w[0] + cs * w[1]];
        let cur = to_body(loads.current_world);
        let ur = s.u_m_s - cur[0];
        let vr = s.v_m_s - cur[1];
        let r = s.r_rad_s;

        let [d_u, d_v, d_r] = c.damping([ur, vr, r]);

        let half = 0.5 * c.thruster_separation_m;
        // Port sits at +y (FLU): its forward push turns the bow to starboard.
        let mut x = port_n + starboard_n;
        let mut y = 0.0;
        let mut n = half * (starboard_n - port_n);

        let ft = to_body(loads.tether_world);
        x += ft[0];
        y += ft[1];
        n += c.tether_attach_x_m * ft[1];

        let aw = to_body(loads.water_accel_world);
        let fw = to_body(loads.force_world);
        x += self.m11 * aw[0] + fw[0];
        y += self.m22 * aw[1] + fw[1];

        let w = to_body(loads.wind_world);
        let wr = [w[0] - s.u_m_s, w[1] - s.v_m_s];
        let k = c.wind_coefficients;
        x += k[0] * wr[0] * wr[0].abs();
        y += k[1] * wr[1] * wr[1].abs();
        n += -2.0 * k[2] * wr[0] * wr[1];

        // Rigid-body plus added-mass Coriolis (Fossen 2011, eq. 6.43 with
        // diagonal inertia, taken on the absolute velocity).
        let du = (x + self.m22 * s.v_m_s * r - d_u * ur) / self.m11;
        let dv = (y - self.m11 * s.u_m_s * r - d_v * vr) / self.m22;
        let dr = (n + (self.m11 - self.m22) * s.u_m_s * s.v_m_s - d_r * r) / self.m33;

        UsvPose {
            x_m: cs * s.u_m_s - sn * s.v_m_s,
            y_m: sn * s.u_m_s + cs * s.v_m_s,
            yaw_rad: r,
            u_m_s: du,
            v_m_s: dv,
            r_rad_s: dr,
        }
    }

    /// Kinetic energy, J.
    pub fn kinetic_energy_j(&self, s: &UsvPose) -> f64 {
        0.5 * (self.m11 * s.u_m_s.powi(2)
            + self.m22 * s.v_m_s.powi(2)
            + self.m33 * s.r_rad_s.powi(2))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_thrust_accelerates_straight_and_unequal_turns() {
        let m = UsvModel::new(&UsvConfig::default());
        let s = UsvPose::default();
        let d = m.derivative(&s, 100.0, 100.0, &UsvLoads::default());
        assert!((d.u_m_s - 200.0 / 180.0).abs() < 1e-12);
        assert_eq!(d.r_rad_s, 0.0);
        // More thrust on starboard pushes the bow to port: counter-clockwise, r > 0.
        let d = m.derivative(&s, 0.0, 100.0, &UsvLoads::default());
        assert!(d.r_rad_s > 0.0);
        assert!((d.r_rad_s - 100.0 * 1.027135 / 446.0).abs() < 1e-6);
    }
}
