//! The paper's figures, computed from the 10 Hz samples of a run.
//!
//! - distance: object to its time-parametrised reference point, every
//!   control tick from t = 0 (the mean includes the approach).
//! - approach time: until the distance first stays under 0.5 m for 5 s.
//! - recovery time: from a disturbance's start until the distance falls back
//!   to the same mission's undisturbed mean distance and stays there for 2 s.

use serde::Serialize;

/// One control tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sample {
    pub t_s: f64,
    pub distance_m: f64,
    pub reference: [f64; 2],
    pub object: [f64; 3],
    pub usv: [f64; 3],
    pub uav: Option<[f64; 3]>,
    /// The UAV's height above the water under it, m (waves in it).
    pub uav_clearance_m: Option<f64>,
    pub object_speed_m_s: f64,
    pub usv_speed_m_s: f64,
    /// The boat's velocity along its hull, m/s (negative: going astern).
    pub usv_surge_m_s: f64,
    pub uav_speed_m_s: Option<f64>,
    pub usv_tension_n: f64,
    pub uav_tension_n: f64,
    pub mpc_solve_us: f64,
    /// The solver's iterations this tick (0 without a solve).
    pub mpc_iterations: u32,
    pub fallback: bool,
    pub max_slack: f64,
}

/// What `sim --json` prints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub mission: String,
    pub mode: String,
    pub seed: u64,
    pub duration_s: f64,
    pub mean_distance_m: f64,
    pub max_distance_m: f64,
    pub approach_time_s: Option<f64>,
    pub recovery_time_s: Option<f64>,
    /// From the hit until within [`RECOVERY_LEVEL_M`] for 2 s (a fixed
    /// level, where the paper's definition moves with the undisturbed run).
    pub recovery_to_level_s: Option<f64>,
    /// Fraction of ticks with a tether in use carrying no tension.
    pub slack_fraction: f64,
    /// The same from the approach time on (`None` without an approach):
    /// the start from rest, lines 5 cm slack, is most of the rest.
    pub slack_fraction_after_approach: Option<f64>,
    /// Mean distance from the approach time on (`None` without an approach).
    pub mean_distance_after_approach_m: Option<f64>,
    /// Each line's own slack fraction after the approach: the boat's, and
    /// the UAV's over the ticks it was in use (`None` when never).
    pub usv_slack_after_approach: Option<f64>,
    pub uav_slack_after_approach: Option<f64>,
    /// The path's time at its reference speed, s.
    pub nominal_duration_s: f64,
    /// When the reference reached the path's end, s (`None`: it never did
    /// before the run's limit or a crash).
    pub finish_time_s: Option<f64>,
    /// Fraction of ticks with the boat going astern faster than
    /// [`ASTERN_M_S`]: towing stern-first, a posture the tracking figures
    /// alone do not show.
    pub usv_astern_fraction: f64,
    /// The UAV's lowest height above the water under it, m.
    pub uav_min_altitude_m: Option<f64>,
    pub mpc_median_us: f64,
    pub mpc_p99_us: f64,
    /// The solver's iterations per solve, mean (the work behind the times).
    pub mpc_iterations_mean: f64,
    pub fallbacks: u64,
    pub degraded_to_usv_only: bool,
    /// Times the loop stopped the boat for want of a state.
    pub stops: u64,
    /// Faults the mission injected (each one's start and end are events).
    pub faults_injected: u64,
    /// "estimated" (the estimators on the simulated sensors) or "ideal".
    pub state: String,
    /// The world the run met: "nominal", "field", one field factor, or
    /// "real" on the boat.
    pub world: String,
    /// RMS of estimate minus truth at the control ticks, m (estimated only).
    pub object_estimate_rms_m: Option<f64>,
    pub usv_estimate_rms_m: Option<f64>,
    pub nan_detected: bool,
    pub real_time_factor: f64,
    /// What ended the run as a failure, if anything did.
    pub failure: Option<Failure>,
    /// The MAVLink link to the UAV, when one carried the run (the field
    /// commander, a simulated PX4 behind a real link).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub uav_link: Option<UavLinkSummary>,
}

/// A run that failed: its cause as reports count it ("uav in water",
/// "boat line parted", ...), when, and the cause's figure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Failure {
    pub cause: String,
    pub t_s: f64,
    pub detail: String,
}

