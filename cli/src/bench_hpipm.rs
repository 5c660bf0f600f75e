//! `bench mpc`'s fair peer: HPIPM through its own OCP QP interface
//! (`scripts/hpipm_peer.c`, built by `scripts/bench-setup`) on the very
//! problems our split solver solves (exported by `team_mpc::backend::export`),
//! beside ours on the same problems in the same tight loop. HPIPM's modes,
//! warm starts, first barriers and tolerances are swept; its entry is the
//! fastest configuration whose first inputs are as accurate as ours.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use serde::Serialize;
use team_mpc::backend::split::SplitQp;
use team_mpc::backend::{Limits, QpBackend, SolveStatus};
use team_mpc::qp::TickQp;

use crate::bench_mpc::{timing, Diff};

/// Our tolerances tried on the same problems (the shipped one among them).
const OUR_TOLERANCES: [f64; 5] = [1e-3, 1e-4, 1e-5, 1e-6, 1e-8];
/// HPIPM's: 0 is the mode's own defaults (tol_stat 1e-6, the rest 1e-8).
const HPIPM_TOLERANCES: [f64; 3] = [0.0, 1e-2, 1e-3];
/// Cold, the last answer's primal, primal and dual (HPIPM's `warm_start`).
const HPIPM_WARM: [u8; 3] = [0, 1, 2];
const HPIPM_MODES: [&str; 3] = ["speed", "balance", "robust"];
/// The harness's check: HPIPM at a tight tolerance against clarabel at 1e-12
/// on the same exported problems, every this many ticks.
const CHECK_EVERY: usize = 50;
const CHECK_TOLERANCE: f64 = 1e-10;

/// One solver configuration's run over the recorded problems.
#[derive(Debug, Clone, Serialize)]
pub struct Run {
    pub settings: String,
    pub median_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
    pub iterations_median: u32,
    pub iterations_max: u32,
    /// Ticks not solved to the solver's own tolerance.
    pub not_solved: usize,
    pub first_input_diff: Diff,
    #[serde(skip)]
    pub firsts: Vec<Vec<f64>>,
}

fn run_of(settings: String, times: Vec<f64>, mut iters: Vec<u32>, not_solved: usize) -> Run {
    let t = timing(times);
    iters.sort_unstable();
    Run {
        settings,
        median_us: t.median_us,
        p99_us: t.p99_us,
        max_us: t.max_us,
        iterations_median: iters.get(iters.len() / 2).copied().unwrap_or(0),
        iterations_max: iters.last().copied().unwrap_or(0),
        not_solved,
        first_input_diff: Diff::default(),
        firsts: Vec::new(),
    }
}

/// Ours (the split Riccati interior point, warm started as in the MPC) on
/// the recorded problems at each tolerance; only `solve` is timed (it
/// includes filling the parts' data, which HPIPM's time does not).
pub fn ours_on(
    qps: &[TickQp],
    limits: &Limits,
    reference: &[Vec<f64>],
) -> anyhow::Result<Vec<Run>> {
    let mut runs = Vec::new();
    let first = qps.first().context("no recorded QP")?;
    for tolerance in OUR_TOLERANCES {
        let limits = Limits {
            tolerance,
            ..*limits
        };
        let mut split = SplitQp::new(first, &limits).map_err(anyhow::Error::msg)?;
        let (mut times, mut iters, mut firsts, mut not_solved) = (vec![], vec![], vec![], 0);
        let mut x = vec![0.0; 32];
        let mut u = vec![0.0; reference.first().map_or(0, Vec::len)];
        for qp in qps {
            let t = Instant::now();
            let solve = split.solve(qp);
            times.push(t.elapsed().as_secs_f64() * 1e6);
            iters.push(solve.iterations);
            not_solved += usize::from(solve.status != SolveStatus::Solved);
            split.stage(0, &mut x, &mut u);
            firsts.push(u.clone());
        }
        let mut run = run_of(
            format!("ours, tolerance {tolerance:e}"),
            times,
            iters,
            not_solved,
        );
        run.first_input_diff = Diff::over(&firsts, reference);
        run.firsts = firsts;
        runs.push(run);
    }
    Ok(runs)
}

