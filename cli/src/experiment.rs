//! `tether-team experiment paper`: the paper's evaluation on the simulated
//! team, both modes, with the paper's figures beside ours.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Subcommand};
use config::Config;
use mission::{Mission, Mode};
use runner::missions::{circle_hit, random_mission};
use runner::{run_mission, RunOptions, Summary};
use serde::Serialize;

use crate::faults::SeedSet;
use crate::sim::{ModeArg, WorldArg};

#[derive(Debug, Subcommand)]
pub enum ExperimentCommand {
    /// Line, circle, circle with a 1 kN hit, and random missions; both modes.
    Paper(PaperArgs),
    /// `paper` in the field world (`--world field`): waves, wind, current,
    /// model error, sensor errors, the UAV's GNSS estimate, off-path starts.
    Field(PaperArgs),
    /// The paper's circle with each field factor alone, at both ends of its
    /// range: what the controller is sensitive to.
    Sensitivity(SensitivityArgs),
    /// Every fault of a field team on the paper's circle (team mode), on
    /// many seeds of one world: survival rates.
    Faults(crate::faults::FaultsArgs),
    /// The paper's 1 kN hit from either side on the circle and the line, on
    /// many seeds of one world, both modes: the UAV's lowest, failures, the
    /// time back to 0.32 m.
    Hits(crate::hits::HitsArgs),
}

/// Writes `value` as JSON to `dir/name` and, with `print`, on stdout too;
/// true when printed (the table is then left out).
pub fn write_report<T: Serialize>(
    dir: &std::path::Path,
    name: &str,
    value: &T,
    print: bool,
) -> anyhow::Result<bool> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let text = serde_json::to_string_pretty(value)?;
    std::fs::write(dir.join(name), &text)?;
    if print {
        println!("{text}");
    }
    Ok(print)
}

#[derive(Debug, Args)]
pub struct PaperArgs {
    /// Random missions of 3 to 6 lines and arcs.
    #[arg(long, default_value_t = 60)]
    runs: usize,
    /// Where summaries go (one JSON line per run); out/experiment (paper)
    /// or out/experiment-field (field) when absent.
    #[arg(long)]
    out: Option<PathBuf>,
    /// The world (`experiment field` is `paper --world field`).
    #[arg(long, value_enum)]
    world: Option<WorldArg>,
    /// Parallel runs.
    #[arg(long, default_value_t = 2)]
    jobs: usize,
    #[arg(long)]
    json: bool,
    /// Control on ground truth instead of the estimators.
    #[arg(long)]
    ideal_state: bool,
    /// The random missions' seeds: the test set for reports, the training
    /// set to decide a change on.
    #[arg(long, value_enum, default_value_t = SeedSet::Test)]
    seed_set: SeedSet,
}

#[derive(Debug, Serialize)]
struct Row {
    experiment: &'static str,
    metric: &'static str,
    team: Option<f64>,
    usv_only: Option<f64>,
    /// usv-only / team (how many times better the team is).
    ratio: Option<f64>,
    team_sd: Option<f64>,
    usv_only_sd: Option<f64>,
    paper_team: Option<f64>,
    paper_usv_only: Option<f64>,
    paper_ratio: Option<f64>,
}

#[derive(Debug, Serialize)]
struct Report {
    state: &'static str,
    world: String,
    rows: Vec<Row>,
    random_runs: usize,
    /// "test" or "training".
    seed_set: &'static str,
    /// Runs that ended early (a crash, an error), both modes.
    failed_runs: usize,
    wall_s: f64,
}

fn mean_sd(v: &[f64]) -> (Option<f64>, Option<f64>) {
    if v.is_empty() {
        return (None, None);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0).max(1.0);
    (Some(m), Some(var.sqrt()))
}

