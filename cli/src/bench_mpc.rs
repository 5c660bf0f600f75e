//! `bench mpc`: one fixed sequence of QPs from a closed-loop run, replayed
//! through our solver path and exported for OSQP (PyPI `osqp`), both compared
//! with a tight clarabel solve of the identical problems.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use clap::Args;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SupportedConeT};
use config::{Config, PredictionModel, QpSolver};
use hal::{EnuPoint, EnuVector, ThrustCommand, Uav, UavSetpoint, UsvThrusters};
use hal::{TeamState, UavKinematics};
use serde::Serialize;
use sim_backend::{InitialState, Presence, Sim, World};
use team_mpc::backend::split::SplitQp;
use team_mpc::backend::{Limits, QpBackend, SolveStatus};
use team_mpc::{ReferencePoint, TeamMpc, THRUST_UNIT_N};

use crate::alloc_count::allocations;

#[derive(Debug, Args)]
pub struct MpcBenchArgs {
    /// Steps in the MPC horizon.
    #[arg(long, default_value_t = 40)]
    horizon: usize,
    /// Control ticks (10 Hz) recorded from the closed-loop run.
    #[arg(long, default_value_t = 600)]
    ticks: usize,
    /// Python with the `osqp` package (default: .venv-bench/bin/python, made by scripts/bench-setup).
    #[arg(long)]
    python: Option<PathBuf>,
    /// Skip OSQP (ours only).
    #[arg(long)]
    no_osqp: bool,
    /// Skip the tight reference solves (no first-input comparison).
    #[arg(long)]
    no_tight: bool,
    /// Where the exported QPs go.
    #[arg(long, default_value = "target/bench-mpc")]
    dir: PathBuf,
    #[arg(long)]
    json: bool,
}

/// The paper's circle: radius 20 m about the origin from (0, -20), counter-clockwise, 1 m/s.
fn circle(t: f64) -> ReferencePoint {
    let at = |t: f64| {
        let a = -std::f64::consts::FRAC_PI_2 + t / 20.0;
        (
            EnuPoint::new(20.0 * a.cos(), 20.0 * a.sin(), 0.0),
            EnuVector::new(-a.sin(), a.cos(), 0.0),
        )
    };
    let (position, velocity) = at(t);
    // The boat's place, as the mission loop gives it: 6.45 m further on.
    ReferencePoint {
        position,
        velocity,
        ahead: Some(at(t + 6.45)),
    }
}

fn team_state(w: &World) -> TeamState {
    TeamState {
        uav: Some(UavKinematics {
            position: w.uav_position(),
            velocity: w.uav_velocity(),
        }),
        ..runner::team_state(w)
    }
}

/// A plain closed loop on ground truth (not the mission loop: no USV
/// controller, no estimators): the MPC's first thrust straight to the
/// thrusters, its first UAV waypoint as the setpoint. It only has to produce
/// realistic QPs, the same in every run.
fn record(cfg: &Config, ticks: usize) -> anyhow::Result<Vec<(TeamState, Vec<ReferencePoint>)>> {
    let start = circle(0.0);
    let init = InitialState::towing(cfg, start.position, 0.0, 2.3, 0.05);
    let sim = Sim::new(World::new(cfg, Presence::ALL, &init).map_err(anyhow::Error::new)?);
    let mut uav = sim.uav();
    let mut thrusters = sim.thrusters();
    let limits = thrusters.limits();
    let hold = sim.world().uav_position();
    for _ in 0..30 {
        uav.send_setpoint(&UavSetpoint::hold_at(hold))?;
        sim.world().run_for(0.05);
    }
    uav.request_offboard()?;
    let mut mpc = TeamMpc::new(cfg, true)?;
    let dt = cfg.mpc.dt_s;

    let mut out = Vec::with_capacity(ticks);
    for k in 0..ticks {
        let t = k as f64 * dt;
        let state = team_state(&sim.world());
        let reference: Vec<ReferencePoint> =
            mpc.stage_times().iter().map(|&s| circle(t + s)).collect();
        let plan = mpc.solve(&state, &reference)?;
        let thrust = ThrustCommand {
            port_n: limits.clamp(plan.thrust.port_n),
            starboard_n: limits.clamp(plan.thrust.starboard_n),
        };
        let wp = plan.uav_trajectory.first().copied();
        thrusters.set_thrust(thrust)?;
        if let Some(wp) = wp {
            uav.send_setpoint(&UavSetpoint {
                position: wp.position,
                velocity: Some(wp.velocity),
                acceleration: Some(wp.acceleration),
                yaw_rad: None,
            })?;
        }
        sim.world().run_for(dt);
        out.push((state, reference));
    }
    Ok(out)
}

