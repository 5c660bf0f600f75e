//! The field world: a world drawn per seed from `config::FieldConfig`, for
//! the simulator only. The controller keeps the nominal configuration; the
//! world gets this one (its sea, wind and current, its bodies' errors, its
//! sensors' latency and biases, the GNSS UAV estimate) and the run an
//! off-path start.
//!
//! Each way the world departs from the model is one [`Factor`], so the
//! sensitivity of the controller to each alone can be measured
//! ([`with_factor`]) with the same code the full draw uses ([`field_world`]).

use config::{Config, FieldConfig};
use rand::Rng;

use crate::world::rng_for;

/// Where a run starts against its path's start: the object this far off
/// (ENU, m), the boat's heading this far off the path's (rad).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StartOffset {
    pub object_m: [f64; 2],
    pub heading_rad: f64,
}

/// The world's configuration and where the run starts.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldWorld {
    pub cfg: Config,
    pub start: Option<StartOffset>,
}

/// One departure from the model; `u` (three numbers in [-1, 1]) picks where
/// in its range (and, for the environment, which direction).
#[derive(Debug, Clone, Copy)]
pub struct Factor {
    pub name: &'static str,
    /// Factors with the same stream draw the same `u` (the waves travel
    /// with the wind).
    stream: u64,
    /// Its first number is a direction (u * pi).
    pub directional: bool,
    apply: fn(&mut FieldWorld, &FieldConfig, [f64; 3]),
}

fn scale(v: &mut f64, range: f64, u: f64) {
    *v *= 1.0 + range * u;
}

fn heading(u: f64) -> f64 {
    u * std::f64::consts::PI
}

