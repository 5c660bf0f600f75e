//! `tether-team`: the simulated team, benchmarks and configuration.

// Benchmarks and the real-time tools measure and pace on the host's clock.
#![allow(clippy::disallowed_methods)]

#[allow(unsafe_code)]
mod alloc_count;
mod bench;
mod bench_hpipm;
mod bench_link;
mod bench_mpc;
mod bench_ros;
mod experiment;
mod faults;
mod hits;
mod plot;
mod replay;
mod sim;
mod sim_px4;
mod tow;
mod tune;

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use config::Config;

#[global_allocator]
#[allow(unsafe_code)]
static ALLOCATOR: alloc_count::Counting = alloc_count::Counting;

#[derive(Debug, Parser)]
#[command(
    name = "tether-team",
    version,
    about = "A UAV and a USV towing a floating object on tethers"
)]
struct Cli {
    /// Configuration file (TOML); the built-in defaults when absent.
    #[arg(long, global = true, value_name = "FILE")]
    config: Option<PathBuf>,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// One mission on the simulated team (the default: the paper's circle).
    Sim(sim::SimArgs),
    /// Scripted open-loop tow: the boat at constant thrust, the UAV holding a
    /// point on its tether circle behind the object.
    Tow(tow::TowArgs),
    /// Configuration helpers.
    Config(ConfigArgs),
    /// The paper's experiments.
    #[command(subcommand)]
    Experiment(experiment::ExperimentCommand),
    /// Benchmarks, printed as JSON.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// The simulated PX4 (on its tether) behind a MAVLink 2 endpoint, alone.
    SimPx4(sim_px4::SimPx4Args),
    /// Tune a mode's MPC weights and look-ahead on training missions
    /// (Nelder-Mead), then score them on held-out test missions.
    Tune(tune::TuneArgs),
    /// Feed a node's record back through the node's code and compare its
    /// outputs with the recorded ones (with --config: what a change would
    /// have done on that day's inputs).
    Replay(replay::ReplayArgs),
}

#[derive(Debug, Args)]
struct ConfigArgs {
    /// Print the default configuration as TOML.
    #[arg(long)]
    print_default: bool,
    /// Check a configuration file (the global --config) and print it resolved.
    #[arg(long)]
    check: bool,
}

fn load_config(path: &Option<PathBuf>) -> anyhow::Result<Config> {
    match path {
        Some(p) => Config::load(p).map_err(anyhow::Error::new),
        None => Ok(Config::default()),
    }
}

fn main() -> std::process::ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                // The bag reader warns of every connection's empty latching field.
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn,rosbag=error")),
        )
        .with_writer(std::io::stderr)
        .init();
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let cfg = load_config(&cli.config)?;
    match cli.command.unwrap_or(Command::Sim(sim::SimArgs::default())) {
        Command::Sim(args) => sim::run(&cfg, &args),
        Command::Tow(args) => tow::run(&cfg, &args),
        Command::Config(a) => {
            if a.print_default {
                print!("{}", Config::default_toml());
            } else if a.check {
                print!("{}", cfg.to_toml());
            } else {
                anyhow::bail!("say --print-default or --check");
            }
            Ok(())
        }
        Command::Bench(b) => bench::run(&cfg, &b),
        Command::Experiment(e) => experiment::run(&cfg, &e),
        Command::SimPx4(a) => sim_px4::run(&cfg, &a),
        Command::Tune(a) => tune::run(&cfg, &a),
        Command::Replay(a) => replay::run(&cfg, cli.config.as_deref(), &a),
    }
}