/// One run to make: experiment, mission, mode, seed.
type Job = (&'static str, Mission, Mode, u64);
/// A finished run: its job, the experiment it counts for (the circle comes
/// from the hit's job), its summary.
type Done = (usize, &'static str, anyhow::Result<Summary>);

pub fn run(cfg: &Config, cmd: &ExperimentCommand) -> anyhow::Result<()> {
    let (a, world) = match cmd {
        ExperimentCommand::Paper(a) => (a, a.world.unwrap_or_default()),
        ExperimentCommand::Field(a) => {
            if a.world == Some(WorldArg::Nominal) {
                anyhow::bail!("experiment field is the field world: say experiment paper");
            }
            (a, a.world.unwrap_or(WorldArg::Field))
        }
        ExperimentCommand::Sensitivity(s) => return run_sensitivity(cfg, s),
        ExperimentCommand::Faults(f) => return crate::faults::run(cfg, f),
        ExperimentCommand::Hits(h) => return crate::hits::run(cfg, h),
    };
    let wall = std::time::Instant::now();
    let out = a.out.clone().unwrap_or_else(|| match world {
        WorldArg::Nominal => PathBuf::from("out/experiment"),
        WorldArg::Field => PathBuf::from("out/experiment-field"),
        WorldArg::FieldRough => PathBuf::from("out/experiment-field-rough"),
    });
    let world = runner::WorldKind::from(world);
    let jobs = paper_jobs(a.runs, a.seed_set)?;
    let results = run_jobs(cfg, &jobs, a, world);
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    write_runs(&out, &results)?;
    let failed = results
        .iter()
        .filter(|(_, _, r)| runner::failures::ended_early(r.as_ref().ok()))
        .count();
    let report = Report {
        state: if a.ideal_state { "ideal" } else { "estimated" },
        world: world.name(),
        rows: paper_rows(&jobs, &results),
        random_runs: a.runs,
        seed_set: a.seed_set.name(),
        failed_runs: failed,
        wall_s: wall.elapsed().as_secs_f64(),
    };
    if !write_report(&out, "report.json", &report, a.json)? {
        print_report(&report);
    }
    Ok(())
}

/// The paper's line, hit (with its undisturbed twin, the circle) and
/// `runs` random missions, each in both modes with the same seed (the same
/// gusts and noise).
fn paper_jobs(runs: usize, set: SeedSet) -> anyhow::Result<Vec<Job>> {
    let seeds = match set {
        SeedSet::Test => runner::missions::test_seeds(runs)?,
        SeedSet::Training => runner::missions::training_seeds(runs),
    };
    let mut jobs = Vec::new();
    for mode in [Mode::Team, Mode::UsvOnly] {
        jobs.push(("line", Mission::paper_line(), mode, 0));
        jobs.push(("disturbance", circle_hit(), mode, 0));
        for seed in seeds.clone() {
            jobs.push(("random", random_mission(seed), mode, seed));
        }
    }
    Ok(jobs)
}

/// The jobs on `a.jobs` threads, in job order.
fn run_jobs(cfg: &Config, jobs: &[Job], a: &PaperArgs, world: runner::WorldKind) -> Vec<Done> {
    let indexed: Vec<(usize, &Job)> = jobs.iter().enumerate().collect();
    let per_job = runner::parallel::map(&indexed, a.jobs, |&(i, (exp, m, mode, seed))| {
        let mut o = RunOptions::new(*mode, *seed);
        o.ideal_state = a.ideal_state;
        o.world = world;
        let mut done: Vec<Done> = Vec::new();
        match run_mission(cfg, m, &o) {
            Ok(r) => {
                if let Some(mut twin) = r.undisturbed {
                    twin.mission = Mission::paper_circle().name;
                    done.push((i, "circle", Ok(*twin)));
                }
                done.push((i, exp, Ok(r.summary)));
            }
            Err(e) => done.push((i, exp, Err(anyhow::Error::new(e)))),
        }
        done
    });
    per_job.into_iter().flatten().collect()
}

/// One JSON line per run into `runs.jsonl`; the runs that erred are logged.
fn write_runs(out: &std::path::Path, results: &[Done]) -> anyhow::Result<()> {
    let mut lines = String::new();
    for (i, e, r) in results {
        match r {
            Ok(s) => {
                lines.push_str(&serde_json::to_string(
                    &serde_json::json!({"experiment": e, "summary": s}),
                )?);
                lines.push('\n');
            }
            Err(e) => tracing::error!(run = i, error = %e, "run failed"),
        }
    }
    std::fs::write(out.join("runs.jsonl"), lines)?;
    Ok(())
}

/// A row of our figures: mean and spread per mode, and their ratio.
fn our_row(experiment: &'static str, metric: &'static str, t: &[f64], u: &[f64]) -> Row {
    let (tm, tsd) = mean_sd(t);
    let (um, usd) = mean_sd(u);
    Row {
        experiment,
        metric,
        team: tm,
        usv_only: um,
        ratio: tm.zip(um).map(|(t, u)| u / t),
        team_sd: if t.len() > 1 { tsd } else { None },
        usv_only_sd: if u.len() > 1 { usd } else { None },
        paper_team: None,
        paper_usv_only: None,
        paper_ratio: None,
    }
}

/// The paper's table (Table I: team, usv-only) beside ours, then the other goals.
fn paper_rows(jobs: &[Job], results: &[Done]) -> Vec<Row> {
    type Metric = fn(&Summary) -> Option<f64>;
    // One experiment's runs of a mode, or (`None`) all of them.
    let runs = |exp: Option<&str>, mode: Mode, f: Metric| -> Vec<f64> {
        results
            .iter()
            .filter(|(i, e, _)| exp.is_none_or(|x| *e == x) && jobs[*i].2 == mode)
            .filter_map(|(_, _, r)| r.as_ref().ok().and_then(f))
            .collect()
    };
    let paper: [(&str, &str, Metric, f64, f64); 5] = [
        (
            "line",
            "mean distance (m)",
            |s| Some(s.mean_distance_m),
            0.08,
            0.09,
        ),
        (
            "circle",
            "mean distance (m)",
            |s| Some(s.mean_distance_m),
            0.32,
            1.15,
        ),
        (
            "circle",
            "approach time (s)",
            |s| s.approach_time_s,
            1.0,
            2.0,
        ),
        (
            "disturbance",
            "recovery time (s)",
            |s| s.recovery_time_s,
            3.3,
            13.0,
        ),
        (
            "random",
            "mean of run means (m)",
            |s| Some(s.mean_distance_m),
            0.51,
            0.83,
        ),
    ];
    let mut rows: Vec<Row> = paper
        .iter()
        .map(|&(exp, metric, f, pt, pu)| {
            let mut r = our_row(
                exp,
                metric,
                &runs(Some(exp), Mode::Team, f),
                &runs(Some(exp), Mode::UsvOnly, f),
            );
            r.paper_team = Some(pt);
            r.paper_usv_only = Some(pu);
            r.paper_ratio = Some(pu / pt);
            r
        })
        .collect();
    // Recovery to a fixed level (the paper's team on its circle), beside
    // the paper's own definition.
    rows.push(our_row(
        "disturbance",
        "recovery to 0.32 m (s)",
        &runs(Some("disturbance"), Mode::Team, |s| s.recovery_to_level_s),
        &runs(Some("disturbance"), Mode::UsvOnly, |s| {
            s.recovery_to_level_s
        }),
    ));
    rows.extend(random_rows(jobs, results));
    // The other goals, over every run of the mode (no paper figure).
    let all: [(&str, Metric); 3] = [
        ("tether slack (fraction)", |s| Some(s.slack_fraction)),
        ("slack after approach", |s| s.slack_fraction_after_approach),
        ("boat astern (fraction)", |s| Some(s.usv_astern_fraction)),
    ];
    for (metric, f) in all {
        rows.push(our_row(
            "all runs",
            metric,
            &runs(None, Mode::Team, f),
            &runs(None, Mode::UsvOnly, f),
        ));
    }
    // The lowest the UAV came over every run (the boat alone has none).
    let lowest = runs(None, Mode::Team, |s| s.uav_min_altitude_m);
    let mut r = our_row("all runs", "UAV lowest (m)", &lowest, &[]);
    r.team = lowest.iter().copied().reduce(f64::min);
    r.team_sd = None;
    rows.push(r);
    rows.extend(failure_rows(jobs, results));
    rows
}

/// What the random missions' means hide: how many reached the path and
/// how fast, the distance and each line's slack after the approach, the
/// time over the path's own, the UAV's lowest. A run that errs or never
/// reaches its path counts against the fraction, not in the means.
fn random_rows(jobs: &[Job], results: &[Done]) -> Vec<Row> {
    let of = |mode: Mode| -> Vec<Option<&Summary>> {
        results
            .iter()
            .filter(|(i, e, _)| *e == "random" && jobs[*i].2 == mode)
            .map(|(_, _, r)| r.as_ref().ok())
            .collect()
    };
    let (team, alone) = (of(Mode::Team), of(Mode::UsvOnly));
    let reached = |v: &[Option<&Summary>]| {
        let n = v
            .iter()
            .filter(|s| s.is_some_and(|s| s.approach_time_s.is_some()))
            .count();
        Some(n as f64 / v.len().max(1) as f64)
    };
    let values = |v: &[Option<&Summary>], f: fn(&Summary) -> Option<f64>| -> Vec<f64> {
        v.iter().flatten().filter_map(|s| f(s)).collect()
    };
    let stat = |metric: &'static str,
                f: fn(&Summary) -> Option<f64>,
                pick: fn(&mut Vec<f64>) -> Option<f64>| Row {
        team: pick(&mut values(&team, f)),
        usv_only: pick(&mut values(&alone, f)),
        ..our_row("random", metric, &[], &[])
    };
    let median = |v: &mut Vec<f64>| (!v.is_empty()).then(|| record::percentile(v, 500));
    let worst = |v: &mut Vec<f64>| v.iter().copied().reduce(f64::max);
    let lowest = |v: &mut Vec<f64>| v.iter().copied().reduce(f64::min);
    let mean_row = |metric: &'static str, f: fn(&Summary) -> Option<f64>| {
        our_row("random", metric, &values(&team, f), &values(&alone, f))
    };
    let over = |s: &Summary| s.finish_time_s.map(|t| t - s.nominal_duration_s);
    let unfinished = |v: &[Option<&Summary>]| {
        Some(
            v.iter()
                .filter(|s| s.is_none_or(|s| s.finish_time_s.is_none()))
                .count() as f64,
        )
    };
    vec![
        Row {
            team: reached(&team),
            usv_only: reached(&alone),
            ..our_row("random", "reached path (fraction)", &[], &[])
        },
        stat("approach median (s)", |s| s.approach_time_s, median),
        stat("approach worst (s)", |s| s.approach_time_s, worst),
        mean_row("mean after approach (m)", |s| {
            s.mean_distance_after_approach_m
        }),
        mean_row("boat line slack after", |s| s.usv_slack_after_approach),
        mean_row("UAV line slack after", |s| s.uav_slack_after_approach),
        stat("over nominal time, worst (s)", over, worst),
        Row {
            team: unfinished(&team),
            usv_only: unfinished(&alone),
            ..our_row("random", "path never finished", &[], &[])
        },
        stat("UAV lowest (m)", |s| s.uav_min_altitude_m, lowest),
    ]
}

/// How many runs of each mode failed, by cause (every cause, zeros too).
fn failure_rows(jobs: &[Job], results: &[Done]) -> Vec<Row> {
    let count = |mode: Mode, cause: &str| {
        let n = results
            .iter()
            .filter(|(i, _, r)| {
                jobs[*i].2 == mode && runner::failures::cause_of(r.as_ref().ok()) == Some(cause)
            })
            .count();
        Some(n as f64)
    };
    runner::failures::causes()
        .map(|cause| Row {
            team: count(Mode::Team, cause),
            usv_only: count(Mode::UsvOnly, cause),
            ..our_row("failures", cause, &[], &[])
        })
        .collect()
}

fn print_report(report: &Report) {
    let f = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |x| format!("{x:.2}"));
    println!(
        "{:<12} {:<24} {:>8} {:>9} {:>6} | {:>10} {:>10} {:>6}",
        "experiment", "metric", "team", "usv-only", "ratio", "paper team", "paper usv", "ratio"
    );
    for r in &report.rows {
        let sd = |m: Option<f64>, s: Option<f64>| match (m, s) {
            (Some(m), Some(s)) => format!("{m:.2}({s:.2})"),
            _ => f(m),
        };
        println!(
            "{:<12} {:<24} {:>8} {:>9} {:>6} | {:>10} {:>10} {:>6}",
            r.experiment,
            r.metric,
            sd(r.team, r.team_sd),
            sd(r.usv_only, r.usv_only_sd),
            f(r.ratio),
            f(r.paper_team),
            f(r.paper_usv_only),
            f(r.paper_ratio)
        );
    }
    println!("{} world, {} state; {} random missions per mode ({} seeds), {} failed runs, {:.0} s wall; paper approach times are relative (1x, 2x)", report.world, report.state, report.random_runs, report.seed_set, report.failed_runs, report.wall_s);
}

