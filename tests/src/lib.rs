//! Helpers shared by the scenario tests in `tests/tests/`.

// Real-time tests wait on the host's clock.
#![allow(clippy::disallowed_methods)]
// Test support: failing loudly is the point.
#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)]

pub mod ros;

use config::Config;
use hal::EnuPoint;
use sim_backend::{InitialState, Presence, UsvPose, World};

/// A world with only the listed bodies and a calm environment.
pub fn world(cfg: &Config, presence: Presence, init: &InitialState) -> World {
    match World::new(cfg, presence, init) {
        Ok(w) => w,
        Err(e) => panic!("world: {e}"),
    }
}

/// One of the repository's `configs/` files, read and validated.
pub fn repo_config(name: &str) -> Config {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../configs")
        .join(name);
    match Config::load(&path) {
        Ok(c) => c,
        Err(e) => panic!("{}: {e}", path.display()),
    }
}

/// Bodies at the origin, the boat heading east.
pub fn at_origin() -> InitialState {
    InitialState {
        object_position: EnuPoint::new(0.0, 0.0, 0.0),
        object_at_rest_draft: true,
        usv: UsvPose::default(),
        uav_position: EnuPoint::new(-4.0, 0.0, 3.0),
    }
}