#[derive(Debug, Serialize)]
struct Timing {
    median_us: f64,
    p99_us: f64,
    max_us: f64,
}

fn timing(mut v: Vec<f64>) -> Timing {
    v.sort_by(f64::total_cmp);
    // Nearest-rank percentile.
    let at = |per_mille: usize| {
        let i = (v.len().saturating_sub(1) * per_mille + 500) / 1000;
        v.get(i).copied().unwrap_or(f64::NAN)
    };
    Timing {
        median_us: at(500),
        p99_us: at(990),
        max_us: at(1000),
    }
}

#[derive(Debug, Serialize)]
struct Ours {
    median_us: f64,
    p99_us: f64,
    max_us: f64,
    iterations_median: u32,
    iterations_mean: f64,
    iterations_max: u32,
    solver_only_median_us: f64,
    fallbacks: u64,
    allocations_per_tick: f64,
}

/// One solver's replay of the recorded ticks: timing of the whole
/// `TeamMpc::solve`, and each tick's first input (QP units).
fn replay(
    cfg: &Config,
    recorded: &[(TeamState, Vec<ReferencePoint>)],
    after_tick: &mut dyn FnMut(&TeamMpc) -> anyhow::Result<()>,
) -> anyhow::Result<(Ours, Vec<Vec<f64>>)> {
    let mut mpc = TeamMpc::new(cfg, true)?;
    let mut wall = Vec::with_capacity(recorded.len());
    let mut solver_only = Vec::with_capacity(recorded.len());
    let mut iters = Vec::with_capacity(recorded.len());
    let mut firsts = Vec::with_capacity(recorded.len());
    let mut allocs = 0_u64;
    for (state, reference) in recorded {
        let before = allocations();
        let t = Instant::now();
        let out = mpc.solve(state, reference)?;
        let dt_us = t.elapsed().as_secs_f64() * 1e6;
        allocs += allocations() - before;
        wall.push(dt_us);
        solver_only.push(out.solve_time_us);
        iters.push(out.iterations);
        firsts.push(mpc.first_input().to_vec());
        after_tick(&mpc)?;
    }
    iters.sort_unstable();
    let tw = timing(wall);
    let ts = timing(solver_only);
    let stats = mpc.stats();
    Ok((
        Ours {
            median_us: tw.median_us,
            p99_us: tw.p99_us,
            max_us: tw.max_us,
            iterations_median: iters.get(iters.len() / 2).copied().unwrap_or(0),
            iterations_mean: iters.iter().map(|&i| f64::from(i)).sum::<f64>()
                / iters.len().max(1) as f64,
            iterations_max: iters.last().copied().unwrap_or(0),
            solver_only_median_us: ts.median_us,
            fallbacks: stats.shifted_fallbacks + stats.safe_fallbacks,
            allocations_per_tick: allocs as f64 / recorded.len().max(1) as f64,
        },
        firsts,
    ))
}

#[derive(Debug, Serialize)]
struct Report {
    horizon: usize,
    qps: usize,
    variables: serde_json::Value,
    constraints: serde_json::Value,
    /// The solvers compared on the paper's model (clarabel has no
    /// taut-tether rows)...
    riccati: Ours,
    clarabel: Ours,
    clarabel_over_riccati_median: f64,
    /// ...and ours on the default taut-tether model, its own closed loop.
    riccati_taut_tether: Ours,
    taut_tether_over_paper_median: f64,
    taut_tether_max_first_input_diff: serde_json::Value,
    osqp: Option<serde_json::Value>,
    max_first_input_diff: serde_json::Value,
}

