//! One fault on a mission, judged: did the team survive it, how did it
//! respond, how far did the object stray and how soon was it back.
//!
//! Survived: the run ended without error or NaN, the UAV stayed above 1 m,
//! and 20 s after the fault ended the object was within 3 m of its
//! reference (or the team had stopped safely, where stopping is the
//! defined response).

use config::Config;
use mission::{Fault, FaultKind, LinkLoss, Mission};
use serde::Serialize;

use crate::run::{run_mission, RunError, RunOptions, RunResult};
use crate::Sample;
use record::recovery_time_s;

/// What `experiment faults --json` prints per fault.
#[derive(Debug, Clone, Serialize)]
pub struct FaultReport {
    pub fault: String,
    /// "nan"/"frozen", "port"/"starboard", or the size of the fault.
    pub variant: String,
    pub seed: u64,
    pub world: String,
    pub at_s: f64,
    pub duration_s: f64,
    pub survived: bool,
    /// The response the loop showed (from its events).
    pub response: String,
    /// The response the design defines for this fault.
    pub expected_response: &'static str,
    pub peak_distance_m: f64,
    /// Distance 20 s after the fault ended, m.
    pub distance_after_m: Option<f64>,
    /// From the fault's start until, after the worst moment, the distance is
    /// back to the undisturbed run's mean and stays there for 2 s.
    pub recovery_time_s: Option<f64>,
    /// From the fault's start until, after the worst moment, the object is
    /// within [`BACK_WITHIN_M`] of its reference for 2 s.
    pub back_within_s: Option<f64>,
    pub uav_min_altitude_m: Option<f64>,
    pub nan_detected: bool,
    /// The crash that ended the run, if one did.
    pub failure: Option<String>,
    pub events: Vec<String>,
}

/// When the suite's faults start, s: the team settled on the circle.
pub const FAULT_AT_S: f64 = 40.0;

/// The level `FaultReport::back_within_s` measures to, m.
pub const BACK_WITHIN_M: f64 = 0.5;

/// The defined response to each fault.
pub fn expected_response(kind: &FaultKind) -> &'static str {
    match kind {
        FaultKind::UavLost(_) => "degrade to usv-only",
        FaultKind::UavGnssLost => "degrade to usv-only (PX4's failsafe flies it)",
        FaultKind::GnssDropout => "continue on prediction (dead reckoning)",
        FaultKind::ImuInvalid(_) => "continue (heading from the GNSS course)",
        FaultKind::TrackerDropout => "continue on prediction (object held by the tether)",
        FaultKind::ThrusterFailure(_) => "continue (feedback on the other thruster)",
        FaultKind::LinkDelay { .. } => "continue (late plans sampled at their age)",
        FaultKind::TetherSlack { .. } => "continue (the MPC sees the UAV inside the band)",
        FaultKind::Gust { .. } => "continue (feedback)",
    }
}

fn observed_response(events: &[String]) -> String {
    let has = |s: &str| events.iter().any(|e| e.contains(s));
    let mut r = Vec::new();
    if has("DegradedToUsvOnly") {
        r.push("degraded to usv-only");
    }
    if has("Rejoined") {
        r.push("rejoined when the link was back");
    }
    if has("Stopped") {
        r.push(if has("Resumed") {
            "stopped safely, then resumed"
        } else {
            "stopped safely"
        });
    }
    if has("DeadReckoning") {
        r.push("dead reckoning");
    }
    if has("CourseHeading") {
        r.push("heading from the GNSS course");
    }
    if has("object held by tether: true") {
        r.push("object held by the tether");
    }
    if r.is_empty() {
        "continued, no mode change".into()
    } else {
        r.join("; ")
    }
}