/// What the UAV's MAVLink link carried over a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct UavLinkSummary {
    pub url: String,
    pub setpoints_sent: u64,
    pub heartbeats_heard: u64,
    pub commands_acknowledged: u64,
    pub commands_refused: u64,
    /// Commands that got no COMMAND_ACK after every retry.
    pub commands_unanswered: u64,
    /// Frames refused for a missing or bad signature.
    pub signing_rejects: u64,
    /// Bytes skipped and frames with a bad CRC.
    pub garbage: u64,
    /// Datagrams from a sender that is not our flight controller, and
    /// messages from another system id.
    pub foreign: u64,
    /// Time the vehicle reported OFFBOARD, s.
    pub offboard_s: f64,
    /// Where PX4's local origin was taken from.
    pub origin: String,
    /// Bytes on the link each way over the run.
    pub bytes_sent: u64,
    pub bytes_received: u64,
    /// The quickest TIMESYNC round trip, s (0: the vehicle never answered
    /// and the UAV's states were stamped on arrival).
    pub round_trip_s: f64,
    /// Positions stamped on arrival (no clock offset yet).
    pub positions_on_arrival: u64,
    /// Reboots of the flight controller seen, and moves of its EKF origin.
    pub reboots: u64,
    pub origin_changes: u64,
}

/// What a summary needs besides the samples.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SummaryInfo {
    pub mission: String,
    pub mode: String,
    pub seed: u64,
    /// "estimated", "ideal" or "field".
    pub state: String,
    pub world: String,
    pub degraded_to_usv_only: bool,
    pub stops: u64,
    pub faults_injected: u64,
    pub object_estimate_rms_m: Option<f64>,
    pub usv_estimate_rms_m: Option<f64>,
    pub nan_detected: bool,
    /// Wall time of the run, s.
    pub wall_s: f64,
    pub uav_link: Option<UavLinkSummary>,
    pub failure: Option<Failure>,
    pub nominal_duration_s: f64,
    pub finish_time_s: Option<f64>,
}

impl Summary {
    /// The paper's figures from a run's samples (the recovery time needs
    /// the undisturbed twin: the caller sets it).
    pub fn from_samples(samples: &[Sample], info: SummaryInfo) -> Summary {
        let duration_s = samples.last().map_or(0.0, |s| s.t_s);
        let n = samples.len().max(1) as f64;
        let mean = samples.iter().map(|s| s.distance_m).sum::<f64>() / n;
        let max = samples.iter().map(|s| s.distance_m).fold(0.0, f64::max);
        let approach = approach_time_s(samples);
        let uav_min = samples
            .iter()
            .filter_map(|s| s.uav_clearance_m)
            .fold(None, |m: Option<f64>, z| Some(m.map_or(z, |m| m.min(z))));
        let mut solve: Vec<f64> = samples
            .iter()
            .map(|s| s.mpc_solve_us)
            .filter(|v| v.is_finite())
            .collect();
        let solves = samples.iter().filter(|s| s.mpc_solve_us.is_finite());
        let iterations_mean = solves
            .clone()
            .map(|s| f64::from(s.mpc_iterations))
            .sum::<f64>()
            / solves.count().max(1) as f64;
        Summary {
            mission: info.mission,
            mode: info.mode,
            seed: info.seed,
            duration_s,
            mean_distance_m: mean,
            max_distance_m: max,
            approach_time_s: approach,
            recovery_time_s: None,
            recovery_to_level_s: None,
            slack_fraction: slack_fraction(samples, f64::NEG_INFINITY),
            slack_fraction_after_approach: approach.map(|t| slack_fraction(samples, t)),
            mean_distance_after_approach_m: approach.map(|t| mean_distance_from(samples, t)),
            usv_slack_after_approach: approach.map(|t| line_slack(samples, t, Line::Usv)),
            uav_slack_after_approach: approach
                .map(|t| line_slack(samples, t, Line::Uav))
                .filter(|f| !f.is_nan()),
            nominal_duration_s: info.nominal_duration_s,
            finish_time_s: info.finish_time_s,
            usv_astern_fraction: astern_fraction(samples),
            uav_min_altitude_m: uav_min,
            mpc_median_us: percentile(&mut solve, 500),
            mpc_p99_us: percentile(&mut solve, 990),
            mpc_iterations_mean: iterations_mean,
            fallbacks: samples.iter().filter(|s| s.fallback).count() as u64,
            degraded_to_usv_only: info.degraded_to_usv_only,
            stops: info.stops,
            faults_injected: info.faults_injected,
            state: info.state,
            world: info.world,
            object_estimate_rms_m: info.object_estimate_rms_m,
            usv_estimate_rms_m: info.usv_estimate_rms_m,
            nan_detected: info.nan_detected,
            real_time_factor: duration_s / info.wall_s.max(1e-9),
            failure: info.failure,
            uav_link: info.uav_link,
        }
    }
}

/// Going astern faster than this counts in `usv_astern_fraction`, m/s.
pub const ASTERN_M_S: f64 = 0.3;