fn first_input_diff(a: &[f64], b: &[f64]) -> (f64, f64) {
    let mut t: f64 = 0.0;
    let mut acc: f64 = 0.0;
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        if i < 2 {
            t = t.max((x - y).abs() * THRUST_UNIT_N);
        } else {
            acc = acc.max((x - y).abs());
        }
    }
    (t, acc)
}

pub fn run(cfg: &Config, a: &MpcBenchArgs) -> anyhow::Result<()> {
    let mut cfg = cfg.clone();
    cfg.mpc.horizon = a.horizon;
    cfg.validate().map_err(|p| {
        anyhow::anyhow!(
            "{}",
            p.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join("; ")
        )
    })?;
    let (riccati_taut_tether, tether_diff) = taut_tether(&cfg, a.ticks)?;
    // The solver comparison: the paper's model, which both solvers take.
    cfg.mpc.model = PredictionModel::Paper;
    cfg.mpc.weights = config::StateWeights::paper();
    cfg.mpc.los_lookahead_m = 8.0;
    cfg.mpc.tether_band_m = 0.3;
    cfg.mpc.solver_warm_floor = 0.3;
    cfg.mpc.solver_tolerance = 1e-5;
    let recorded = record(&cfg, a.ticks)?;
    std::fs::create_dir_all(&a.dir)?;

    // Replay through both solvers: the same calls, in the same order, each
    // from a fresh MPC, one after the other in this run.
    let mut cfg_clarabel = cfg.clone();
    cfg_clarabel.mpc.solver = QpSolver::Clarabel;
    let mut cfg_riccati = cfg.clone();
    cfg_riccati.mpc.solver = QpSolver::Riccati;
    let mut tight_first = Vec::with_capacity(recorded.len());
    let mut qp_file = std::io::BufWriter::new(std::fs::File::create(a.dir.join("qps.f64"))?);
    let mut header = None;
    let mut export = |mpc: &TeamMpc| -> anyhow::Result<()> {
        let snap = mpc.snapshot().context("the clarabel MPC gives its QP")?;
        let (off, len) = snap.first_input;
        if a.no_tight {
            tight_first.push(mpc.first_input().to_vec());
        } else {
            tight_first.push(
                tight_solve(&snap)?
                    .get(off..off + len)
                    .map(<[f64]>::to_vec)
                    .unwrap_or_default(),
            );
        }
        if header.is_none() {
            header = Some(serde_json::json!({
                "n": snap.n, "m": snap.b.len(), "m_eq": snap.m_eq,
                "first_input": [off, len],
                "P": {"indptr": snap.p.colptr, "indices": snap.p.rowval, "data": snap.p.nzval},
                "A": {"indptr": snap.a.colptr, "indices": snap.a.rowval},
                "a_nnz": snap.a.nzval.len(),
            }));
        }
        for v in snap.a.nzval.iter().chain(&snap.q).chain(&snap.b) {
            qp_file.write_all(&v.to_le_bytes())?;
        }
        Ok(())
    };
    let (clarabel, clarabel_first) = replay(&cfg_clarabel, &recorded, &mut export)?;
    qp_file.flush()?;
    let (riccati, riccati_first) = replay(&cfg_riccati, &recorded, &mut |_| Ok(()))?;
    let header = header.context("no QP recorded")?;
    let (n_vars, n_rows) = (header["n"].clone(), header["m"].clone());
    std::fs::write(a.dir.join("header.json"), serde_json::to_vec(&header)?)?;

    let worst = |firsts: &[Vec<f64>]| {
        let mut d = (0.0_f64, 0.0_f64);
        for (o, t) in firsts.iter().zip(&tight_first) {
            let x = first_input_diff(o, t);
            d = (d.0.max(x.0), d.1.max(x.1));
        }
        serde_json::json!({"thrust_n": d.0, "uav_acceleration_m_s2": d.1})
    };
    let mut osqp = None;
    let mut d_osqp = None;
    if !a.no_osqp {
        let (report, firsts) = run_osqp(&a.dir, a.python.as_deref(), recorded.len())?;
        d_osqp = Some(worst(&firsts));
        osqp = Some(report);
    }
    let report = Report {
        horizon: a.horizon,
        qps: recorded.len(),
        variables: n_vars,
        constraints: n_rows,
        clarabel_over_riccati_median: clarabel.median_us / riccati.median_us,
        taut_tether_over_paper_median: riccati_taut_tether.median_us / riccati.median_us,
        riccati_taut_tether,
        taut_tether_max_first_input_diff: tether_diff,
        riccati,
        clarabel,
        osqp,
        max_first_input_diff: serde_json::json!({
            "against": "clarabel 1e-10 with iterative refinement, same QPs",
            "riccati": worst(&riccati_first),
            "clarabel": worst(&clarabel_first),
            "osqp": d_osqp,
        }),
    };
    let _ = a.json;
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}

