//! Typed configuration of the team, loaded from TOML.
//!
//! Every default comes from `shared/reference/vehicle-parameters.md` (or the
//! paper) and its doc comment names the source; figures marked *assumed* are
//! ours, chosen where no source gives one. [`Config::load`] rejects unknown
//! keys and out-of-range values with an error naming the file, the field and
//! what is allowed.

mod check;
mod estimation;
mod field;
mod link;
mod mpc;
mod thrust_curve;
mod vehicles;
mod world;

use std::path::Path;

use serde::{Deserialize, Serialize};

pub use check::{Checker, FieldProblem};
pub use estimation::EstimationConfig;
pub use field::{
    fetch_limited_sea, turbulence_intensity, FieldConfig, FieldSensorsConfig, ModelErrorConfig,
    SensorErrorConfig, StartConfig,
};
pub use link::{BadLinkUrl, LinkUrl, Px4ParamPolicy, ReleaseAction, UavLinkConfig};
pub use mpc::{
    BoatStation, CaptureConfig, MpcConfig, PredictionModel, QpSolver, StateWeights, UsvOnlyConfig,
    MAX_LOS_LOOKAHEAD_M, MAX_TENSION_FLOOR_N,
};
pub use thrust_curve::{Logistic, ThrustCurve};
pub use vehicles::{
    AutopilotConfig, HullDamping, ObjectConfig, ReelConfig, TetherConfig, TethersConfig, UavConfig,
    UavControllerConfig, UsvConfig,
};
pub use world::{
    DatumConfig, EnvironmentConfig, GnssConfig, ImuConfig, PhysicsConfig, SensorsConfig, SimConfig,
    TrackerConfig, UavEstimateConfig, WaveConfig, WaveSpectrum,
};

/// The whole configuration. Every section and field may be left out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub physics: PhysicsConfig,
    pub object: ObjectConfig,
    pub usv: UsvConfig,
    pub uav: UavConfig,
    pub tethers: TethersConfig,
    pub environment: EnvironmentConfig,
    pub sensors: SensorsConfig,
    /// What the estimators take of the sensors' stamps.
    pub estimation: EstimationConfig,
    pub sim: SimConfig,
    pub mpc: MpcConfig,
    pub uav_link: UavLinkConfig,
    /// The field world (`--world field`; default: a harbour,
    /// `FieldConfig::harbour`): the simulator's alone. `--world
    /// field-rough` is the fixed preset `FieldConfig::rough`.
    pub field: FieldConfig,
}

/// A file that could not be read, named as given.
#[derive(Debug, thiserror::Error)]
#[error("{file}: cannot read: {source}")]
pub struct ReadError {
    pub file: String,
    pub source: std::io::Error,
}

/// A text file's name (for errors) and its text.
pub fn read_text(path: &Path) -> Result<(String, String), ReadError> {
    let file = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(text) => Ok((file, text)),
        Err(source) => Err(ReadError { file, source }),
    }
}

/// Why a configuration was refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error(transparent)]
    Io(#[from] ReadError),
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    #[error("{file}: invalid configuration:\n{}", list(.problems))]
    Invalid {
        file: String,
        problems: Vec<FieldProblem>,
    },
}

fn list(problems: &[FieldProblem]) -> String {
    problems
        .iter()
        .map(|p| format!("  - {p}"))
        .collect::<Vec<_>>()
        .join("\n")
}

