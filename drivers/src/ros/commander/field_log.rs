//! The field record: `run.mcap` and `summary.json` in `~out`, with the
//! same samples, keys and channels as a simulated run, from what the
//! commander knows (its estimates; no tension is measured, so tensions
//! are unknown).

use std::path::PathBuf;
use std::time::Instant;

use hal::TeamState;
use hal::{ObjectFix, Timestamp, UavState};
use mission::{CommanderReport, Event, Mode};
use record::{RunLog, Sample, Summary, SummaryInfo, Topic, UavLinkSummary};
use team_mpc::{MpcOutput, MpcStatus};

use super::core::{CommanderCore, CoreEvent, Step};
use crate::ros::node::NodeError;

pub struct FieldRecord {
    dir: PathBuf,
    log: Option<RunLog>,
    samples: Vec<Sample>,
    pub events: Vec<(f64, String)>,
    pub degraded: bool,
    pub stops: u64,
    wall: Instant,
    mission: String,
    mode: Mode,
    /// The MPC's period: the samples' spacing while stopped too, s.
    period_s: f64,
    log_errors: u64,
    /// The path's time at its reference speed, and when the reference
    /// reached its end, s.
    nominal_s: f64,
    finished_s: Option<f64>,
}

impl std::fmt::Debug for FieldRecord {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FieldRecord")
            .field("dir", &self.dir)
            .finish_non_exhaustive()
    }
}

/// What one tick adds to the record.
#[derive(Debug, Clone, Copy)]
pub struct Tick<'a> {
    pub now: Timestamp,
    pub report: &'a CommanderReport,
    /// The state the tick ran on, or the last one known while stopped.
    pub state: &'a TeamState,
    /// Stopped for want of a fresh state.
    pub stopped: bool,
    pub plan: Option<&'a MpcOutput>,
    pub uav: Option<&'a UavState>,
}

impl FieldRecord {
    pub fn create(
        dir: PathBuf,
        mission: &str,
        mode: Mode,
        period_s: f64,
        nominal_s: f64,
    ) -> Result<FieldRecord, NodeError> {
        std::fs::create_dir_all(&dir)
            .map_err(|e| NodeError::Other(format!("~out {}: {e}", dir.display())))?;
        let log = RunLog::create(&dir.join("run.mcap"))
            .map_err(|e| NodeError::Other(format!("~out: {e}")))?;
        tracing::info!(dir = %dir.display(), "recording run.mcap and summary.json");
        Ok(FieldRecord {
            dir,
            log: Some(log),
            samples: Vec::new(),
            events: Vec::new(),
            degraded: false,
            stops: 0,
            wall: Instant::now(),
            mission: mission.to_owned(),
            mode,
            period_s,
            log_errors: 0,
            nominal_s,
            finished_s: None,
        })
    }

    /// Runs a log write; a failure is counted and logged, the run goes on
    /// (the samples for the summary are kept in memory regardless).
    fn write(&mut self, f: impl FnOnce(&mut RunLog) -> Result<(), record::LogError>) {
        let Some(log) = self.log.as_mut() else {
            return;
        };
        if let Err(e) = f(log) {
            self.log_errors += 1;
            if self.log_errors.is_power_of_two() {
                tracing::error!(error = %e, errors = self.log_errors, "run.mcap write failed");
            }
        }
    }

    pub fn event(&mut self, t_s: f64, now: Timestamp, text: &str) {
        self.events.push((t_s, text.to_owned()));
        self.write(|l| l.event(now.as_nanos(), text));
    }

    pub fn object_fix(&mut self, f: &ObjectFix) {
        self.write(|l| l.tracker(f));
    }

    /// The tick's sample (at the MPC's rate, also while stopped).
    pub fn tick(&mut self, t: &Tick<'_>) {
        let t_ns = t.now.as_nanos();
        let r = t.report;
        if r.done {
            self.finished_s.get_or_insert(r.mission_time_s);
        }
        if let Some(sp) = &r.uav_setpoint {
            self.write(|l| l.uav_setpoint(t_ns, sp));
        }
        let due = r.mpc_ran
            || (t.stopped
                && self
                    .samples
                    .last()
                    .is_none_or(|s| r.mission_time_s - s.t_s >= self.period_s));
        if !due {
            return;
        }
        let sample = sample(t);
        self.log_sample(t_ns, &sample, t);
        self.samples.push(sample);
    }

