//! What the MPC takes and gives: the object's reference, the plans for
//! both robots in world ENU, the status of the tick and its errors.

use hal::{EnuPoint, EnuVector, ThrustCommand};

/// The object's reference at one step of the horizon.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferencePoint {
    pub position: EnuPoint,
    pub velocity: EnuVector,
    /// The path a boat-to-object distance further on (position, velocity):
    /// where the boat should be. `None`: that distance straight ahead.
    pub ahead: Option<(EnuPoint, EnuVector)>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UsvWaypoint {
    /// Time after the tick, s.
    pub t_s: f64,
    pub position: EnuPoint,
    pub yaw_rad: f64,
    pub velocity: EnuVector,
    pub surge_m_s: f64,
    pub yaw_rate_rad_s: f64,
    /// The thrust planned over the interval that ends here, N.
    pub thrust: ThrustCommand,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UavWaypoint {
    pub t_s: f64,
    pub position: EnuPoint,
    pub velocity: EnuVector,
    /// Planned acceleration over the interval that ends here.
    pub acceleration: EnuVector,
}

/// How a tick's command was obtained when the solver did not give one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FallbackKind {
    /// The previous plan, shifted by the ticks since it was made.
    ShiftedPlan,
    /// No plan to shift: thrust zero, the UAV holds where it is.
    Safe,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MpcStatus {
    Solved,
    /// Solved to reduced accuracy; used.
    AlmostSolved,
    Fallback(FallbackKind),
}

/// The MPC's answer for one tick.
#[derive(Debug, Clone, PartialEq)]
pub struct MpcOutput {
    pub thrust: ThrustCommand,
    /// The UAV's first planned acceleration, world ENU (zero in usv-only).
    pub uav_acceleration: EnuVector,
    pub usv_trajectory: Vec<UsvWaypoint>,
    /// Empty in usv-only mode.
    pub uav_trajectory: Vec<UavWaypoint>,
    pub object_prediction: Vec<EnuPoint>,
    pub status: MpcStatus,
    /// The solver's own verdict, as text (`Solved`, `MaxIterations`...).
    pub solver_status: &'static str,
    pub iterations: u32,
    pub solve_time_us: f64,
    /// Largest slack used by the soft constraints (m or m/s).
    pub max_slack: f64,
}

/// Counters over the MPC's life.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MpcStats {
    pub ticks: u64,
    pub shifted_fallbacks: u64,
    pub safe_fallbacks: u64,
    pub slack_ticks: u64,
}

#[derive(Debug, thiserror::Error)]
pub enum MpcError {
    #[error("state has a non-finite value in {0}")]
    InvalidState(&'static str),
    #[error("reference is empty or non-finite")]
    InvalidReference,
    #[error("the state has no UAV but the MPC was built for the team (or the reverse)")]
    ModeMismatch,
    #[error("invalid configuration: {0}")]
    Config(String),
    #[error("solver set-up failed: {0}")]
    Setup(String),
}
