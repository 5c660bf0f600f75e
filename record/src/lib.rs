//! The record of a run: the control ticks' samples, the summary computed
//! from them (the paper's figures) and the MCAP log. The simulated runs
//! (`runner`) and the field commander (`drivers`) write the same record,
//! so a day on the water and a simulated run read alike.
//!
//! Architecture invariant: knows no simulator, controller or driver: the
//! `hal` types and plain data in.

mod log;
mod metrics;
mod recorder;
mod ros1;

pub use log::{EstimateRecord, LinePull, LogError, MpcRecord, RunLog, Topic};
pub use metrics::{
    approach_time_s, astern_fraction, percentile, recovery_time_s, slack_fraction, Failure, Sample,
    Summary, SummaryInfo, UavLinkSummary, RECOVERY_LEVEL_M,
};
pub use recorder::{ChannelKind, Recorder};
