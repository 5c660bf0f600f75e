//! `tether-team replay`: a node's record fed back through the node's own
//! code on the recorded clock, its outputs compared with the recorded
//! ones. A record by this build replays identically; with `--config` it
//! shows what a change would have done on that day's inputs. The record
//! says whose it is: the vessel's (`usv_node.mcap`, or a bag of its
//! topics) or the commander's (`commander_node.mcap`).

mod commander;
mod vessel;

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use config::Config;
use serde::Serialize;

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The record: `usv_node.mcap` or `commander_node.mcap` from a node
    /// with `~out`, or a ROS 1 bag (`.bag`) of the vessel's topics from
    /// `rosbag record`.
    pub file: PathBuf,
    /// The local datum `[lat, lon]` for a bag (which cannot hold it);
    /// default: the configuration's `[sensors.gnss.datum]`.
    #[arg(long, value_name = "LAT,LON", value_delimiter = ',', num_args = 1)]
    pub datum: Option<Vec<f64>>,
    /// Compare from this time, s after the record's first cycle (the
    /// inputs before it are still fed, so the state is the day's).
    #[arg(long, value_name = "T")]
    pub from: Option<f64>,
    /// Stop at this time, s after the first cycle.
    #[arg(long, value_name = "T")]
    pub until: Option<f64>,
    /// Print the comparison as JSON.
    #[arg(long)]
    pub json: bool,
    /// Where the plots go (default: `replay/` beside the record).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Where replayed and recorded first parted.
#[derive(Debug, Clone, Serialize)]
pub struct Difference {
    pub t_s: f64,
    pub topic: &'static str,
    pub recorded: String,
    pub replayed: String,
}

impl Difference {
    /// Keeps the first difference found.
    fn keep_first(
        first: &mut Option<Difference>,
        t_s: f64,
        topic: &'static str,
        recorded: String,
        replayed: String,
    ) {
        first.get_or_insert(Difference {
            t_s,
            topic,
            recorded,
            replayed,
        });
    }

    fn print(&self) {
        println!(
            "  first difference       at {:.3} s on {}: recorded {}, replayed {}",
            self.t_s, self.topic, self.recorded, self.replayed
        );
    }
}

/// The table's first lines, for either node.
fn print_head(identical: bool, cycles: u64, inputs: u64) {
    println!(
        "replay: {}",
        if identical { "identical" } else { "differs" }
    );
    println!("  cycles                 {cycles}");
    println!("  inputs fed             {inputs}");
}

/// `config_path`: the global `--config`, when given (`cfg` is it loaded).
pub fn run(cfg: &Config, config_path: Option<&Path>, args: &ReplayArgs) -> anyhow::Result<()> {
    if args.file.extension().is_some_and(|e| e == "bag") {
        return vessel::run(cfg, config_path, args);
    }
    let name = args.file.display().to_string();
    let bytes = std::fs::read(&args.file).with_context(|| name.clone())?;
    let meta = drivers::ros::usv_node::record::metadata(&bytes).with_context(|| name.clone())?;
    match meta.get("node").map(String::as_str) {
        Some(drivers::ros::commander::record::NODE) => {
            commander::run(cfg, config_path, args, &bytes)
        }
        _ => vessel::run(cfg, config_path, args),
    }
}

/// The configuration to replay on: `--config`'s, else the record's.
fn config(
    cfg: &Config,
    config_path: Option<&Path>,
    recorded: Option<&String>,
) -> anyhow::Result<Config> {
    Ok(match (config_path, recorded) {
        (None, Some(text)) => Config::from_toml_str(text, "the record's configuration")?,
        _ => cfg.clone(),
    })
}

fn config_name(config_path: Option<&Path>) -> String {
    config_path.map_or_else(|| "recorded".into(), |p| p.display().to_string())
}

fn out_dir(args: &ReplayArgs) -> PathBuf {
    args.out.clone().unwrap_or_else(|| {
        args.file
            .parent()
            .unwrap_or_else(|| Path::new("."))
            .join("replay")
    })
}