/// The harness, where `scripts/bench-setup` builds it.
pub fn harness() -> PathBuf {
    PathBuf::from(".venv-bench/bin/hpipm_peer")
}

/// One harness run: mode, tolerance (0: the mode's), warm start, first barrier (0: the mode's).
fn hpipm(dir: &Path, ticks: usize, cfg: (&str, f64, u8, f64)) -> anyhow::Result<Run> {
    let (mode, tol, warm, mu0) = cfg;
    let exe = harness();
    let mut cmd = std::process::Command::new(&exe);
    cmd.arg(dir).arg(ticks.to_string()).args([
        mode.to_string(),
        tol.to_string(),
        warm.to_string(),
        mu0.to_string(),
    ]);
    let v = json_of(cmd, &exe)?;
    let times: Vec<f64> = serde_json::from_value(v["times_us"].clone())?;
    let iters: Vec<u32> = serde_json::from_value(v["iterations"].clone())?;
    let statuses: Vec<String> = serde_json::from_value(v["statuses"].clone())?;
    let firsts: Vec<Vec<Option<f64>>> = serde_json::from_value(v["first_inputs"].clone())?;
    let not_solved = statuses.iter().filter(|s| *s != "SUCCESS").count();
    let tol_s = if tol > 0.0 {
        format!("tol_stat {tol:e}, the rest {:e}", tol * 1e-2)
    } else {
        "its tolerances".into()
    };
    let mu_s = if mu0 > 0.0 {
        format!("mu0 {mu0:e}")
    } else {
        "its mu0".into()
    };
    let warm_s = [
        "cold",
        "warm primal",
        "warm primal and dual",
        "warm primal shifted",
    ]
    .get(usize::from(warm))
    .copied()
    .unwrap_or("?");
    let settings = format!(
        "HPIPM C API, mode {mode}, {tol_s}, {warm_s}, {mu_s}, iter_max 200, workspace made once"
    );
    let mut run = run_of(settings, times, iters, not_solved);
    run.firsts = firsts
        .into_iter()
        .map(|f| f.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
        .collect();
    Ok(run)
}

/// The first barrier that matches the soft rows' linear price (from the export).
fn slack_price(dir: &Path) -> anyhow::Result<f64> {
    let shape = std::fs::read_to_string(dir.join("ocp0.txt")).context("ocp0.txt")?;
    let tok: Vec<&str> = shape.split_whitespace().collect();
    let nu: usize = tok.get(1).context("shape")?.parse()?;
    Ok(tok.get(3 + nu).context("shape")?.parse()?)
}

/// HPIPM's report for one model: the best configuration at our accuracy,
/// the best per mode, the defaults, the whole sweep and the harness check.
pub fn report(
    dir: &Path,
    python: &Path,
    reference: &[Vec<f64>],
    ours: &[Run],
    shipped_tolerance: f64,
) -> anyhow::Result<serde_json::Value> {
    let ticks = reference.len();
    let ours_shipped = ours
        .iter()
        .find(|r| r.settings == format!("ours, tolerance {shipped_tolerance:e}"))
        .context("ours at the shipped tolerance")?;
    let target = ours_shipped.first_input_diff.thrust_n;
    let l1 = slack_price(dir)?;
    let mut sweep = Vec::new();
    for mode in HPIPM_MODES {
        for warm in HPIPM_WARM {
            for mu0 in [0.0, l1] {
                for tol in HPIPM_TOLERANCES {
                    let mut run = hpipm(dir, ticks, (mode, tol, warm, mu0))?;
                    run.first_input_diff = Diff::over(&run.firsts, reference);
                    sweep.push((mode, run));
                }
            }
        }
    }
    let accurate = |r: &Run| r.not_solved == 0 && r.first_input_diff.thrust_n <= target;
    let fastest = |mode: Option<&str>| {
        sweep
            .iter()
            .filter(|(m, r)| mode.is_none_or(|x| x == *m) && accurate(r))
            .min_by(|a, b| a.1.median_us.total_cmp(&b.1.median_us))
            .map(|(_, r)| r.clone())
    };
    let defaults = hpipm(dir, ticks, ("speed", 0.0, 0, 0.0)).map(|mut r| {
        r.first_input_diff = Diff::over(&r.firsts, reference);
        r
    })?;
    // Ours at the loosest tolerance as accurate as HPIPM's defaults.
    let ours_matching_defaults = ours
        .iter()
        .find(|r| r.first_input_diff.thrust_n <= defaults.first_input_diff.thrust_n)
        .cloned();
    let best = fastest(None);
    let ratio = |r: &Option<Run>| {
        r.as_ref().map(|r| {
            serde_json::json!({
                "median": r.median_us / ours_shipped.median_us,
                "p99": r.p99_us / ours_shipped.p99_us,
            })
        })
    };
    let mut out = serde_json::to_value(&best)?;
    if !out.is_object() {
        out = serde_json::json!({ "settings": "no configuration as accurate as ours" });
    }
    let extra = serde_json::json!({
        "best_over_ours_same_qps": ratio(&best),
        "ours_same_qps": ours_shipped,
        "accuracy_target_thrust_n": target,
        "modes": HPIPM_MODES.iter().map(|m| (m.to_string(), serde_json::to_value(fastest(Some(m))).unwrap_or_default())).collect::<serde_json::Map<_, _>>(),
        "defaults": defaults,
        "ours_at_the_defaults_accuracy": ours_matching_defaults,
        "sweep": sweep.iter().map(|(_, r)| r).collect::<Vec<_>>(),
        "check": check(dir, python, ticks)?,
    });
    if let (Some(o), serde_json::Value::Object(e)) = (out.as_object_mut(), extra) {
        o.extend(e);
    }
    Ok(out)
}

/// HPIPM at 1e-10 against clarabel at 1e-12 on the same exported problems
/// (`scripts/ocp_reference.py`, which reads the export on its own).
fn check(dir: &Path, python: &Path, ticks: usize) -> anyhow::Result<serde_json::Value> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/ocp_reference.py");
    let mut cmd = std::process::Command::new(python);
    cmd.arg(&script)
        .arg(dir)
        .args([ticks.to_string(), CHECK_EVERY.to_string()]);
    let v = json_of(cmd, &script)?;
    let checked: Vec<usize> = serde_json::from_value(v["ticks"].clone())?;
    let clarabel: Vec<Vec<Option<f64>>> = serde_json::from_value(v["first_inputs"].clone())?;
    let hp = hpipm(dir, ticks, ("robust", CHECK_TOLERANCE, 0, 0.0))?;
    let mut worst: f64 = 0.0;
    for (&t, c) in checked.iter().zip(&clarabel) {
        let h = hp.firsts.get(t).context("a checked tick")?;
        for (a, b) in h.iter().zip(c) {
            let d = (a - b.unwrap_or(f64::NAN)).abs();
            worst = if d.is_nan() {
                f64::INFINITY
            } else {
                worst.max(d)
            };
        }
    }
    Ok(serde_json::json!({
        "ticks_checked": checked.len(),
        "hpipm_settings": hp.settings,
        "clarabel_statuses": v["statuses"],
        "max_first_input_diff_qp_units": worst,
        "within_1e-6": worst <= 1e-6,
    }))
}

/// A peer's run (`what` names it in errors): its stdout as JSON, or why not.
pub fn json_of(mut cmd: std::process::Command, what: &Path) -> anyhow::Result<serde_json::Value> {
    let out = cmd.output().with_context(|| {
        format!(
            "running {} (scripts/bench-setup sets the peers up)",
            what.display()
        )
    })?;
    if !out.status.success() {
        bail!(
            "{} failed: {}",
            what.display(),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    serde_json::from_slice(&out.stdout).with_context(|| format!("{}'s JSON", what.display()))
}