/// Runs `mission` with `fault` (its only fault) on `opts`'s mode, seed and
/// world, and judges it against `baseline_mean_m`, the same mission's
/// undisturbed mean distance on the same seed and world.
pub fn run_fault(
    cfg: &Config,
    mission: &Mission,
    fault: Fault,
    variant: String,
    opts: &RunOptions,
    baseline_mean_m: f64,
) -> Result<(FaultReport, RunResult), RunError> {
    let mut m = mission.clone();
    m.faults = vec![fault];
    m.disturbances.clear();
    let mut o = opts.clone();
    o.disturbances = true;
    o.recovery = false;
    let r = run_mission(cfg, &m, &o)?;
    let window: Vec<_> = r
        .samples
        .iter()
        .filter(|s| s.t_s >= fault.at_s && s.t_s <= fault.end_s() + 20.0)
        .collect();
    let worst: Option<&&Sample> = window
        .iter()
        .max_by(|a, b| a.distance_m.total_cmp(&b.distance_m));
    let peak = worst.map_or(0.0, |s| s.distance_m);
    // Back for good after the worst moment, counted from the fault's start.
    // Never out past `level`: back at once.
    let back_to = |level: f64| match worst {
        Some(w) if w.distance_m > level => {
            recovery_time_s(&r.samples, w.t_s, level).map(|d| d + w.t_s - fault.at_s)
        }
        _ => Some(0.0),
    };
    let recovery = back_to(baseline_mean_m);
    let after = r
        .samples
        .iter()
        .find(|s| s.t_s >= fault.end_s() + 20.0)
        .map(|s| s.distance_m);
    let events: Vec<String> = r
        .events
        .iter()
        .filter(|(t, _)| *t >= fault.at_s - 0.05 && *t <= fault.end_s() + 20.0)
        .map(|(t, e)| format!("{t:.2} s: {e}"))
        .collect();
    let mut response = observed_response(&events);
    if let Some(f) = &r.summary.failure {
        response = format!("crash at {:.1} s ({}); {response}", f.t_s, f.detail);
    }
    // No fault here has stopping as its defined response, so a stop that
    // leaves the object adrift counts as not surviving.
    let uav_ok = r.summary.uav_min_altitude_m.is_none_or(|z| z >= 1.0);
    let back = after.is_some_and(|d| d <= 3.0);
    let survived = r.summary.failure.is_none() && !r.summary.nan_detected && uav_ok && back;
    Ok((
        FaultReport {
            fault: fault.kind.name().into(),
            variant,
            seed: o.seed,
            world: o.world.name(),
            at_s: fault.at_s,
            duration_s: fault.duration_s,
            survived,
            response,
            expected_response: expected_response(&fault.kind),
            peak_distance_m: peak,
            distance_after_m: after,
            recovery_time_s: recovery,
            back_within_s: back_to(BACK_WITHIN_M),
            uav_min_altitude_m: r.summary.uav_min_altitude_m,
            nan_detected: r.summary.nan_detected,
            failure: r.summary.failure.as_ref().map(|f| f.cause.clone()),
            events,
        },
        r,
    ))
}

/// Every fault kind on one mission, at `at_s`: (fault, variant).
pub fn fault_suite(at_s: f64) -> Vec<(Fault, String)> {
    use mission::{ImuFailure, Side};
    let f = |kind, duration_s| Fault {
        at_s,
        duration_s,
        kind,
    };
    vec![
        (
            f(FaultKind::UavLost(LinkLoss::Both), 10.0),
            "link down 10 s".into(),
        ),
        (f(FaultKind::UavGnssLost, 5.0), "5 s".into()),
        (f(FaultKind::GnssDropout, 5.0), "5 s".into()),
        (
            f(FaultKind::ImuInvalid(ImuFailure::NotANumber), 5.0),
            "nan".into(),
        ),
        (
            f(FaultKind::ImuInvalid(ImuFailure::Frozen), 5.0),
            "frozen".into(),
        ),
        (f(FaultKind::TrackerDropout, 10.0), "10 s".into()),
        (
            f(FaultKind::ThrusterFailure(Side::Port), 10.0),
            "port".into(),
        ),
        (
            f(FaultKind::LinkDelay { delay_s: 0.3 }, 20.0),
            "300 ms".into(),
        ),
        (
            f(FaultKind::TetherSlack { force_n: 30.0 }, 3.0),
            "30 N towards the object".into(),
        ),
        (
            f(
                FaultKind::Gust {
                    wind_m_s: [0.0, 10.0],
                },
                10.0,
            ),
            "10 m/s north".into(),
        ),
    ]
}