#[derive(Debug, Args)]
pub struct SensitivityArgs {
    #[arg(long, value_enum, default_value_t = ModeArg::Team)]
    mode: ModeArg,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Parallel runs.
    #[arg(long, default_value_t = 2)]
    jobs: usize,
    #[arg(long)]
    json: bool,
    #[arg(long, default_value = "out/sensitivity")]
    out: PathBuf,
}

#[derive(Debug, Serialize)]
struct SensitivityRow {
    factor: String,
    /// The circle's mean distance with the factor at the low and high end
    /// of its range (a direction factor: towards south and north), m.
    low_m: Option<f64>,
    high_m: Option<f64>,
    /// The larger change from the nominal world's figure, m.
    worst_change_m: Option<f64>,
    /// Slack after the approach and the UAV's lowest, at the worse end.
    slack_after_approach: Option<f64>,
    uav_lowest_m: Option<f64>,
    astern: Option<f64>,
    /// What the run at each end failed of, if it failed.
    low_failure: Option<String>,
    high_failure: Option<String>,
}

#[derive(Debug, Serialize)]
struct SensitivityReport {
    mode: String,
    seed: u64,
    nominal_m: Option<f64>,
    rows: Vec<SensitivityRow>,
    wall_s: f64,
}

/// The circle in the nominal world, then with each field factor alone at
/// both ends.
fn run_sensitivity(cfg: &Config, a: &SensitivityArgs) -> anyhow::Result<()> {
    use sim_backend::field::FACTORS;
    let wall = std::time::Instant::now();
    let mut worlds = vec![runner::WorldKind::Nominal];
    for (i, f) in FACTORS.iter().enumerate() {
        for sign in [-1.0, 1.0] {
            let u0 = if f.directional { 0.5 * sign } else { sign };
            worlds.push(runner::WorldKind::Only {
                factor: i,
                u: [u0, sign, sign],
            });
        }
    }
    let mission = Mission::paper_circle();
    let indexed: Vec<(usize, &runner::WorldKind)> = worlds.iter().enumerate().collect();
    let results = runner::parallel::map(&indexed, a.jobs, |&(i, world)| {
        let mut o = RunOptions::new(a.mode.into(), a.seed);
        o.world = *world;
        let r = run_mission(cfg, &mission, &o)
            .map_err(|e| tracing::error!(world = world.name(), error = %e, "run failed"))
            .ok()
            .map(|r| r.summary);
        (i, r)
    });
    let report = SensitivityReport {
        mode: Mode::from(a.mode).name().into(),
        seed: a.seed,
        nominal_m: results
            .first()
            .and_then(|(_, s)| s.as_ref())
            .map(|s| s.mean_distance_m),
        rows: sensitivity_rows(&results),
        wall_s: wall.elapsed().as_secs_f64(),
    };
    if !write_report(&a.out, "sensitivity.json", &report, a.json)? {
        print_sensitivity(&report);
    }
    Ok(())
}

