//! Runs missions on the simulated world: the team loop of `mission` on the
//! `hal` devices of `sim-backend`, metrics as the paper defines them, and
//! the MCAP log. Shared by the CLI's `sim` and `experiment` and the tests.
//!
//! Architecture invariant: never depends on `drivers`.

pub mod failures;
mod fault_rates;
mod fault_trial;
mod faults;
mod mission_run;
pub mod missions;
pub mod parallel;
mod run;
mod world;

pub use fault_rates::{fault_runs, rates, FaultRate};
pub use fault_trial::{
    expected_response, fault_suite, run_fault, FaultReport, BACK_WITHIN_M, FAULT_AT_S,
};
pub use faults::{FaultChange, FaultInjector};
pub use mission_run::{MissionRun, RunEvent, Step};
pub use record::{approach_time_s, percentile, recovery_time_s, Sample, Summary};
pub use run::{
    build_sim, failure_of, run_mission, run_mission_with_uav, schedule_disturbances, team_state,
    truth_sample, RunError, RunOptions, RunResult, WORLD_NOT_FINITE,
};
pub use world::WorldKind;
