//! `tether-team sim`: one mission on the simulated team, with the paper's
//! figures, plots, the MCAP log and a summary.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, ValueEnum};
use config::Config;
use drivers::mavlink::{load_key, LinkUrl, MavlinkConfig, MavlinkUav};
use mission::{Mission, Mode};
use runner::{run_mission, RunOptions, RunResult};

use crate::plot;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Default)]
pub enum ModeArg {
    #[default]
    Team,
    UsvOnly,
}

/// Which world the runs meet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Default)]
pub enum WorldArg {
    /// Calm, and equal to the controller's model: the paper's setting.
    #[default]
    Nominal,
    /// Waves, wind, current, model error, sensor latency and biases, the
    /// UAV's estimate and an off-path start, drawn per seed from the
    /// configuration's `[field]` (default: a harbour with RTK sensors).
    Field,
    /// The same from the fixed open-water preset (sea state 2, plain
    /// receivers, the UAV on standalone GNSS): the stress case.
    FieldRough,
}

impl From<WorldArg> for runner::WorldKind {
    fn from(w: WorldArg) -> Self {
        match w {
            WorldArg::Nominal => runner::WorldKind::Nominal,
            WorldArg::Field => runner::WorldKind::Field,
            WorldArg::FieldRough => runner::WorldKind::FieldRough,
        }
    }
}

impl From<ModeArg> for Mode {
    fn from(m: ModeArg) -> Mode {
        match m {
            ModeArg::Team => Mode::Team,
            ModeArg::UsvOnly => Mode::UsvOnly,
        }
    }
}

#[derive(Debug, Args, Clone, Default)]
pub struct SimArgs {
    /// Mission file (TOML); the paper's circle when absent.
    pub mission: Option<PathBuf>,
    /// Instead of a file: `experiment paper`'s random mission of this seed
    /// (its runs are `random-<seed>` in runs.jsonl, seeds from 1000; pass the
    /// same `--seed` to repeat the run exactly).
    #[arg(long, conflicts_with = "mission")]
    pub random_mission: Option<u64>,
    #[arg(long, value_enum, default_value_t = ModeArg::Team)]
    pub mode: ModeArg,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output directory: run.mcap, plots, summary.json.
    #[arg(long, default_value = "out/sim")]
    pub out: PathBuf,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// SITL mode: a real MAVLink vehicle replaces the simulated UAV
    /// (`udpin:0.0.0.0:14540` for PX4 SITL, `udpout:HOST:PORT`, `tcpout:...`,
    /// `serial:PATH:BAUD`). Runs in real time, team mode; the tethers' pull is
    /// not applied to that vehicle.
    #[arg(long)]
    pub uav_link: Option<String>,
    /// MAVLink 2 signing key file (32 bytes or 64 hex digits); unsigned
    /// frames are then refused.
    #[arg(long, requires = "uav_link")]
    pub uav_key: Option<PathBuf>,
    /// Arm the vehicle once OFFBOARD is accepted.
    #[arg(long, requires = "uav_link")]
    pub uav_arm: bool,
    /// Control on the simulator's ground truth instead of the estimators
    /// on the simulated GNSS, IMU and tracker (for comparison).
    #[arg(long)]
    pub ideal_state: bool,
    #[arg(long, value_enum, default_value_t = WorldArg::Nominal)]
    pub world: WorldArg,
    /// Instead of `--world`: the nominal world with one field factor alone
    /// at the top of its range (its name as `experiment sensitivity` lists it).
    #[arg(long, conflicts_with = "world")]
    pub only: Option<String>,
    /// With `--world field`/`field-rough`: that world of `--seed` with one
    /// factor left out (nominal there): what the factor costs in this draw.
    #[arg(long, conflicts_with = "only")]
    pub without: Option<String>,
}

/// A field factor's index by its name, or an error listing them.
fn factor_named(name: &str) -> anyhow::Result<usize> {
    let factors = sim_backend::field::FACTORS;
    factors.iter().position(|f| f.name == name).ok_or_else(|| {
        let names: Vec<_> = factors.iter().map(|f| f.name).collect();
        anyhow::anyhow!("no field factor {name:?}; there are {names:?}")
    })
}

