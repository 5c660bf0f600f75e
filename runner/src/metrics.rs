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
    /// Fraction of ticks with a tether in use carrying no tension.
    pub slack_fraction: f64,
    /// The same from the approach time on (`None` without an approach):
    /// the start from rest, lines 5 cm slack, is most of the rest.
    pub slack_fraction_after_approach: Option<f64>,
    /// Fraction of ticks with the boat going astern faster than
    /// [`ASTERN_M_S`]: towing stern-first, a posture the tracking figures
    /// alone do not show.
    pub usv_astern_fraction: f64,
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
    /// RMS of estimate minus truth at the control ticks, m (estimated only).
    pub object_estimate_rms_m: Option<f64>,
    pub usv_estimate_rms_m: Option<f64>,
    pub nan_detected: bool,
    pub real_time_factor: f64,
}

/// Going astern faster than this counts in `usv_astern_fraction`, m/s.
pub const ASTERN_M_S: f64 = 0.3;

/// Fraction of samples from `from_s` on with a tether in use carrying nothing.
pub fn slack_fraction(samples: &[Sample], from_s: f64) -> f64 {
    let (mut n, mut slack) = (0_usize, 0_usize);
    for s in samples.iter().filter(|s| s.t_s >= from_s) {
        n += 1;
        slack += usize::from(s.usv_tension_n <= 0.0 || (s.uav.is_some() && s.uav_tension_n <= 0.0));
    }
    slack as f64 / n.max(1) as f64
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