fn tight_solve(s: &team_mpc::QpSnapshot) -> anyhow::Result<Vec<f64>> {
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(300)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .tol_ktratio(1e-8)
        .iterative_refinement_enable(true)
        .build()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let cones = [
        SupportedConeT::ZeroConeT(s.m_eq),
        SupportedConeT::NonnegativeConeT(s.b.len() - s.m_eq),
    ];
    let mut solver = DefaultSolver::new(&s.p, &s.q, &s.a, &s.b, &cones, settings)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    solver.solve();
    Ok(solver.solution.x.clone())
}

fn run_osqp(
    dir: &Path,
    python: Option<&Path>,
    count: usize,
) -> anyhow::Result<(serde_json::Value, Vec<Vec<f64>>)> {
    let py = python
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(".venv-bench/bin/python"));
    if !py.exists() {
        bail!(
            "{} not found: run scripts/bench-setup (a venv with PyPI's osqp), or pass --python, or --no-osqp",
            py.display()
        );
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/osqp_replay.py");
    let out = std::process::Command::new(&py)
        .arg(&script)
        .arg(dir)
        .arg(count.to_string())
        .output()
        .with_context(|| format!("running {}", script.display()))?;
    if !out.status.success() {
        bail!(
            "osqp replay failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout)?;
    let firsts = v["first_inputs"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|r| {
                    r.as_array()
                        .map(|x| x.iter().filter_map(serde_json::Value::as_f64).collect())
                        .unwrap_or_default()
                })
                .collect()
        })
        .unwrap_or_default();
    let mut report = v;
    if let Some(o) = report.as_object_mut() {
        o.remove("first_inputs");
    }
    Ok((report, firsts))
}

/// The taut-tether model (the default) on its own closed loop, ours only:
/// timing, and each tick's first input against the same QP solved to 1e-10
/// (a separate replay: the second solve is not timed).
fn taut_tether(cfg: &Config, ticks: usize) -> anyhow::Result<(Ours, serde_json::Value)> {
    let mut cfg_tether = cfg.clone();
    cfg_tether.mpc.model = PredictionModel::TautTether;
    cfg_tether.mpc.solver = QpSolver::Riccati;
    let tether_recorded = record(&cfg_tether, ticks)?;
    let (riccati_taut_tether, _) = replay(&cfg_tether, &tether_recorded, &mut |_| Ok(()))?;
    let tight = Limits {
        tolerance: 1e-10,
        max_iterations: 200,
        ..Limits::from_config(&cfg_tether.mpc)
    };
    let mut reference: Option<SplitQp> = None;
    let (mut worst, mut unsolved) = ((0.0_f64, 0.0_f64), 0_u32);
    let mut check = |mpc: &TeamMpc| -> anyhow::Result<()> {
        let r = match &mut reference {
            Some(r) => r,
            None => reference.insert(SplitQp::new(mpc.qp(), &tight).map_err(anyhow::Error::msg)?),
        };
        if r.solve(mpc.qp()).status != SolveStatus::Solved {
            unsolved += 1;
        }
        let (mut x, mut u) = ([0.0; 16], [0.0; 5]);
        r.stage(0, &mut x, &mut u);
        let d = first_input_diff(mpc.first_input(), &u);
        worst = (worst.0.max(d.0), worst.1.max(d.1));
        Ok(())
    };
    replay(&cfg_tether, &tether_recorded, &mut check)?;
    let tether_diff = serde_json::json!({
        "against": "ours at 1e-10, each tick's same QP",
        "thrust_n": worst.0, "uav_acceleration_m_s2": worst.1,
        "reference_not_solved": unsolved,
    });
    Ok((riccati_taut_tether, tether_diff))
}
