//! Missions: files, paths of lines and arcs, the object's reference, the USV
//! reference controller and the team loop.
//!
//! Architecture invariant: generic over the `hal` traits; never names
//! `sim-backend` or `drivers`. The state it is given comes from whoever runs
//! it (the estimators, or ground truth for comparison).

pub mod fault;
pub mod file;
pub mod path;
pub mod path_integral;
pub mod progress;
pub mod px4_params;
pub mod team_loop;
pub mod uav_yield;
pub mod usv_control;
pub mod vessel;

pub use fault::{Fault, FaultKind, ImuFailure, LinkLoss, Side};
pub use file::{Direction, Disturbance, Environment, Mission, MissionError};
pub use path::{Path, Piece, Reference, ReferenceSample, Segment};
pub use progress::{Phase, Progress};
pub use team_loop::{
    log_plan, Commander, CommanderReport, Event, LoopError, Mode, TeamLoop, TickReport, UsvFollower,
};
pub use usv_control::{UsvControlGains, UsvController, UsvSetpoint};