/// Every factor of the field world, in a fixed order.
pub const FACTORS: &[Factor] = &[
    Factor {
        name: "waves",
        stream: 0,
        directional: true,
        apply: |w, f, u| {
            w.cfg.environment.waves = f.waves.clone();
            w.cfg.environment.waves.direction_rad = heading(u[0]);
        },
    },
    Factor {
        name: "wind and gusts",
        stream: 0,
        directional: true,
        apply: |w, f, u| {
            let (s, c) = heading(u[0]).sin_cos();
            w.cfg.environment.wind_m_s = [f.wind_m_s * c, f.wind_m_s * s];
            w.cfg.environment.gust_std_m_s = f.gust_std_m_s;
        },
    },
    Factor {
        name: "current",
        stream: 1,
        directional: true,
        apply: |w, f, u| {
            let (s, c) = heading(u[0]).sin_cos();
            w.cfg.environment.current_m_s = [f.current_m_s * c, f.current_m_s * s];
        },
    },
    Factor {
        name: "object mass",
        stream: 2,
        directional: false,
        apply: |w, f, u| scale(&mut w.cfg.object.mass_kg, f.model_error.object_mass, u[0]),
    },
    Factor {
        name: "object drag",
        stream: 3,
        directional: false,
        apply: |w, f, u| {
            let o = &mut w.cfg.object;
            scale(&mut o.drag_coefficient, f.model_error.object_drag, u[0]);
            scale(&mut o.linear_drag_n_s_m, f.model_error.object_drag, u[0]);
        },
    },
    Factor {
        name: "boat mass",
        stream: 4,
        directional: false,
        apply: |w, f, u| scale(&mut w.cfg.usv.mass_kg, f.model_error.usv_mass, u[0]),
    },
    Factor {
        name: "boat inertia",
        stream: 5,
        directional: false,
        apply: |w, f, u| {
            scale(
                &mut w.cfg.usv.yaw_inertia_kg_m2,
                f.model_error.usv_inertia,
                u[0],
            );
        },
    },
    Factor {
        name: "boat damping",
        stream: 6,
        directional: false,
        apply: |w, f, u| {
            let b = &mut w.cfg.usv;
            for d in [
                &mut b.damping_surge_linear,
                &mut b.damping_surge_quadratic,
                &mut b.damping_sway_linear,
                &mut b.damping_sway_quadratic,
                &mut b.damping_yaw_linear,
                &mut b.damping_yaw_quadratic,
            ] {
                scale(d, f.model_error.usv_damping, u[0]);
            }
        },
    },
    Factor {
        name: "thrust gain",
        stream: 7,
        directional: false,
        apply: |w, f, u| {
            for g in &mut w.cfg.sim.thrust_gain {
                scale(g, f.model_error.thrust_gain, u[0]);
            }
        },
    },
    Factor {
        name: "thrust imbalance",
        stream: 8,
        directional: false,
        apply: |w, f, u| {
            let g = &mut w.cfg.sim.thrust_gain;
            scale(&mut g[0], f.model_error.thrust_imbalance, u[0]);
            scale(&mut g[1], f.model_error.thrust_imbalance, -u[0]);
        },
    },
    Factor {
        name: "boat tether length",
        stream: 9,
        directional: false,
        apply: |w, f, u| w.cfg.tethers.usv.length_m += f.model_error.tether_length_m * u[0],
    },
    Factor {
        name: "UAV tether length",
        stream: 10,
        directional: false,
        apply: |w, f, u| w.cfg.tethers.uav.length_m += f.model_error.tether_length_m * u[0],
    },
    Factor {
        name: "tether attachment",
        stream: 11,
        directional: false,
        apply: |w, f, u| w.cfg.usv.tether_attach_x_m += f.model_error.attachment_m * u[0],
    },
    Factor {
        name: "UAV mass",
        stream: 12,
        directional: false,
        apply: |w, f, u| scale(&mut w.cfg.uav.mass_kg, f.model_error.uav_mass, u[0]),
    },
    Factor {
        name: "UAV thrust",
        stream: 13,
        directional: false,
        apply: |w, f, u| scale(&mut w.cfg.uav.max_thrust_n, f.model_error.uav_thrust, u[0]),
    },
    Factor {
        name: "sensor latency",
        stream: 14,
        directional: false,
        apply: |w, f, u| {
            let [lo, hi] = f.sensor_error.latency_s;
            let s = &mut w.cfg.sensors;
            s.gnss.latency_s = lo + 0.5 * (u[0] + 1.0) * (hi - lo);
            s.tracker.latency_s = lo + 0.5 * (u[1] + 1.0) * (hi - lo);
        },
    },
    Factor {
        name: "IMU biases",
        stream: 15,
        directional: false,
        apply: |w, f, u| {
            let i = &mut w.cfg.sensors.imu;
            i.gyro_bias_rad_s = f.sensor_error.gyro_bias_rad_s * u[0];
            i.heading_bias_rad = f.sensor_error.heading_bias_rad * u[1];
        },
    },
    Factor {
        name: "GNSS lever arm",
        stream: 16,
        directional: false,
        apply: |w, f, u| {
            let a = &mut w.cfg.sensors.gnss.antenna_m;
            a[0] += f.sensor_error.antenna_error_m * u[0];
            a[1] += f.sensor_error.antenna_error_m * u[1];
        },
    },
    Factor {
        name: "UAV estimate (GNSS)",
        stream: 17,
        directional: false,
        apply: |w, f, _| w.cfg.sensors.uav_estimate = f.uav_estimate.clone(),
    },
    Factor {
        name: "sensor noise",
        stream: 19,
        directional: false,
        apply: |w, f, _| {
            let (g, s) = (&mut w.cfg.sensors.gnss, &f.sensors);
            [g.horizontal_std_m, g.vertical_std_m] = s.gnss_std_m;
            let t = &mut w.cfg.sensors.tracker;
            t.position_std_m = s.tracker_std_m;
            t.velocity_std_m_s = s.tracker_velocity_std_m_s;
        },
    },
    Factor {
        name: "off-path start",
        stream: 18,
        directional: true,
        apply: |w, f, u| {
            let [lo, hi] = f.start.object_offset_m;
            let d = lo + 0.5 * (u[1] + 1.0) * (hi - lo);
            let (s, c) = heading(u[0]).sin_cos();
            w.start = Some(StartOffset {
                object_m: [d * c, d * s],
                heading_rad: f.start.heading_offset_rad * u[2],
            });
        },
    },
];

