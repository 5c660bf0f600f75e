//! Runs missions on the simulated world: the team loop of `mission` on the
//! `hal` devices of `sim-backend`, metrics as the paper defines them, and
//! the MCAP log. Shared by the CLI's `sim` and `experiment` and the tests.
//!
//! Architecture invariant: never depends on `drivers`.

mod fault_trial;
mod faults;
mod log;
mod metrics;
mod ros1;
mod run;

pub use fault_trial::{expected_response, fault_suite, run_fault, FaultReport};
pub use log::{LogError, RunLog, Topic};
pub use metrics::{approach_time_s, percentile, recovery_time_s, Sample, Summary};
pub use run::{
    build_sim, run_mission, run_mission_with_uav, team_state, RunError, RunOptions, RunResult,
};
