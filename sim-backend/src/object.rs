//! Hydrostatics and hydrodynamics of the floating sphere.

use config::{ObjectConfig, PhysicsConfig};
use std::f64::consts::PI;

/// What the sphere floats in: the water's velocity (current and orbital
/// motion), the surface's height there, and the wind, ENU.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Surroundings {
    pub water_m_s: [f64; 3],
    pub surface_m: f64,
    pub wind_m_s: [f64; 2],
}

impl Surroundings {
    /// Calm water moving at `current`, no wind.
    pub fn current(current: [f64; 2]) -> Self {
        Surroundings {
            water_m_s: [current[0], current[1], 0.0],
            ..Surroundings::default()
        }
    }
}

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
    rho_air: f64,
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
            rho_air: p.air_density_kg_m3,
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

    /// Gravity, buoyancy, water and air forces on the sphere, N (ENU), for
    /// centre height `z` and velocity `v` in its surroundings `s`.
    pub fn forces(&self, z: f64, v: [f64; 3], s: &Surroundings) -> [f64; 3] {
        let h = self.draft_m(z - s.surface_m);
        let sub = self.cfg.cap_volume_m3(h);
        let frac = sub / self.volume_m3;
        let w = s.water_m_s;
        let vr = [v[0] - w[0], v[1] - w[1], v[2] - w[2]];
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
        let air = self.air_drag(h, v, s.wind_m_s);
        [
            -(kl + kq_h) * vr[0] + air[0],
            -(kl + kq_h) * vr[1] + air[1],
            -(kl + kq_v + heave) * vr[2] + self.rho * self.g * sub - self.mass_kg * self.g,
        ]
    }

    /// The wind's drag on the part above the water (draft `h`), N.
    fn air_drag(&self, h: f64, v: [f64; 3], wind: [f64; 2]) -> [f64; 2] {
        let r = self.radius_m;
        let above = PI * r * r - self.cfg.areas_m2(h).0;
        let wr = [wind[0] - v[0], wind[1] - v[1]];
        let k = 0.5 * self.rho_air * self.cfg.air_drag_coefficient * above * wr[0].hypot(wr[1]);
        [k * wr[0], k * wr[1]]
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
        assert!(m.forces(z, [0.0; 3], &Surroundings::default())[2].abs() < 1e-6);
    }

    #[test]
    fn potential_is_the_integral_of_the_force() {
        let m = ObjectModel::new(&ObjectConfig::default(), &PhysicsConfig::default());
        for z in [-0.4, -0.1, 0.0, 0.1, 0.2, 0.3] {
            let dz = 1e-6;
            let f = -(m.potential_j(z + dz) - m.potential_j(z - dz)) / (2.0 * dz);
            let direct = m.forces(z, [0.0; 3], &Surroundings::default())[2];
            assert!((f - direct).abs() < 1e-4, "z {z}: {f} vs {direct}");
        }
    }

    #[test]
    fn drag_opposes_motion_relative_to_the_water() {
        let m = ObjectModel::new(&ObjectConfig::default(), &PhysicsConfig::default());
        let z = m.radius_m - m.rest_draft_m();
        let f = m.forces(z, [1.0, 0.0, 0.0], &Surroundings::default());
        assert!(f[0] < 0.0);
        // Moving with the current: no horizontal drag.
        let drifting = Surroundings {
            wind_m_s: [0.5, 0.2],
            ..Surroundings::current([0.5, 0.2])
        };
        let f = m.forces(z, [0.5, 0.2, 0.0], &drifting);
        assert!(f[0].abs() < 1e-12 && f[1].abs() < 1e-12);
    }

    #[test]
    fn the_sphere_rides_the_surface_and_the_wind_pushes_it() {
        let m = ObjectModel::new(&ObjectConfig::default(), &PhysicsConfig::default());
        let z = m.radius_m - m.rest_draft_m();
        // A crest 0.2 m high under the sphere: the same draft 0.2 m higher.
        let crest = Surroundings {
            surface_m: 0.2,
            ..Surroundings::default()
        };
        assert!(m.forces(z + 0.2, [0.0; 3], &crest)[2].abs() < 1e-6);
        assert!(m.forces(z, [0.0; 3], &crest)[2] > 100.0);
        let windy = Surroundings {
            wind_m_s: [5.0, 0.0],
            ..Surroundings::default()
        };
        let f = m.forces(z, [0.0; 3], &windy);
        // 0.5 * 1.225 * 0.47 * ~0.16 m^2 * 25: about 1.1 N downwind.
        assert!(f[0] > 0.8 && f[0] < 1.5 && f[1].abs() < 1e-12, "{f:?}");
    }
}
