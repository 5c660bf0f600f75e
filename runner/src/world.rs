//! Which world a run meets: the nominal one (the controller's own model,
//! calm), a field world drawn per seed (`sim_backend::field`: the
//! configuration's `[field]`, a harbour by default, or the rough open-water
//! preset), or the nominal one with a single field factor (the sensitivity
//! table).

use config::{Config, FieldConfig};
use sim_backend::field::{self, FieldWorld, FACTORS};

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum WorldKind {
    /// Today's calm world, equal to the controller's model.
    #[default]
    Nominal,
    /// Waves, wind, current, model error, sensor errors, the UAV's
    /// estimate and an off-path start, drawn per seed from `[field]`
    /// (default: a harbour, `FieldConfig::harbour`).
    Field,
    /// The same from `FieldConfig::rough`: open water, plain receivers.
    FieldRough,
    /// The nominal world with one of `field::FACTORS` alone at `u`.
    Only { factor: usize, u: [f64; 3] },
    /// The field world (the rough preset if `rough`) with one of
    /// `field::FACTORS` left out.
    FieldWithout { rough: bool, factor: usize },
}

impl WorldKind {
    pub fn name(&self) -> String {
        match self {
            WorldKind::Nominal => "nominal".into(),
            WorldKind::Field => "field".into(),
            WorldKind::FieldRough => "field-rough".into(),
            WorldKind::Only { factor, u } => format!(
                "{} at {:+.0}",
                FACTORS.get(*factor).map_or("?", |f| f.name),
                u[0]
            ),
            WorldKind::FieldWithout { rough, factor } => format!(
                "{} without {}",
                if *rough { "field-rough" } else { "field" },
                FACTORS.get(*factor).map_or("?", |f| f.name)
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
            WorldKind::Field => field::field_world(cfg, &cfg.field, seed),
            WorldKind::FieldRough => field::field_world(cfg, &FieldConfig::rough(), seed),
            WorldKind::FieldWithout { rough, factor } => {
                let rough_cfg = FieldConfig::rough();
                let f = if *rough { &rough_cfg } else { &cfg.field };
                field::field_world_without(cfg, f, seed, *factor)
            }
            WorldKind::Only { factor, u } => match FACTORS.get(*factor) {
                Some(f) => field::with_factor(cfg, &cfg.field, f, *u),
                None => FieldWorld {
                    cfg: cfg.clone(),
                    start: None,
                },
            },
        }
    }
}
