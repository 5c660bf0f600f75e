//! The scripted open-loop tow: the simulated physics with no controller (a
//! check of the world on its own).
//! The boat runs at constant thrust; the UAV is streamed setpoints that keep
//! it on its tether circle behind and to the left of the object, just taut.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use config::Config;
use hal::{EnuPoint, EnuVector, ThrustCommand, Uav, UavSetpoint, UsvThrusters};
use serde::Serialize;
use sim_backend::{InitialState, Presence, Sim, World};

use crate::plot;

#[derive(Debug, Args, Clone)]
pub struct TowArgs {
    /// Simulated duration, s.
    #[arg(long, default_value_t = 60.0)]
    pub duration: f64,
    /// Thrust of each thruster, N.
    #[arg(long, default_value_t = 120.0)]
    pub thrust: f64,
    /// Output directory for plots and the log.
    #[arg(long, default_value = "out/tow")]
    pub out: PathBuf,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

impl Default for TowArgs {
    fn default() -> Self {
        TowArgs {
            duration: 60.0,
            thrust: 120.0,
            out: PathBuf::from("out/tow"),
            json: false,
        }
    }
}

/// One logged instant (10 Hz).
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    pub t_s: f64,
    pub object: EnuPoint,
    pub object_speed_m_s: f64,
    pub usv: EnuPoint,
    pub usv_speed_m_s: f64,
    pub uav: EnuPoint,
    pub uav_speed_m_s: f64,
    pub usv_tension_n: f64,
    pub uav_tension_n: f64,
    pub draft_m: f64,
}

#[derive(Debug, Serialize)]
pub struct TowSummary {
    pub duration_s: f64,
    pub thrust_per_thruster_n: f64,
    pub physics_step_s: f64,
    /// Means over the last third of the run (steady tow).
    pub usv_speed_m_s: f64,
    pub object_speed_m_s: f64,
    pub usv_tether_tension_mean_n: f64,
    pub usv_tether_tension_max_n: f64,
    pub uav_tether_tension_mean_n: f64,
    pub uav_tether_tension_max_n: f64,
    pub object_draft_mean_m: f64,
    pub object_draft_min_m: f64,
    pub object_draft_max_m: f64,
    pub uav_min_altitude_m: f64,
    pub wall_s: f64,
    pub real_time_factor: f64,
}

/// Elevation of the UAV's tether above the horizontal, rad.
const UAV_ELEVATION_RAD: f64 = 0.45;
/// Bearing of the UAV from the object relative to the tow direction, rad (behind, to the left).
const UAV_BEARING_RAD: f64 = 2.6;

/// Where the UAV is told to be: on its tether's sphere, 1 % past taut, so it leans on it.
fn uav_station(cfg: &Config, object: EnuPoint, tow_yaw: f64) -> EnuPoint {
    let l = cfg.tethers.uav.length_m * 1.01;
    let (se, ce) = UAV_ELEVATION_RAD.sin_cos();
    let b = tow_yaw + UAV_BEARING_RAD;
    EnuPoint::new(
        object.x + l * ce * b.cos(),
        object.y + l * ce * b.sin(),
        object.z + l * se,
    )
}

/// Sets up the tow; the same scenario is the benchmark's workload.
pub fn setup(cfg: &Config) -> anyhow::Result<Sim> {
    let mut init = InitialState::towing(cfg, EnuPoint::new(0.0, 0.0, 0.0), 0.0, 0.0, 0.1);
    init.uav_position = uav_station(cfg, init.object_position, 0.0);
    let world = World::new(cfg, Presence::ALL, &init).map_err(anyhow::Error::new)?;
    Ok(Sim::new(world))
}

