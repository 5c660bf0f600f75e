//! The commander's parameters, each read once, defaults from the
//! libraries' own (`Config`, `UavLinkConfig`, `ObjectEstimatorConfig`).

use std::path::PathBuf;

use config::{Config, LinkUrl, Px4ParamPolicy, UavLinkConfig};
use estimation::ObjectEstimatorConfig;
use hal::AmslPosition;
use mission::{Mission, Mode};

use super::core::CoreParams;
use crate::ros::node::{self, NodeError};

#[derive(Debug, Clone)]
pub struct Params {
    pub cfg: Config,
    pub mission: Mission,
    pub mode: Mode,
    pub world_frame: String,
    /// Start without waiting for `tether_team/start`.
    pub autostart: bool,
    /// Where `run.mcap` and `summary.json` go.
    pub out: Option<PathBuf>,
    /// The mission file's text (`None`: the paper's circle), for the record.
    pub mission_toml: Option<String>,
    /// What the core runs on (timeouts, the object's estimator).
    pub core: CoreParams,
    /// The velocity's std when the object's velocity topic gives none, m/s.
    pub object_velocity_std_m_s: f64,
    /// `[uav_link]` with `~uav_link`, `~uav_key`, `~uav_arm`,
    /// `~px4_parameters` over it.
    pub uav_link: UavLinkConfig,
    /// `~uav_origin` (or `[uav_link] origin`): PX4's local origin given,
    /// not asked of the vehicle.
    pub uav_origin: Option<AmslPosition>,
}

fn bad(name: &str, why: impl Into<String>) -> NodeError {
    NodeError::Param {
        name: name.into(),
        why: why.into(),
    }
}

fn mode(name: &str) -> Result<Mode, NodeError> {
    let m = node::param_string(name, Mode::UsvOnly.name())?;
    Mode::from_name(&m).ok_or_else(|| bad(name, format!("'{m}': expected usv-only or team")))
}

/// `~mission`: a mission file (and its text), else the paper's circle.
pub fn mission() -> Result<(Mission, Option<String>), NodeError> {
    let p = node::param_string("~mission", "")?;
    if p.is_empty() {
        return Ok((Mission::paper_circle(), None));
    }
    let path = std::path::Path::new(&p);
    let text = config::read_text(path).map(|(_, t)| t).ok();
    Ok((Mission::load(path)?, text))
}

/// The mission a record names: its text, else the paper's circle.
pub fn mission_of(toml: Option<&str>) -> Result<Mission, mission::MissionError> {
    match toml {
        Some(t) if !t.is_empty() => Mission::from_toml_str(t, "the record's mission", "mission"),
        _ => Ok(Mission::paper_circle()),
    }
}

/// `[uav_link]` with the ROS parameters over it.
fn uav_link(cfg: &Config) -> Result<UavLinkConfig, NodeError> {
    let mut u = cfg.uav_link.clone();
    let url = node::param_string("~uav_link", &u.url.to_string())?;
    u.url = url
        .parse::<LinkUrl>()
        .map_err(|e| bad("~uav_link", e.to_string()))?;
    u.key_file = node::param_string("~uav_key", &u.key_file)?;
    u.arm = node::param_bool("~uav_arm", u.arm)?;
    if let Some(n) = node::param_f64_opt("~uav_geoid_height", -110.0, 90.0)? {
        u.geoid_height_m = Some(n);
    }
    let policy = if u.px4_parameters == Px4ParamPolicy::Check {
        "check"
    } else {
        "set"
    };
    u.px4_parameters = match node::param_string("~px4_parameters", policy)?.as_str() {
        "set" => Px4ParamPolicy::Set,
        "check" => Px4ParamPolicy::Check,
        other => {
            return Err(bad(
                "~px4_parameters",
                format!("'{other}': expected set or check"),
            ))
        }
    };
    Ok(u)
}

/// Its altitude is above mean sea level, as PX4's.
fn origin(u: &UavLinkConfig) -> Result<Option<AmslPosition>, NodeError> {
    let amsl = |g: hal::GeodeticPosition| {
        AmslPosition::from_slice(&[g.latitude_deg, g.longitude_deg, g.altitude_m])
    };
    if let Some(g) = node::param_position("~uav_origin")? {
        return Ok(amsl(g));
    }
    match u.origin.as_slice() {
        [] => Ok(None),
        v => node::position_of("[uav_link] origin", v).map(amsl),
    }
}

impl Params {
    pub fn load() -> Result<Params, NodeError> {
        let cfg = node::load_config()?;
        let object_defaults = ObjectEstimatorConfig {
            default_std_m: cfg.sensors.tracker.position_std_m.max(0.01),
            latency_s: cfg.estimation.tracker_latency_s,
            ..ObjectEstimatorConfig::default()
        };
        let object = ObjectEstimatorConfig {
            accel_noise_position_only_m2_s3: node::param_f64(
                "~object_accel_noise",
                object_defaults.accel_noise_position_only_m2_s3,
                1e-5,
                10.0,
            )?,
            accel_noise_with_velocity_m2_s3: node::param_f64(
                "~object_accel_noise_with_velocity",
                object_defaults.accel_noise_with_velocity_m2_s3,
                1e-5,
                10.0,
            )?,
            ..object_defaults
        };
        let uav_link = uav_link(&cfg)?;
        let out = node::param_string("~out", "")?;
        let mode = mode("~mode")?;
        let core = CoreParams {
            mode: mode.name().to_owned(),
            odom_timeout_s: node::param_f64("~odom_timeout", 0.25, 0.05, 10.0)?,
            object_timeout_s: node::param_f64("~object_timeout", 1.0, 0.1, 30.0)?,
            object_accel_noise_m2_s3: object.accel_noise_position_only_m2_s3,
            object_accel_noise_with_velocity_m2_s3: object.accel_noise_with_velocity_m2_s3,
            object_default_std_m: object.default_std_m,
            object_latency_s: object.latency_s,
        };
        let (mission, mission_toml) = mission()?;
        Ok(Params {
            mission,
            mission_toml,
            core,
            mode,
            world_frame: node::param_string("~world_frame", "map")?,
            autostart: node::param_bool("~autostart", false)?,
            out: (!out.is_empty()).then(|| PathBuf::from(out)),
            object_velocity_std_m_s: node::param_f64(
                "~object_velocity_std",
                cfg.sensors.tracker.velocity_std_m_s.max(0.01),
                1e-3,
                10.0,
            )?,
            uav_origin: origin(&uav_link)?,
            uav_link,
            cfg,
        })
    }
}
