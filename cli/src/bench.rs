//! Benchmarks of the real code paths, printed as JSON.

use std::time::Instant;

use clap::{Args, Subcommand};
use config::Config;
use serde::Serialize;

use crate::tow;

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Simulated seconds per wall second of the open-loop tow (world, sensors,
    /// flight controller and the hal device calls; one core).
    Sim(SimBenchArgs),
    /// The MPC's QPs from a closed-loop run, ours against OSQP on the same problems.
    Mpc(crate::bench_mpc::MpcBenchArgs),
    /// The UAV setpoint stream's period at the simulated PX4 while the whole
    /// ROS system runs in team mode (roscore, sim_node, usv_node,
    /// commander_node; real time).
    UavLink(crate::bench_link::LinkBenchArgs),
    /// The vessel node's latency from sensor to thrust through a real
    /// roscore (usv_node as a child process).
    Ros(crate::bench_ros::RosBenchArgs),
}

#[derive(Debug, Args)]
pub struct SimBenchArgs {
    /// Simulated seconds per repetition.
    #[arg(long, default_value_t = 600.0)]
    seconds: f64,
    /// Repetitions; the median and the best are reported.
    #[arg(long, default_value_t = 5)]
    repeat: usize,
    /// JSON output (the only format; the flag is accepted for symmetry).
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Serialize)]
struct SimBench {
    physics_step_s: f64,
    simulated_s: f64,
    repeat: usize,
    wall_s_median: f64,
    sim_s_per_wall_s_median: f64,
    sim_s_per_wall_s_best: f64,
    ns_per_physics_step_median: f64,
}

pub fn run(cfg: &Config, cmd: &BenchCommand) -> anyhow::Result<()> {
    match cmd {
        BenchCommand::Mpc(a) => crate::bench_mpc::run(cfg, a),
        BenchCommand::UavLink(a) => crate::bench_link::run(a),
        BenchCommand::Ros(a) => crate::bench_ros::run(a),
        BenchCommand::Sim(a) => {
            anyhow::ensure!(
                a.seconds > 0.0 && a.repeat > 0,
                "--seconds and --repeat must be positive"
            );
            let _ = a.json;
            let mut walls = Vec::new();
            for _ in 0..a.repeat {
                let sim = tow::setup(cfg)?;
                let t = Instant::now();
                let mut n = 0_u64;
                tow::drive(&sim, 120.0, a.seconds, |_| n += 1)?;
                walls.push(t.elapsed().as_secs_f64());
                std::hint::black_box(n);
            }
            walls.sort_by(f64::total_cmp);
            let median = walls[walls.len() / 2];
            let best = walls[0];
            let steps = a.seconds / cfg.sim.physics_step_s;
            let out = SimBench {
                physics_step_s: cfg.sim.physics_step_s,
                simulated_s: a.seconds,
                repeat: a.repeat,
                wall_s_median: median,
                sim_s_per_wall_s_median: a.seconds / median,
                sim_s_per_wall_s_best: a.seconds / best,
                ns_per_physics_step_median: median * 1e9 / steps,
            };
            println!("{}", serde_json::to_string_pretty(&out)?);
            Ok(())
        }
    }
}
