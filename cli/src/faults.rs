//! `tether-team experiment faults`: every fault of a field team on the
//! paper's circle, on many seeds of one world, judged as rates: a verdict
//! that one rounding could flip says nothing of the system.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use config::Config;
use runner::FaultRate;
use serde::Serialize;

use crate::sim::WorldArg;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SeedSet {
    /// The test seeds (from 1000): for reports.
    Test,
    /// The training seeds (from 2000): a second, disjoint set.
    Training,
}

impl SeedSet {
    pub fn name(self) -> &'static str {
        match self {
            SeedSet::Test => "test",
            SeedSet::Training => "training",
        }
    }
}

/// What the experiments over many seeds of one world share.
#[derive(Debug, Args)]
pub struct OverSeeds {
    /// Seeds per case.
    #[arg(long, default_value_t = 20)]
    pub seeds: usize,
    #[arg(long, value_enum, default_value_t = SeedSet::Test)]
    pub seed_set: SeedSet,
    #[arg(long, value_enum, default_value_t = WorldArg::Nominal)]
    pub world: WorldArg,
    /// Parallel runs.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

impl OverSeeds {
    /// The seeds, refused when the test set would reach the training set.
    pub fn seed_list(&self) -> anyhow::Result<Vec<u64>> {
        Ok(match self.seed_set {
            SeedSet::Test => runner::missions::test_seeds(self.seeds)?.collect(),
            SeedSet::Training => runner::missions::training_seeds(self.seeds).collect(),
        })
    }
}

#[derive(Debug, Args)]
pub struct FaultsArgs {
    /// When each fault starts, s (after the approach).
    #[arg(long, default_value_t = runner::FAULT_AT_S)]
    at: f64,
    #[command(flatten)]
    over: OverSeeds,
    /// Where the report (faults.json) and each run's (fault-runs.jsonl) go.
    #[arg(long, default_value = "out/faults")]
    out: PathBuf,
}

#[derive(Debug, Serialize)]
struct Report {
    world: String,
    seeds: Vec<u64>,
    at_s: f64,
    rates: Vec<FaultRate>,
    wall_s: f64,
}

pub fn run(cfg: &Config, a: &FaultsArgs) -> anyhow::Result<()> {
    let wall = std::time::Instant::now();
    let seeds = a.over.seed_list()?;
    let world = runner::WorldKind::from(a.over.world);
    let reports = runner::fault_runs(cfg, &seeds, world, a.at, a.over.jobs);
    let report = Report {
        world: world.name(),
        seeds: seeds.clone(),
        at_s: a.at,
        rates: runner::rates(&reports),
        wall_s: wall.elapsed().as_secs_f64(),
    };
    std::fs::create_dir_all(&a.out)?;
    let mut lines = String::new();
    for r in &reports {
        lines.push_str(&serde_json::to_string(r)?);
        lines.push('\n');
    }
    std::fs::write(a.out.join("fault-runs.jsonl"), lines)?;
    if !crate::experiment::write_report(&a.out, "faults.json", &report, a.over.json)? {
        print(&report);
    }
    Ok(())
}

fn print(report: &Report) {
    let f = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |x| format!("{x:.2}"));
    println!(
        "{:<17} {:<24} {:>9} {:>8} {:>8} {:>9} {:>8}  not survived",
        "fault", "variant", "survived", "peak p50", "peak p90", "back s", "UAV lo"
    );
    for r in &report.rates {
        let why: Vec<String> = r.failures.iter().map(|(c, n)| format!("{n} {c}")).collect();
        println!(
            "{:<17} {:<24} {:>4}/{:<4} {:>8.2} {:>8.2} {:>9} {:>8}  {}",
            r.fault,
            r.variant,
            r.survived,
            r.runs,
            r.peak_median_m,
            r.peak_p90_m,
            f(r.back_within_median_s),
            f(r.uav_lowest_m),
            why.join(", ")
        );
    }
    println!(
        "paper circle, team mode, {} world, faults at {:.0} s, seeds {}..={}; back = within {} m; {:.0} s wall",
        report.world,
        report.at_s,
        report.seeds.first().copied().unwrap_or(0),
        report.seeds.last().copied().unwrap_or(0),
        runner::BACK_WITHIN_M,
        report.wall_s
    );
}