/// The three numbers a factor draws for `seed`.
fn draw(seed: u64, stream: u64) -> [f64; 3] {
    let mut r = rng_for(seed, 100 + stream);
    [(); 3].map(|()| r.random_range(-1.0..=1.0))
}

/// The field world `field` for `seed`: every factor drawn.
pub fn field_world(nominal: &Config, field: &FieldConfig, seed: u64) -> FieldWorld {
    let mut w = FieldWorld {
        cfg: nominal.clone(),
        start: None,
    };
    for f in FACTORS {
        (f.apply)(&mut w, field, draw(seed, f.stream));
    }
    w
}

/// The field world `field` for `seed` with `FACTORS[skip]` left nominal;
/// the others drawn as [`field_world`] draws them.
pub fn field_world_without(
    nominal: &Config,
    field: &FieldConfig,
    seed: u64,
    skip: usize,
) -> FieldWorld {
    let mut w = FieldWorld {
        cfg: nominal.clone(),
        start: None,
    };
    for (_, f) in FACTORS.iter().enumerate().filter(|(i, _)| *i != skip) {
        (f.apply)(&mut w, field, draw(seed, f.stream));
    }
    w
}

/// The nominal world with one factor of `field` alone at `u`.
pub fn with_factor(
    nominal: &Config,
    field: &FieldConfig,
    factor: &Factor,
    u: [f64; 3],
) -> FieldWorld {
    let mut w = FieldWorld {
        cfg: nominal.clone(),
        start: None,
    };
    (factor.apply)(&mut w, field, u);
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_draw_is_a_valid_world_within_its_ranges() {
        let nominal = Config::default();
        let rough = FieldConfig::rough();
        for seed in 0..200 {
            let w = field_world(&nominal, &rough, seed);
            assert_eq!(w.cfg.validate(), Ok(()), "seed {seed}");
            let m = w.cfg.object.mass_kg / nominal.object.mass_kg;
            assert!((0.8..=1.2).contains(&m), "{m}");
            let l = w.cfg.tethers.usv.length_m - nominal.tethers.usv.length_m;
            assert!(l.abs() <= 0.05 + 1e-12, "{l}");
            let g = w.cfg.sim.thrust_gain;
            assert!(g.iter().all(|g| (0.85..=1.16).contains(g)), "{g:?}");
            let lat = w.cfg.sensors.gnss.latency_s;
            assert!((0.1..=0.2).contains(&lat), "{lat}");
            let s = w.start.expect("an off-path start");
            let d = s.object_m[0].hypot(s.object_m[1]);
            assert!((2.0..=4.0 + 1e-9).contains(&d), "{d}");
            // The waves travel with the wind.
            let wind = w.cfg.environment.wind_m_s;
            let dir = w.cfg.environment.waves.direction_rad;
            assert!((wind[1].atan2(wind[0]) - dir).sin().abs() < 1e-9);
        }
        // Seeds differ; the same seed draws the same world.
        assert_ne!(
            field_world(&nominal, &rough, 1),
            field_world(&nominal, &rough, 2)
        );
        assert_eq!(
            field_world(&nominal, &rough, 3),
            field_world(&nominal, &rough, 3)
        );
        for seed in 0..50 {
            let w = field_world(&nominal, &nominal.field, seed);
            assert_eq!(w.cfg.validate(), Ok(()), "harbour, seed {seed}");
        }
    }

    #[test]
    fn one_factor_alone_changes_only_its_part() {
        let nominal = Config::default();
        let mass = FACTORS
            .iter()
            .find(|f| f.name == "boat mass")
            .expect("listed");
        let w = with_factor(&nominal, &nominal.field, mass, [1.0; 3]);
        let mut back = w.cfg.clone();
        back.usv.mass_kg = nominal.usv.mass_kg;
        assert_eq!(back, nominal);
        assert!((w.cfg.usv.mass_kg - 216.0).abs() < 1e-9);
        assert!(w.start.is_none());
    }
}