    fn log_sample(&mut self, t_ns: u64, s: &Sample, t: &Tick<'_>) {
        let heading = t.report.reference.heading_rad;
        let reference = [s.reference[0], s.reference[1], 0.0];
        self.write(|l| {
            l.pose(Topic::ObjectPose, t_ns, s.object, 0.0)?;
            l.pose(Topic::ObjectReference, t_ns, reference, heading)?;
            l.pose(Topic::UsvPose, t_ns, [s.usv[0], s.usv[1], 0.0], s.usv[2])?;
            if let Some(u) = s.uav {
                l.pose(Topic::UavPose, t_ns, u, 0.0)?;
            }
            l.float(Topic::Distance, t_ns, s.distance_m)
        });
        if let Some(plan) = t.plan.filter(|_| t.report.mpc_ran) {
            let mode = t.report.mode;
            self.write(|l| mission::log_plan(l, t_ns, mode, plan));
        }
    }

    /// What a step of the core did, as the node and `replay` record it.
    pub fn step(&mut self, now: Timestamp, step: &Step, core: &CommanderCore) {
        for (t_s, e) in &step.events {
            match e {
                CoreEvent::Mission(Event::DegradedToUsvOnly(_)) => self.degraded = true,
                CoreEvent::Mission(Event::Stopped(_)) => self.stops += 1,
                _ => {}
            }
            self.event(*t_s, now, &e.text());
        }
        if let Some(tick) = &step.tick {
            let plan = core.commander().and_then(|c| c.plan()).map(|(_, p)| p);
            self.tick(&Tick {
                now,
                report: &tick.report,
                state: core.last_state(),
                stopped: tick.stopped,
                plan,
                uav: tick.uav.as_ref(),
            });
        }
    }

    /// The samples so far (the summary's and the plots').
    pub fn samples(&self) -> &[Sample] {
        &self.samples
    }

    /// Closes the log and writes `summary.json`; returns the summary.
    pub fn finish(mut self, uav_link: Option<UavLinkSummary>) -> Result<Summary, NodeError> {
        if let Some(l) = self.log.take() {
            if let Err(e) = l.finish() {
                tracing::error!(error = %e, "run.mcap not closed cleanly");
            }
        }
        let info = SummaryInfo {
            mission: self.mission.clone(),
            mode: self.mode.name().into(),
            seed: 0,
            state: "field".into(),
            world: "real".into(),
            degraded_to_usv_only: self.degraded,
            stops: self.stops,
            faults_injected: 0,
            object_estimate_rms_m: None,
            usv_estimate_rms_m: None,
            nan_detected: false,
            wall_s: self.wall.elapsed().as_secs_f64(),
            uav_link,
            failure: None,
            nominal_duration_s: self.nominal_s,
            finish_time_s: self.finished_s,
        };
        let summary = Summary::from_samples(&self.samples, info);
        let path = self.dir.join("summary.json");
        let text = serde_json::to_string_pretty(&summary)
            .map_err(|e| NodeError::Other(format!("summary: {e}")))?;
        std::fs::write(&path, text)
            .map_err(|e| NodeError::Other(format!("{}: {e}", path.display())))?;
        tracing::info!(file = %path.display(), mean_distance_m = summary.mean_distance_m, "summary written");
        Ok(summary)
    }
}

/// A sample from the commander's view: its estimates, no tensions.
fn sample(t: &Tick<'_>) -> Sample {
    let r = t.report;
    let reference = r.reference.position;
    let st = t.state;
    let o = st.object_position;
    let u = &st.usv;
    let plan = t.plan.filter(|_| r.mpc_ran);
    Sample {
        t_s: r.mission_time_s,
        distance_m: o.horizontal_distance(reference),
        reference: [reference.x, reference.y],
        object: o.to_array(),
        usv: [u.position.x, u.position.y, u.yaw_rad],
        uav: t.uav.map(|s| s.position.to_array()),
        // The autopilot's height: above the water under it when it flies
        // on a rangefinder (the field preset), above the origin otherwise.
        uav_clearance_m: t.uav.map(|s| s.position.z),
        object_speed_m_s: st.object_velocity.horizontal_norm(),
        usv_speed_m_s: u.surge_m_s.hypot(u.sway_m_s),
        usv_surge_m_s: u.surge_m_s,
        uav_speed_m_s: t.uav.map(|s| s.velocity.norm()),
        usv_tension_n: f64::NAN,
        uav_tension_n: f64::NAN,
        mpc_solve_us: plan.map_or(f64::NAN, |p| p.solve_time_us),
        mpc_iterations: plan.map_or(0, |p| p.iterations),
        fallback: plan.is_some_and(|p| matches!(p.status, MpcStatus::Fallback(_))),
        max_slack: plan.map_or(0.0, |p| p.max_slack),
    }
}