/// Runs the scripted tow for `duration` s, calling `each` at 10 Hz.
pub fn drive(
    sim: &Sim,
    thrust_n: f64,
    duration: f64,
    mut each: impl FnMut(&World),
) -> anyhow::Result<()> {
    let mut uav = sim.uav();
    let mut thrusters = sim.thrusters();
    let cfg = sim.world().config().clone();
    let cmd = ThrustCommand {
        port_n: thrust_n,
        starboard_n: thrust_n,
    };
    let mut offboard = false;
    let ticks = (duration * 20.0).round().max(0.0);
    let mut k = 0.0;
    while k < ticks {
        // 20 Hz: UAV setpoint, and every other tick the thrusters and a log sample.
        let (object, v_obj) = {
            let w = sim.world();
            (w.object_position(), w.object_velocity())
        };
        let station = uav_station(&cfg, object, 0.0);
        uav.send_setpoint(&UavSetpoint {
            position: station,
            velocity: Some(EnuVector::new(v_obj.x, v_obj.y, 0.0)),
            acceleration: None,
            yaw_rad: None,
        })
        .context("UAV setpoint")?;
        if !offboard && k >= 30.0 {
            uav.request_offboard().context("UAV offboard")?;
            offboard = true;
        }
        if k % 2.0 == 0.0 {
            thrusters.set_thrust(cmd).context("thrust")?;
            each(&sim.world());
        }
        sim.world().run_for(0.05);
        k += 1.0;
    }
    Ok(())
}

pub fn run(cfg: &Config, args: &TowArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.duration.is_finite() && args.duration > 0.0,
        "--duration must be a positive number of seconds"
    );
    let sim = setup(cfg)?;
    let mut log = Vec::new();
    let wall = Instant::now();
    drive(&sim, args.thrust, args.duration, |w| {
        let t = w.tensions();
        log.push(Sample {
            t_s: w.time().as_secs_f64(),
            object: w.object_position(),
            object_speed_m_s: w.object_velocity().horizontal_norm(),
            usv: {
                let p = w.usv_pose();
                EnuPoint::new(p.x_m, p.y_m, 0.0)
            },
            usv_speed_m_s: w.usv_velocity().horizontal_norm(),
            uav: w.uav_position(),
            uav_speed_m_s: w.uav_velocity().norm(),
            usv_tension_n: t.usv.tension_n,
            uav_tension_n: t.uav.tension_n,
            draft_m: w.object_draft_m(),
        });
    })?;
    let wall_s = wall.elapsed().as_secs_f64();
    let summary = summarise(cfg, args, &log, wall_s);
    write_outputs(&args.out, &log)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print_summary(&summary, &args.out);
    }
    Ok(())
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0.0), |(s, n), x| (s + x, n + 1.0));
    if n > 0.0 {
        s / n
    } else {
        f64::NAN
    }
}

fn summarise(cfg: &Config, args: &TowArgs, log: &[Sample], wall_s: f64) -> TowSummary {
    let steady: Vec<&Sample> = log
        .iter()
        .filter(|s| s.t_s >= args.duration * 2.0 / 3.0)
        .collect();
    let max = |f: fn(&Sample) -> f64| steady.iter().map(|s| f(s)).fold(f64::MIN, f64::max);
    TowSummary {
        duration_s: args.duration,
        thrust_per_thruster_n: args.thrust,
        physics_step_s: cfg.sim.physics_step_s,
        usv_speed_m_s: mean(steady.iter().map(|s| s.usv_speed_m_s)),
        object_speed_m_s: mean(steady.iter().map(|s| s.object_speed_m_s)),
        usv_tether_tension_mean_n: mean(steady.iter().map(|s| s.usv_tension_n)),
        usv_tether_tension_max_n: max(|s| s.usv_tension_n),
        uav_tether_tension_mean_n: mean(steady.iter().map(|s| s.uav_tension_n)),
        uav_tether_tension_max_n: max(|s| s.uav_tension_n),
        object_draft_mean_m: mean(log.iter().map(|s| s.draft_m)),
        object_draft_min_m: log.iter().map(|s| s.draft_m).fold(f64::MAX, f64::min),
        object_draft_max_m: log.iter().map(|s| s.draft_m).fold(f64::MIN, f64::max),
        uav_min_altitude_m: log.iter().map(|s| s.uav.z).fold(f64::MAX, f64::min),
        wall_s,
        real_time_factor: args.duration / wall_s.max(1e-9),
    }
}

