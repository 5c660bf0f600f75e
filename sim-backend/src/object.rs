//! Hydrostatics and hydrodynamics of the floating sphere.

use config::{ObjectConfig, PhysicsConfig};
use std::f64::consts::PI;

/// The sphere in the world: its laws are `config::ObjectConfig`'s.
#[derive(Debug, Clone)]
pub struct ObjectModel {
    pub radius_m: f64,
    pub mass_kg: f64,
    /// Mass plus added mass, kg. The added mass is taken at the resting draft
    /// and held constant: a draft-dependent added mass would need its d/dt
    /// terms, and the draft barely changes while towing.
    pub inertia_kg: f64,
    cfg: ObjectConfig,
    physics: PhysicsConfig,
    volume_m3: f64,
    rho: f64,
    g: f64,
    quad_drag_half_rho_cd: f64,
}

impl ObjectModel {
    pub fn new(o: &ObjectConfig, p: &PhysicsConfig) -> Self {
        ObjectModel {
            radius_m: o.radius_m,
            mass_kg: o.mass_kg,
            inertia_kg: o.inertia_kg(p),
            cfg: o.clone(),
            physics: p.clone(),
            volume_m3: o.volume_m3(),
            rho: p.water_density_kg_m3,
            g: p.gravity_m_s2,
            quad_drag_half_rho_cd: 0.5 * p.water_density_kg_m3 * o.drag_coefficient,
        }
    }

    /// The draft at which buoyancy carries the weight.
    pub fn rest_draft_m(&self) -> f64 {
        self.cfg.rest_draft_m(&self.physics)
    }

    /// Depth of the lowest point below the surface for a centre at height `z`.
    pub fn draft_m(&self, z_centre: f64) -> f64 {
        (self.radius_m - z_centre).clamp(0.0, 2.0 * self.radius_m)
    }

    /// Gravity, buoyancy and water forces on the sphere, N (ENU), for centre
    /// height `z`, velocity `v` and the water's horizontal velocity `current`.
    pub fn forces(&self, z: f64, v: [f64; 3], current: [f64; 2]) -> [f64; 3] {
        let h = self.draft_m(z);
        let sub = self.cfg.cap_volume_m3(h);
        let frac = sub / self.volume_m3;
        let vr = [v[0] - current[0], v[1] - current[1], v[2]];
        let (frontal, waterplane) = self.cfg.areas_m2(h);
        let speed_h = (vr[0] * vr[0] + vr[1] * vr[1]).sqrt();
        let kq_h = self.quad_drag_half_rho_cd * frontal * speed_h;
        let kq_v = self.quad_drag_half_rho_cd * waterplane.max(frontal) * vr[2].abs();
        let kl = self.cfg.linear_drag_n_s_m * frac;
        let heave = if h > 0.0 {
            self.cfg.heave_damping_n_s_m
        } else {
            0.0
        };
        [
            -(kl + kq_h) * vr[0],
            -(kl + kq_h) * vr[1],
            -(kl + kq_v + heave) * vr[2] + self.rho * self.g * sub - self.mass_kg * self.g,
        ]
    }

    /// Potential energy of gravity and buoyancy for centre height `z`, J
    /// (zero at the surface-touching height z = r).
    pub fn potential_j(&self, z: f64) -> f64 {
        let r = self.radius_m;
        let h = r - z;
        let buoyancy = if h <= 0.0 {
            0.0
        } else if h <= 2.0 * r {
            PI * (r * h.powi(3) / 3.0 - h.powi(4) / 12.0)
        } else {
            PI * (r * (2.0 * r).powi(3) / 3.0 - (2.0 * r).powi(4) / 12.0)
                + self.volume_m3 * (h - 2.0 * r)
        };
        self.mass_kg * self.g * z + self.rho * self.g * buoyancy
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_sphere_floats_about_85_mm_deep() {
        let m = ObjectModel::new(&ObjectConfig::default(), &PhysicsConfig::default());
        let h = m.rest_draft_m();
        assert!((h - 0.085).abs() < 0.002, "{h}");
        // At that draft the vertical force vanishes.
        let z = m.radius_m - h;
        assert!(m.forces(z, [0.0; 3], [0.0; 2])[2].abs() < 1e-6);
    }

    #[test]
    fn potential_is_the_integral_of_the_force() {
        let m = ObjectModel::new(&ObjectConfig::default(), &PhysicsConfig::default());
        for z in [-0.4, -0.1, 0.0, 0.1, 0.2, 0.3] {
            let dz = 1e-6;
            let f = -(m.potential_j(z + dz) - m.potential_j(z - dz)) / (2.0 * dz);
            let direct = m.forces(z, [0.0; 3], [0.0; 2])[2];
            assert!((f - direct).abs() < 1e-4, "z {z}: {f} vs {direct}");
        }
    }

    #[test]
    fn drag_opposes_motion_relative_to_the_water() {
        let m = ObjectModel::new(&ObjectConfig::default(), &PhysicsConfig::default());
        let z = m.radius_m - m.rest_draft_m();
        let f = m.forces(z, [1.0, 0.0, 0.0], [0.0; 2]);
        assert!(f[0] < 0.0);
        // Moving with the current: no horizontal drag.
        let f = m.forces(z, [0.5, 0.2, 0.0], [0.5, 0.2]);
        assert!(f[0].abs() < 1e-12 && f[1].abs() < 1e-12);
    }
}