pub fn run(cfg: &Config, a: &SimArgs) -> anyhow::Result<()> {
    let mission = match (&a.mission, a.random_mission) {
        (Some(p), _) => Mission::load(p)?,
        (None, Some(seed)) => runner::missions::random_mission(seed),
        (None, None) => Mission::paper_circle(),
    };
    let out = if a.out.as_os_str().is_empty() {
        PathBuf::from("out/sim")
    } else {
        a.out.clone()
    };
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let mut opts = RunOptions::new(a.mode.into(), a.seed);
    opts.log_path = Some(out.join("run.mcap"));
    opts.ideal_state = a.ideal_state;
    opts.world = a.world.into();
    if let Some(name) = &a.only {
        opts.world = runner::WorldKind::Only {
            factor: factor_named(name)?,
            u: [1.0; 3],
        };
    }
    if let Some(name) = &a.without {
        let rough = match a.world {
            WorldArg::Field => false,
            WorldArg::FieldRough => true,
            WorldArg::Nominal => anyhow::bail!("--without needs --world field or field-rough"),
        };
        opts.world = runner::WorldKind::FieldWithout {
            rough,
            factor: factor_named(name)?,
        };
    }
    // A progress bar on a terminal; none with --json or when piped.
    let bar = (!a.json && std::io::stderr().is_terminal()).then(|| {
        let b = indicatif::ProgressBar::new(1000);
        b.set_style(
            indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {percent}% ({elapsed})")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b.set_message(format!("{} ({})", mission.name, Mode::from(a.mode).name()));
        b
    });
    if let Some(b) = bar.clone() {
        opts.progress = Some(std::sync::Arc::new(move |f: f64| {
            b.set_position(std::time::Duration::from_secs_f64(f.clamp(0.0, 1.0) * 1000.0).as_secs())
        }));
    }
    let r = match &a.uav_link {
        None => run_mission(cfg, &mission, &opts)?,
        Some(url) => {
            let mut c = MavlinkConfig::from_settings(&config::UavLinkConfig {
                url: url.parse::<LinkUrl>()?,
                ..cfg.uav_link.clone()
            });
            c.link.arm = a.uav_arm;
            c.link.require_px4 = false;
            if let Some(k) = &a.uav_key {
                c.signing = Some((load_key(k)?, 1, true));
            }
            let mut uav = MavlinkUav::connect(c)?;
            // The simulated boat's GNSS shares the world's datum.
            let datum = geodesy::LocalDatum::from_config(&cfg.sensors.gnss.datum);
            let given = hal::AmslPosition::from_slice(&cfg.uav_link.origin);
            let placed = uav.place_origin(datum, given, cfg.uav_link.connect_timeout_s)?;
            tracing::info!(?placed, "PX4 local origin placed");
            let r = runner::run_mission_with_uav(cfg, &mission, &opts, &mut uav)?;
            tracing::info!(stats = ?uav.stats(), "MAVLink link");
            r
        }
    };
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    std::fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(&r.summary)?,
    )?;
    write_plots(&out, &r.samples)?;
    write_csv(&out.join("samples.csv"), &r)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r.summary)?);
    } else {
        print_summary(&r, &out);
    }
    Ok(())
}

fn opt(v: Option<f64>, unit: &str) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{x:.2} {unit}"))
}

fn print_summary(r: &RunResult, out: &Path) {
    let s = &r.summary;
    println!(
        "{} ({}), {} world, {:.1} s simulated, {:.0}x real time",
        s.mission, s.mode, s.world, s.duration_s, s.real_time_factor
    );
    if let Some(f) = &s.failure {
        println!(
            "  FAILED                  at {:.1} s: {} (the run ended there)",
            f.t_s, f.detail
        );
    }
    println!(
        "  distance to reference   mean {:.3} m, max {:.3} m",
        s.mean_distance_m, s.max_distance_m
    );
    println!("  approach time           {}", opt(s.approach_time_s, "s"));
    println!("  recovery time           {}", opt(s.recovery_time_s, "s"));
    println!(
        "  tethers slack           {:.1} % of ticks ({} after the approach)",
        100.0 * s.slack_fraction,
        s.slack_fraction_after_approach
            .map_or_else(|| "-".into(), |f| format!("{:.1} %", 100.0 * f))
    );
    println!(
        "  boat astern             {:.1} % of ticks",
        100.0 * s.usv_astern_fraction
    );
    println!(
        "  UAV lowest              {}",
        opt(s.uav_min_altitude_m, "m")
    );
    println!(
        "  MPC solve               median {:.0} us, p99 {:.0} us, {:.1} iterations, {} fallback ticks",
        s.mpc_median_us, s.mpc_p99_us, s.mpc_iterations_mean, s.fallbacks
    );
    match (s.object_estimate_rms_m, s.usv_estimate_rms_m) {
        (Some(o), Some(u)) => println!(
            "  state                   estimated (error RMS object {o:.2} m, USV {u:.2} m)"
        ),
        _ => println!("  state                   {}", s.state),
    }
    if s.faults_injected > 0 {
        let rejoined = r
            .events
            .iter()
            .any(|(_, e)| *e == runner::RunEvent::Loop(mission::Event::Rejoined));
        println!(
            "  faults                  {} injected (events in run.mcap, /tether_team/events){}",
            s.faults_injected,
            if rejoined {
                "; the UAV rejoined after its link came back"
            } else {
                ""
            }
        );
    }
    if s.degraded_to_usv_only {
        println!("  the UAV was lost: the team went on as USV-only");
    }
    if s.stops > 0 {
        println!("  stopped {} time(s) for want of a state", s.stops);
    }
    println!(
        "  the paper's means       circle 0.32 m (team) / 1.15 m (USV only); line 0.08 / 0.09 m"
    );
    println!("  wrote                   {}/{{run.mcap, summary.json, samples.csv, trajectory.svg, distance.svg, velocities.svg, tensions.svg}}", out.display());
}