/// One row per factor from the runs in `sensitivity`'s order: the nominal
/// world, then each factor at its low and high end.
fn sensitivity_rows(results: &[(usize, Option<Summary>)]) -> Vec<SensitivityRow> {
    use sim_backend::field::FACTORS;
    let summary = |i: usize| results.get(i).and_then(|(_, s)| s.as_ref());
    let nominal = summary(0).map(|s| s.mean_distance_m);
    FACTORS
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let (lo, hi) = (summary(1 + 2 * k), summary(2 + 2 * k));
            let m = |s: Option<&Summary>| s.map(|s| s.mean_distance_m);
            let failure = |s: Option<&Summary>| runner::failures::cause_of(s).map(str::to_owned);
            let change = |s: Option<&Summary>| m(s).zip(nominal).map(|(x, n)| x - n);
            let worse = match (change(lo), change(hi)) {
                (Some(l), Some(h)) if l.abs() > h.abs() => lo,
                _ => hi,
            };
            SensitivityRow {
                factor: f.name.into(),
                low_m: m(lo),
                high_m: m(hi),
                worst_change_m: change(worse),
                slack_after_approach: worse.and_then(|s| s.slack_fraction_after_approach),
                uav_lowest_m: worse.and_then(|s| s.uav_min_altitude_m),
                astern: worse.map(|s| s.usv_astern_fraction),
                low_failure: failure(lo),
                high_failure: failure(hi),
            }
        })
        .collect()
}

fn print_sensitivity(report: &SensitivityReport) {
    let f = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |x| format!("{x:.3}"));
    println!(
        "{:<22} {:>8} {:>8} {:>9} {:>8} {:>8} {:>8}",
        "factor (circle)", "low m", "high m", "change m", "slack", "UAV lo m", "astern"
    );
    for r in &report.rows {
        let failed = [&r.low_failure, &r.high_failure]
            .iter()
            .zip(["low", "high"])
            .filter_map(|(c, end)| c.as_ref().map(|c| format!(" {end}: {c}")))
            .collect::<String>();
        println!(
            "{:<22} {:>8} {:>8} {:>9} {:>8} {:>8} {:>8}{failed}",
            r.factor,
            f(r.low_m),
            f(r.high_m),
            f(r.worst_change_m),
            f(r.slack_after_approach),
            f(r.uav_lowest_m),
            f(r.astern)
        );
    }
    println!(
        "nominal world {} m; {} mode, seed {}; {:.0} s wall",
        f(report.nominal_m),
        report.mode,
        report.seed,
        report.wall_s
    );
}
