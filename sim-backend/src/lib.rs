//! The simulated world behind the `hal` traits.
//!
//! One [`World`] (object, WAM-V, multirotor, tethers, environment, sensors)
//! steps on an injected clock with a fixed-step RK4; [`Sim`] hands out the
//! `hal` devices that read and drive it. Deterministic for a given seed: every
//! random process has its own seeded stream.
//!
//! Architecture invariant: this crate knows nothing of ROS, MAVLink, the MPC
//! or the mission; it depends on `hal` and `config` only.

pub mod autopilot;
mod crash;
mod devices;
mod environment;
pub mod field;
mod object;
mod sensors;
mod tether;
mod uav;
mod uav_estimate;
mod usv;
mod waves;
mod world;

pub use autopilot::{NavState, ParamError, ParamKind, Px4Params};
pub use crash::{Crash, Line};
pub use devices::{Sim, SimClock, SimGnss, SimImu, SimThrusters, SimTracker, SimUav};
pub use object::{ObjectModel, Surroundings};
pub use sensors::{ImuFault, SensorId};
pub use tether::{tether_force, TetherForce};
pub use uav::Target;
pub use uav_estimate::UavEstimate;
pub use usv::{UsvLoads, UsvModel, UsvPose};
pub use waves::{spectral_density, WaterAt, Waves};
pub use world::{ForcePulse, InitialState, Presence, Tensions, Thruster, World, UAV_BATTERY_LOW};

use hal::ErrorKind;

/// Errors of the simulated devices.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("invalid configuration: {}", .0.iter().map(|p| p.to_string()).collect::<Vec<_>>().join("; "))]
    Config(Vec<config::FieldProblem>),
    #[error("refused: {0}")]
    Rejected(&'static str),
    #[error("value out of range: {0}")]
    OutOfRange(String),
    #[error("link to the simulated UAV is down")]
    LinkLost,
    #[error("the simulated world is busy (re-entrant call)")]
    Busy,
    #[error("the UAV's GNSS has no fix: its position is dead reckoning")]
    NoFix,
}

impl hal::Error for SimError {
    fn kind(&self) -> ErrorKind {
        match self {
            SimError::Config(_) | SimError::OutOfRange(_) => ErrorKind::OutOfRange,
            SimError::Rejected(_) => ErrorKind::Rejected,
            SimError::LinkLost => ErrorKind::LinkLost,
            SimError::Busy => ErrorKind::Other,
            SimError::NoFix => ErrorKind::NotReady,
        }
    }
}