/// Fraction of samples from `from_s` on with a tether in use carrying
/// nothing. Samples whose tensions are unknown (NaN: no load cell, as in
/// the field) are left out; NaN when none is known.
pub fn slack_fraction(samples: &[Sample], from_s: f64) -> f64 {
    let (mut n, mut slack) = (0_usize, 0_usize);
    let known = |s: &&Sample| !s.usv_tension_n.is_nan();
    for s in samples.iter().filter(|s| s.t_s >= from_s).filter(known) {
        n += 1;
        slack += usize::from(s.usv_tension_n <= 0.0 || (s.uav.is_some() && s.uav_tension_n <= 0.0));
    }
    if n == 0 && !samples.is_empty() && !samples.iter().any(|s| known(&s)) {
        return f64::NAN;
    }
    slack as f64 / n.max(1) as f64
}

/// Mean distance over the samples from `from_s` on.
fn mean_distance_from(samples: &[Sample], from_s: f64) -> f64 {
    let d: Vec<f64> = samples
        .iter()
        .filter(|s| s.t_s >= from_s)
        .map(|s| s.distance_m)
        .collect();
    d.iter().sum::<f64>() / d.len().max(1) as f64
}

/// One of the two lines.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Line {
    Usv,
    Uav,
}

/// Fraction of samples from `from_s` on where `line`, in use and with its
/// tension known, carries nothing; NaN when it never was.
pub fn line_slack(samples: &[Sample], from_s: f64, line: Line) -> f64 {
    let tension = |s: &Sample| match line {
        Line::Usv => Some(s.usv_tension_n),
        Line::Uav => s.uav.map(|_| s.uav_tension_n),
    };
    let known: Vec<f64> = samples
        .iter()
        .filter(|s| s.t_s >= from_s)
        .filter_map(tension)
        .filter(|t| !t.is_nan())
        .collect();
    if known.is_empty() {
        return f64::NAN;
    }
    known.iter().filter(|&&t| t <= 0.0).count() as f64 / known.len() as f64
}

/// Fraction of samples with the boat going astern.
pub fn astern_fraction(samples: &[Sample]) -> f64 {
    let astern = samples
        .iter()
        .filter(|s| s.usv_surge_m_s < -ASTERN_M_S)
        .count();
    astern as f64 / samples.len().max(1) as f64
}

/// Until the distance first stays under 0.5 m for 5 s.
pub fn approach_time_s(samples: &[Sample]) -> Option<f64> {
    settle_time(samples, 0.0, 0.5, 5.0)
}

/// The fixed recovery level, m: the paper's own team on its circle.
pub const RECOVERY_LEVEL_M: f64 = 0.32;

/// From `start_s` until the distance is at most `level_m` and stays there for 2 s.
pub fn recovery_time_s(samples: &[Sample], start_s: f64, level_m: f64) -> Option<f64> {
    settle_time(samples, start_s, level_m, 2.0).map(|t| t - start_s)
}

/// First time at or after `from_s` when the distance stays <= `level` for `hold_s`.
fn settle_time(samples: &[Sample], from_s: f64, level: f64, hold_s: f64) -> Option<f64> {
    let mut since: Option<f64> = None;
    for s in samples.iter().filter(|s| s.t_s >= from_s) {
        if s.distance_m <= level {
            let t0 = *since.get_or_insert(s.t_s);
            if s.t_s - t0 >= hold_s {
                return Some(t0);
            }
        } else {
            since = None;
        }
    }
    None
}

