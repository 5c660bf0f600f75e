//! Which world a run meets: the nominal one (the controller's own model,
//! calm) or the field world drawn per seed (`sim_backend::field`), or the
//! nominal one with a single field factor (the sensitivity table).

use config::Config;
use sim_backend::field::{self, FieldWorld, FACTORS};

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum WorldKind {
    /// Today's calm world, equal to the controller's model.
    #[default]
    Nominal,
    /// Waves, wind, current, model error, sensor errors, the GNSS UAV
    /// estimate and an off-path start, drawn per seed.
    Field,
    /// The nominal world with one of `field::FACTORS` alone at `u`.
    Only { factor: usize, u: [f64; 3] },
}

impl WorldKind {
    pub fn name(&self) -> String {
        match self {
            WorldKind::Nominal => "nominal".into(),
            WorldKind::Field => "field".into(),
            WorldKind::Only { factor, u } => format!(
                "{} at {:+.0}",
                FACTORS.get(*factor).map_or("?", |f| f.name),
                u[0]
            ),
        }
    }

    /// The world's configuration for `seed` (`cfg` is the controller's).
    pub fn draw(&self, cfg: &Config, seed: u64) -> FieldWorld {
        match self {
            WorldKind::Nominal => FieldWorld {
                cfg: cfg.clone(),
                start: None,
            },
            WorldKind::Field => field::field_world(cfg, seed),
            WorldKind::Only { factor, u } => match FACTORS.get(*factor) {
                Some(f) => field::with_factor(cfg, f, *u),
                None => FieldWorld {
                    cfg: cfg.clone(),
                    start: None,
                },
            },
        }
    }
}