/// The 10 Hz samples, for spreadsheets and scripts.
fn write_csv(path: &Path, r: &RunResult) -> anyhow::Result<()> {
    let mut t = String::from("t_s,distance_m,ref_x,ref_y,object_x,object_y,usv_x,usv_y,usv_yaw,uav_x,uav_y,uav_z,usv_tension_n,uav_tension_n,mpc_solve_us,usv_surge_m_s\n");
    for s in &r.samples {
        let u = s.uav.unwrap_or([f64::NAN; 3]);
        t.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            s.t_s,
            s.distance_m,
            s.reference[0],
            s.reference[1],
            s.object[0],
            s.object[1],
            s.usv[0],
            s.usv[1],
            s.usv[2],
            u[0],
            u[1],
            u[2],
            s.usv_tension_n,
            s.uav_tension_n,
            s.mpc_solve_us,
            s.usv_surge_m_s
        ));
    }
    std::fs::write(path, t).with_context(|| format!("writing {}", path.display()))
}

/// The run's plots (top view, distance, speeds, tensions) from its samples.
pub fn write_plots(out: &Path, s: &[record::Sample]) -> anyhow::Result<()> {
    let mut xy = vec![
        (
            "reference",
            s.iter().map(|x| (x.reference[0], x.reference[1])).collect(),
        ),
        (
            "object",
            s.iter().map(|x| (x.object[0], x.object[1])).collect(),
        ),
        ("USV", s.iter().map(|x| (x.usv[0], x.usv[1])).collect()),
    ];
    if s.iter().any(|x| x.uav.is_some()) {
        xy.push((
            "UAV",
            s.iter()
                .filter_map(|x| x.uav.map(|u| (u[0], u[1])))
                .collect(),
        ));
    }
    plot::xy(&out.join("trajectory.svg"), "Top view (ENU)", &xy)?;
    plot::time_series(
        &out.join("distance.svg"),
        &[plot::Panel {
            title: "object to reference (m)",
            series: vec![(
                "distance",
                s.iter().map(|x| (x.t_s, x.distance_m)).collect(),
            )],
        }],
    )?;
    let mut speeds = vec![
        (
            "object",
            s.iter().map(|x| (x.t_s, x.object_speed_m_s)).collect(),
        ),
        ("USV", s.iter().map(|x| (x.t_s, x.usv_speed_m_s)).collect()),
    ];
    if s.iter().any(|x| x.uav_speed_m_s.is_some()) {
        speeds.push((
            "UAV",
            s.iter()
                .filter_map(|x| x.uav_speed_m_s.map(|v| (x.t_s, v)))
                .collect(),
        ));
    }
    plot::time_series(
        &out.join("velocities.svg"),
        &[plot::Panel {
            title: "speed (m/s)",
            series: speeds,
        }],
    )?;
    plot::time_series(
        &out.join("tensions.svg"),
        &[plot::Panel {
            title: "tether tension (N)",
            series: vec![
                (
                    "USV tether",
                    s.iter().map(|x| (x.t_s, x.usv_tension_n)).collect(),
                ),
                (
                    "UAV tether",
                    s.iter().map(|x| (x.t_s, x.uav_tension_n)).collect(),
                ),
            ],
        }],
    )?;
    Ok(())
}