fn print_summary(s: &TowSummary, out: &Path) {
    println!(
        "open-loop tow, {:.0} s, {:.0} N per thruster (physics step {} s)",
        s.duration_s, s.thrust_per_thruster_n, s.physics_step_s
    );
    println!(
        "  steady speed     boat {:.2} m/s, object {:.2} m/s",
        s.usv_speed_m_s, s.object_speed_m_s
    );
    println!(
        "  tether tension   USV mean {:.1} N (max {:.1}), UAV mean {:.1} N (max {:.1})",
        s.usv_tether_tension_mean_n,
        s.usv_tether_tension_max_n,
        s.uav_tether_tension_mean_n,
        s.uav_tether_tension_max_n
    );
    println!(
        "  object draft     mean {:.1} mm (min {:.1}, max {:.1})",
        s.object_draft_mean_m * 1e3,
        s.object_draft_min_m * 1e3,
        s.object_draft_max_m * 1e3
    );
    println!("  UAV lowest       {:.2} m", s.uav_min_altitude_m);
    println!(
        "  wall time        {:.3} s ({:.0}x real time)",
        s.wall_s, s.real_time_factor
    );
    println!(
        "  wrote            {}/{{trajectory.svg, tow.svg, tow.csv}}",
        out.display()
    );
}

fn write_outputs(out: &Path, log: &[Sample]) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut csv = String::from(
        "t_s,object_x_m,object_y_m,object_z_m,object_speed_m_s,usv_x_m,usv_y_m,usv_speed_m_s,uav_x_m,uav_y_m,uav_z_m,uav_speed_m_s,usv_tension_n,uav_tension_n,object_draft_m\n",
    );
    for s in log {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            s.t_s,
            s.object.x,
            s.object.y,
            s.object.z,
            s.object_speed_m_s,
            s.usv.x,
            s.usv.y,
            s.usv_speed_m_s,
            s.uav.x,
            s.uav.y,
            s.uav.z,
            s.uav_speed_m_s,
            s.usv_tension_n,
            s.uav_tension_n,
            s.draft_m
        ));
    }
    let csv_path = out.join("tow.csv");
    std::fs::write(&csv_path, csv).with_context(|| format!("writing {}", csv_path.display()))?;
    plot::xy(
        &out.join("trajectory.svg"),
        "Open-loop tow, top view (ENU)",
        &[
            (
                "object",
                log.iter().map(|s| (s.object.x, s.object.y)).collect(),
            ),
            ("USV", log.iter().map(|s| (s.usv.x, s.usv.y)).collect()),
            ("UAV", log.iter().map(|s| (s.uav.x, s.uav.y)).collect()),
        ],
    )?;
    plot::time_series(
        &out.join("tow.svg"),
        &[
            plot::Panel {
                title: "speed (m/s)",
                series: vec![
                    (
                        "object",
                        log.iter().map(|s| (s.t_s, s.object_speed_m_s)).collect(),
                    ),
                    (
                        "USV",
                        log.iter().map(|s| (s.t_s, s.usv_speed_m_s)).collect(),
                    ),
                    (
                        "UAV",
                        log.iter().map(|s| (s.t_s, s.uav_speed_m_s)).collect(),
                    ),
                ],
            },
            plot::Panel {
                title: "tether tension (N)",
                series: vec![
                    (
                        "USV tether",
                        log.iter().map(|s| (s.t_s, s.usv_tension_n)).collect(),
                    ),
                    (
                        "UAV tether",
                        log.iter().map(|s| (s.t_s, s.uav_tension_n)).collect(),
                    ),
                ],
            },
            plot::Panel {
                title: "object draft (m)",
                series: vec![("draft", log.iter().map(|s| (s.t_s, s.draft_m)).collect())],
            },
        ],
    )?;
    Ok(())
}
