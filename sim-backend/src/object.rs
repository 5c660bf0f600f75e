//! Hydrostatics and hydrodynamics of the floating sphere.

use config::{ObjectConfig, PhysicsConfig};
use std::f64::consts::PI;

/// Precomputed figures of the sphere.
#[derive(Debug, Clone)]
pub struct ObjectModel {
    pub radius_m: f64,
    pub mass_kg: f64,
    /// Mass plus added mass, kg. The added mass is taken at the resting draft
    /// and held constant: a draft-dependent added mass would need its d/dt
    /// terms, and the draft barely changes while towing.
    pub inertia_kg: f64,
    volume_m3: f64,
    rho: f64,
    g: f64,
    linear_drag: f64,
    quad_drag_half_rho_cd: f64,
    heave_damping: f64,
}

/// Submerged volume of a sphere of radius `r` whose lowest point is `h` deep.
pub fn cap_volume(r: f64, h: f64) -> f64 {
    let h = h.clamp(0.0, 2.0 * r);
    PI * h * h * (3.0 * r - h) / 3.0
}

impl ObjectModel {
    pub fn new(o: &ObjectConfig, p: &PhysicsConfig) -> Self {
        let volume = 4.0 / 3.0 * PI * o.radius_m.powi(3);
        let rest_volume = (o.mass_kg / p.water_density_kg_m3).min(volume);
        ObjectModel {
            radius_m: o.radius_m,
            mass_kg: o.mass_kg,
            inertia_kg: o.mass_kg + o.added_mass_coefficient * p.water_density_kg_m3 * rest_volume,
            volume_m3: volume,
            rho: p.water_density_kg_m3,
            g: p.gravity_m_s2,
            linear_drag: o.linear_drag_n_s_m,
            quad_drag_half_rho_cd: 0.5 * p.water_density_kg_m3 * o.drag_coefficient,
            heave_damping: o.heave_damping_n_s_m,
        }
    }

    /// Depth of the lowest point below the surface for a centre at height `z`.
    pub fn draft_m(&self, z_centre: f64) -> f64 {
        (self.radius_m - z_centre).clamp(0.0, 2.0 * self.radius_m)
    }

    /// The draft at which buoyancy carries the weight (bisection).
    pub fn rest_draft_m(&self) -> f64 {
        let target = self.mass_kg / self.rho;
        let (mut lo, mut hi) = (0.0, 2.0 * self.radius_m);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if cap_volume(self.radius_m, mid) < target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// Gravity, buoyancy and water forces on the sphere, N (ENU), for centre
    /// height `z`, velocity `v` and the water's horizontal velocity `current`.
    pub fn forces(&self, z: f64, v: [f64; 3], current: [f64; 2]) -> [f64; 3] {
        let r = self.radius_m;
        let h = self.draft_m(z);
        let sub = cap_volume(r, h);
        let frac = sub / self.volume_m3;
        let vr = [v[0] - current[0], v[1] - current[1], v[2]];
        // Frontal area of the submerged part (a circular segment) and waterplane area.
        let d = r - h; // centre height above the surface, in [-r, r]
        let frontal = if h <= 0.0 {
            0.0
        } else {
            r * r * (d / r).clamp(-1.0, 1.0).acos() - d * (r * r - d * d).max(0.0).sqrt()
        };
        let waterplane = if h <= 0.0 {
            0.0
        } else {
            PI * (r * r - d * d).max(0.0)
        };
        let speed_h = (vr[0] * vr[0] + vr[1] * vr[1]).sqrt();
        let kq_h = self.quad_drag_half_rho_cd * frontal * speed_h;
        let kq_v = self.quad_drag_half_rho_cd * waterplane.max(frontal) * vr[2].abs();
        let kl = self.linear_drag * frac;
        let heave = if h > 0.0 { self.heave_damping } else { 0.0 };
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