/// The `per_mille`-th value of `v` (sorted in place); NaN when empty.
pub fn percentile(v: &mut [f64], per_mille: usize) -> f64 {
    v.sort_by(f64::total_cmp);
    let i = (v.len().saturating_sub(1) * per_mille + 500) / 1000;
    v.get(i).copied().unwrap_or(f64::NAN)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(t: f64, d: f64) -> Sample {
        Sample {
            t_s: t,
            distance_m: d,
            reference: [0.0; 2],
            object: [0.0; 3],
            usv: [0.0; 3],
            uav: None,
            uav_clearance_m: None,
            object_speed_m_s: 0.0,
            usv_speed_m_s: 0.0,
            usv_surge_m_s: 0.0,
            uav_speed_m_s: None,
            usv_tension_n: 0.0,
            uav_tension_n: 0.0,
            mpc_solve_us: 0.0,
            mpc_iterations: 0,
            fallback: false,
            max_slack: 0.0,
        }
    }

    /// The summary is a function of the samples: 10 s of a run that closes
    /// from 1 m to 0.2 m, the boat astern for 1 s, the UAV's line slack for 2 s.
    #[test]
    fn the_summary_is_the_samples_figures() {
        let v: Vec<Sample> = (0..=100)
            .map(|k| {
                let t = f64::from(k) * 0.1;
                let mut x = s(t, if t < 1.0 { 1.0 } else { 0.2 });
                x.usv_tension_n = 50.0;
                x.uav = Some([0.0, 0.0, 3.0 - t * 0.1]);
                // A wave under it: the clearance, not the height, is the lowest.
                x.uav_clearance_m = Some(2.9 - t * 0.1);
                x.uav_tension_n = if (4.0..6.0).contains(&t) { 0.0 } else { 5.0 };
                x.usv_surge_m_s = if (7.0..8.0).contains(&t) { -0.5 } else { 1.0 };
                x.mpc_solve_us = 100.0 + f64::from(k);
                x.mpc_iterations = 4;
                x.fallback = k == 50;
                x
            })
            .collect();
        let info = SummaryInfo {
            mission: "m".into(),
            mode: "team".into(),
            seed: 3,
            state: "ideal".into(),
            world: "nominal".into(),
            degraded_to_usv_only: false,
            stops: 0,
            faults_injected: 1,
            object_estimate_rms_m: None,
            usv_estimate_rms_m: None,
            nan_detected: false,
            wall_s: 0.5,
            uav_link: None,
            failure: None,
            nominal_duration_s: 9.0,
            finish_time_s: Some(9.5),
        };
        let sum = Summary::from_samples(&v, info);
        let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
        assert!(close(sum.duration_s, 10.0));
        assert!(close(
            sum.mean_distance_m,
            (10.0 * 1.0 + 91.0 * 0.2) / 101.0
        ));
        assert!(close(sum.max_distance_m, 1.0));
        assert!(close(sum.approach_time_s.expect("settles"), 1.0));
        assert!(close(
            sum.mean_distance_after_approach_m.expect("after"),
            0.2
        ));
        assert!(close(sum.usv_slack_after_approach.expect("boat"), 0.0));
        assert!(close(
            sum.uav_slack_after_approach.expect("uav"),
            20.0 / 91.0
        ));
        assert!(close(sum.nominal_duration_s, 9.0));
        assert_eq!(sum.finish_time_s, Some(9.5));
        assert!(
            close(sum.slack_fraction, 20.0 / 101.0),
            "{}",
            sum.slack_fraction
        );
        assert!(close(sum.usv_astern_fraction, 10.0 / 101.0));
        assert!(close(sum.uav_min_altitude_m.expect("uav"), 1.9));
        assert_eq!(sum.fallbacks, 1);
        assert!(close(sum.mpc_iterations_mean, 4.0));
        assert!(close(sum.real_time_factor, 20.0));
        assert_eq!((sum.seed, sum.faults_injected), (3, 1));
    }

    #[test]
    fn approach_needs_five_seconds_under_half_a_metre() {
        let mut v: Vec<Sample> = (0..200)
            .map(|k| s(k as f64 * 0.1, 2.0 - k as f64 * 0.02))
            .collect();
        // A blip above 0.5 at t = 9 s restarts the clock.
        v[90].distance_m = 0.6;
        let t = approach_time_s(&v).expect("settles");
        assert!((t - 9.1).abs() < 1e-9, "{t}");
    }

    #[test]
    fn slack_counts_either_line_in_use_and_can_start_late() {
        let mut v: Vec<Sample> = (0..10).map(|k| s(k as f64, 0.1)).collect();
        for x in &mut v {
            x.usv_tension_n = 10.0;
            x.uav_tension_n = 0.0; // no UAV in use: not slack
        }
        v[1].usv_tension_n = 0.0;
        v[6].uav = Some([0.0; 3]); // in use and carrying nothing
        assert!((slack_fraction(&v, f64::NEG_INFINITY) - 0.2).abs() < 1e-12);
        assert!((slack_fraction(&v, 5.0) - 0.2).abs() < 1e-12);
        assert!(slack_fraction(&v, 7.0).abs() < 1e-12);
        assert!((line_slack(&v, 0.0, Line::Usv) - 0.1).abs() < 1e-12);
        assert!((line_slack(&v, 0.0, Line::Uav) - 1.0).abs() < 1e-12);
        assert!(line_slack(&v, 7.0, Line::Uav).is_nan());
        v[8].usv_surge_m_s = -0.5;
        v[9].usv_surge_m_s = -0.2;
        assert!((astern_fraction(&v) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn recovery_is_measured_from_the_disturbance() {
        let v: Vec<Sample> = (0..300)
            .map(|k| {
                let t = k as f64 * 0.1;
                s(t, if (10.0..14.0).contains(&t) { 3.0 } else { 0.2 })
            })
            .collect();
        let r = recovery_time_s(&v, 10.0, 0.25).expect("recovers");
        assert!((r - 4.0).abs() < 1e-9, "{r}");
    }
}