impl Config {
    /// Reads and validates a TOML file.
    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let (file, text) = read_text(path)?;
        Self::from_toml_str(&text, &file)
    }

    /// Parses and validates TOML text; `file` names it in errors.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Config, ConfigError> {
        let config: Config = toml::from_str(text).map_err(|e| ConfigError::Parse {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        config.validate().map_err(|problems| ConfigError::Invalid {
            file: file.to_string(),
            problems,
        })?;
        Ok(config)
    }

    /// The defaults as TOML, for `tether-team config --print-default`.
    pub fn default_toml() -> String {
        Config::default().to_toml()
    }

    /// This configuration as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self)
            .unwrap_or_else(|e| format!("# cannot serialise the configuration: {e}\n"))
    }

    /// Every problem found, or `Ok`.
    pub fn validate(&self) -> Result<(), Vec<FieldProblem>> {
        let mut c = Checker::default();
        c.section("physics", |c| self.physics.check(c));
        c.section("object", |c| self.object.check(c));
        c.section("usv", |c| self.usv.check(c));
        c.section("uav", |c| self.uav.check(c));
        c.section("tethers", |c| self.tethers.check(c));
        c.section("environment", |c| self.environment.check(c));
        c.section("sensors", |c| self.sensors.check(c));
        c.section("estimation", |c| self.estimation.check(c));
        c.section("sim", |c| self.sim.check(c));
        c.section("mpc", |c| self.mpc.check(c));
        c.section("uav_link", |c| self.uav_link.check(c));
        c.section("field", |c| self.field.check(c));
        if c.problems.is_empty() {
            Ok(())
        } else {
            Err(c.problems)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_round_trip_through_toml() {
        let d = Config::default();
        assert_eq!(d.validate(), Ok(()));
        let text = Config::default_toml();
        let back = Config::from_toml_str(&text, "default.toml").expect("defaults parse");
        assert_eq!(back, d);
    }

    #[test]
    fn empty_file_gives_defaults() {
        let c = Config::from_toml_str("", "empty.toml").expect("empty is fine");
        assert_eq!(c, Config::default());
    }

    #[test]
    fn negative_mass_is_named() {
        let e = Config::from_toml_str("[usv]\nmass_kg = -180.0\n", "boat.toml").unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("boat.toml"), "{msg}");
        assert!(msg.contains("usv.mass_kg"), "{msg}");
        assert!(msg.contains("-180"), "{msg}");
        assert!(msg.contains("> 0"), "{msg}");
    }

    #[test]
    fn misspelt_key_is_named_with_its_line() {
        let e = Config::from_toml_str("[usv]\n\nmas_kg = 180.0\n", "boat.toml").unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("boat.toml"), "{msg}");
        assert!(msg.contains("mas_kg"), "{msg}");
        assert!(msg.contains("line 3"), "{msg}");
    }

    #[test]
    fn all_problems_are_reported_at_once() {
        let text = "[object]\nradius_m = 0.0\n[sim]\nphysics_step_s = 0.5\n";
        let Err(ConfigError::Invalid { problems, .. }) = Config::from_toml_str(text, "x.toml")
        else {
            panic!("expected invalid");
        };
        let fields: Vec<_> = problems.iter().map(|p| p.field.as_str()).collect();
        assert!(fields.contains(&"object.radius_m"), "{fields:?}");
        assert!(fields.contains(&"sim.physics_step_s"), "{fields:?}");
    }

    #[test]
    fn the_uav_link_is_checked_and_a_bad_url_is_named() {
        let e = Config::from_toml_str("[uav_link]\nurl = \"udp:nowhere\"\n", "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("uav_link") || e.contains("url"), "{e}");
        assert!(e.contains("expected udpout:HOST:PORT"), "{e}");
        let text = "[uav_link]\nheartbeat_timeout_s = 0.0\norigin = [1.0]\non_release = \"land\"\n";
        let Err(ConfigError::Invalid { problems, .. }) = Config::from_toml_str(text, "x.toml")
        else {
            panic!("expected invalid");
        };
        let fields: Vec<_> = problems.iter().map(|p| p.field.as_str()).collect();
        assert_eq!(fields, ["uav_link.heartbeat_timeout_s", "uav_link.origin"]);
        let ok =
            "[uav_link]\nurl = \"serial:/dev/ttyUSB0:57600\"\non_release = \"return-to-launch\"\n";
        let c = Config::from_toml_str(ok, "x.toml").unwrap();
        assert_eq!(c.uav_link.on_release, ReleaseAction::ReturnToLaunch);
    }

    #[test]
    fn the_mpc_period_is_whole_control_ticks() {
        let e = Config::from_toml_str("[mpc]\ndt_s = 0.015\n", "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("mpc.dt_s") && e.contains("0.01 s"), "{e}");
        assert!(Config::from_toml_str("[mpc]\ndt_s = 0.05\n", "x.toml").is_ok());
    }

    #[test]
    fn either_model_takes_either_solver() {
        for model in ["paper", "taut-tether"] {
            for solver in ["riccati", "clarabel"] {
                let text = format!("[mpc]\nmodel = \"{model}\"\nsolver = \"{solver}\"\n");
                assert!(Config::from_toml_str(&text, "x.toml").is_ok(), "{text}");
            }
        }
        let bad = "[mpc]\nsolver = \"osqp\"\n";
        assert!(Config::from_toml_str(bad, "x.toml").is_err());
    }
}
