//! `bench mpc`: for each prediction model, one fixed sequence of QPs from a
//! closed-loop run, replayed through our solver path. Every tick's QP, the
//! one our MPC built, is also solved by clarabel (at 1e-8, timed; and at
//! 1e-12, the reference, its status checked) and exported for
//! the PyPI peers (OSQP, HPIPM through CasADi, PIQP: `scripts/qp_peers.py`);
//! our split's problems are exported for HPIPM's own C API (`bench_hpipm`).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use clap::Args;
use config::{Config, PredictionModel, QpSolver};
use hal::{EnuPoint, EnuVector, ThrustCommand, Uav, UavSetpoint, UsvThrusters};
use hal::{TeamState, UavKinematics};
use serde::Serialize;
use sim_backend::{ForcePulse, InitialState, Presence, Sim, World};
use team_mpc::backend::clarabel::ClarabelQp;
use team_mpc::backend::split::SplitQp;
use team_mpc::backend::{Limits, QpBackend, SolveStatus};
use team_mpc::{ReferencePoint, TeamMpc, THRUST_UNIT_N};

use crate::alloc_count::allocations;

/// The reference solve's tolerance. At 1e-10 clarabel's first inputs were up
/// to 5e-4 (QP units) off the optimum that HPIPM and clarabel at 1e-12 agree
/// on to 1e-6: the objective is flat enough that its gap hides them.
const REFERENCE_TOLERANCE: f64 = 1e-12;
use crate::bench_hpipm;

#[derive(Debug, Args)]
pub struct MpcBenchArgs {
    /// Steps in the MPC horizon.
    #[arg(long, default_value_t = 40)]
    horizon: usize,
    /// Control ticks (10 Hz) recorded from the closed-loop run.
    #[arg(long, default_value_t = 600)]
    ticks: usize,
    /// Python with the peers (default: .venv-bench/bin/python, made by scripts/bench-setup).
    #[arg(long)]
    python: Option<PathBuf>,
    /// Skip the PyPI peers (ours and clarabel only).
    #[arg(long, alias = "no-osqp")]
    no_peers: bool,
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
/// realistic QPs, the same in every run; halfway, the paper's hit (1 kN for
/// 0.5 s, from the right) throws the object so that lines go slack.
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
        if k == ticks / 2 {
            hit(&sim, t);
        }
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

/// The paper's disturbance on the object, outwards on the circle at `t`.
fn hit(sim: &Sim, t: f64) {
    let a = -std::f64::consts::FRAC_PI_2 + t / 20.0;
    let now = sim.world().time();
    let half_s = std::time::Duration::from_millis(500);
    sim.world().add_object_force_pulse(ForcePulse {
        start: now,
        end: now.saturating_add(half_s),
        force_n: EnuVector::new(1000.0 * a.cos(), 1000.0 * a.sin(), 0.0),
    });
}

#[derive(Debug, Serialize)]
pub(crate) struct Timing {
    pub median_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
}

pub(crate) fn timing(mut v: Vec<f64>) -> Timing {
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

/// A peer's figures on the same QPs, beside ours.
#[derive(Debug, Serialize)]
struct Peer {
    median_us: f64,
    p99_us: f64,
    max_us: f64,
    iterations_median: u32,
    iterations_max: u32,
    statuses: serde_json::Map<String, serde_json::Value>,
    first_input_diff: Diff,
    median_over_riccati: f64,
    p99_over_riccati: f64,
    settings: String,
}

/// Largest first-input difference from the reference over the ticks.
#[derive(Debug, Default, Clone, Copy, Serialize)]
pub(crate) struct Diff {
    pub thrust_n: f64,
    pub uav_acceleration_m_s2: f64,
    /// The tick where the thrust differs most.
    pub worst_tick: usize,
}

impl Diff {
    pub(crate) fn over(firsts: &[Vec<f64>], reference: &[Vec<f64>]) -> Diff {
        let mut d = Diff::default();
        for (k, (o, t)) in firsts.iter().zip(reference).enumerate() {
            let (thrust, acc) = first_input_diff(o, t);
            if thrust > d.thrust_n || !thrust.is_finite() {
                d.thrust_n = thrust;
                d.worst_tick = k;
            }
            d.uav_acceleration_m_s2 = d.uav_acceleration_m_s2.max(acc);
        }
        d
    }
}

/// One prediction model's run: ours, and the peers on the same QPs.
#[derive(Debug, Serialize)]
struct ModelReport {
    variables: usize,
    constraints: usize,
    riccati: Ours,
    first_input_diff: Diff,
    /// Ticks whose reference did not report Solved (compared anyway).
    reference_not_solved: u32,
    /// Ticks with a line's tension row open (slack: the placeholder bound).
    ticks_with_a_line_open: u32,
    /// Ours on the recorded problems at several tolerances, solve only, in
    /// a tight loop (as HPIPM's C harness runs).
    riccati_same_qps: Vec<bench_hpipm::Run>,
    peers: serde_json::Map<String, serde_json::Value>,
}

#[derive(Debug, Serialize)]
struct Report {
    horizon: usize,
    qps: usize,
    against: &'static str,
    paper: ModelReport,
    taut_tether: ModelReport,
    /// The headline figures of both models, as in each model's report.
    riccati: serde_json::Value,
    riccati_taut_tether: serde_json::Value,
    max_first_input_diff: serde_json::Value,
    peers: serde_json::Value,
}

fn first_input_diff(a: &[f64], b: &[f64]) -> (f64, f64) {
    if a.len() != b.len() {
        return (f64::INFINITY, f64::INFINITY);
    }
    let mut t: f64 = 0.0;
    let mut acc: f64 = 0.0;
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let d = (x - y).abs();
        if i < 2 {
            t = t.max(if d.is_nan() {
                f64::INFINITY
            } else {
                d * THRUST_UNIT_N
            });
        } else {
            acc = acc.max(if d.is_nan() { f64::INFINITY } else { d });
        }
    }
    (t, acc)
}

/// The paper's model with the weights tuned for it (`configs/paper.toml`).
fn paper_config(cfg: &Config) -> Config {
    let mut c = cfg.clone();
    c.mpc.model = PredictionModel::Paper;
    c.mpc.weights = config::StateWeights::paper();
    c.mpc.los_lookahead_m = 8.0;
    c.mpc.tether_band_m = 0.3;
    c.mpc.solver_warm_floor = 0.3;
    c
}

pub fn run(cfg: &Config, a: &MpcBenchArgs) -> anyhow::Result<()> {
    let mut cfg = cfg.clone();
    cfg.mpc.horizon = a.horizon;
    cfg.mpc.solver = QpSolver::Riccati;
    cfg.mpc.model = PredictionModel::TautTether;
    cfg.validate().map_err(|p| {
        anyhow::anyhow!(
            "{}",
            p.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join("; ")
        )
    })?;
    let paper = model_run(&paper_config(&cfg), a, "paper")?;
    let taut_tether = model_run(&cfg, a, "taut_tether")?;
    let mut peers = serde_json::Map::new();
    for (model, r) in [("paper", &paper), ("taut_tether", &taut_tether)] {
        for (name, p) in &r.peers {
            let e = peers
                .entry(name.clone())
                .or_insert_with(|| serde_json::json!({}));
            e[model] = p.clone();
        }
    }
    let report = Report {
        horizon: a.horizon,
        qps: a.ticks,
        against:
            "clarabel at 1e-12 with iterative refinement, on each tick's QP as our MPC built it",
        riccati: serde_json::to_value(&paper.riccati)?,
        riccati_taut_tether: serde_json::to_value(&taut_tether.riccati)?,
        max_first_input_diff: serde_json::json!({
            "riccati": paper.first_input_diff,
            "riccati_taut_tether": taut_tether.first_input_diff,
            "reference_not_solved": paper.reference_not_solved + taut_tether.reference_not_solved,
        }),
        peers: serde_json::Value::Object(peers),
        paper,
        taut_tether,
    };
    let _ = a.json;
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}

/// One model: record its closed loop, replay it through ours with every
/// tick's QP also solved by clarabel and exported, then the PyPI peers.
fn model_run(cfg: &Config, a: &MpcBenchArgs, name: &str) -> anyhow::Result<ModelReport> {
    let recorded = record(cfg, a.ticks)?;
    let dir = a.dir.join(name);
    std::fs::create_dir_all(&dir)?;
    // Clarabel at the tolerance that brings its first input within 1 N.
    let clarabel = Limits {
        tolerance: 1e-8,
        ..Limits::from_config(&cfg.mpc)
    };
    let mut side = SideSolves::new(&dir, clarabel)?;
    let (riccati, firsts) = replay(cfg, &recorded, &mut |mpc| side.tick(mpc))?;
    let (variables, constraints) = side.finish(&dir)?;
    let reference = std::mem::take(&mut side.reference);
    std::fs::write(dir.join("reference.json"), serde_json::to_vec(&reference)?)?;
    let limits = Limits::from_config(&cfg.mpc);
    let riccati_same_qps = bench_hpipm::ours_on(&side.qps, &limits, &reference)?;
    let mut peers = serde_json::Map::new();
    let clarabel = peer_report(side.clarabel_json(), &riccati, &reference)?;
    peers.insert("clarabel".into(), clarabel);
    if !a.no_peers {
        let py = python_of(a.python.as_deref())?;
        let out = run_peers(&dir, &py, recorded.len())?;
        for (peer, v) in out {
            peers.insert(peer, peer_report(v, &riccati, &reference)?);
        }
        let mut hp =
            bench_hpipm::report(&dir, &py, &reference, &riccati_same_qps, limits.tolerance)?;
        hp["median_over_riccati"] =
            (hp["median_us"].as_f64().unwrap_or(f64::NAN) / riccati.median_us).into();
        hp["p99_over_riccati"] =
            (hp["p99_us"].as_f64().unwrap_or(f64::NAN) / riccati.p99_us).into();
        peers.insert("hpipm_c".into(), hp);
    }
    Ok(ModelReport {
        variables,
        constraints,
        first_input_diff: Diff::over(&firsts, &reference),
        reference_not_solved: side.not_solved,
        ticks_with_a_line_open: side.line_open,
        riccati_same_qps,
        riccati,
        peers,
    })
}

/// Clarabel on our MPC's QP each tick, both set up once and updated in place:
/// at 1e-8 (timed) and at 1e-12 (the reference); the QP exported.
struct SideSolves {
    limits: Limits,
    clarabel: Option<ClarabelQp>,
    /// The same back-end at the reference tolerance (its settings refine).
    tight: Option<ClarabelQp>,
    qp_file: std::io::BufWriter<std::fs::File>,
    header: Option<serde_json::Value>,
    /// Every tick's QP, for ours in a tight loop at other tolerances.
    qps: Vec<team_mpc::qp::TickQp>,
    /// Our split's problems, exported for the HPIPM harness.
    ocp: Option<(SplitQp, Vec<std::io::BufWriter<std::fs::File>>)>,
    dir: PathBuf,
    reference: Vec<Vec<f64>>,
    not_solved: u32,
    line_open: u32,
    firsts: Vec<Vec<f64>>,
    times: Vec<f64>,
    iterations: Vec<u32>,
    statuses: serde_json::Map<String, serde_json::Value>,
}

impl SideSolves {
    fn new(dir: &Path, limits: Limits) -> anyhow::Result<Self> {
        Ok(SideSolves {
            limits,
            clarabel: None,
            tight: None,
            qp_file: std::io::BufWriter::new(std::fs::File::create(dir.join("qps.f64"))?),
            header: None,
            qps: Vec::new(),
            ocp: None,
            dir: dir.to_path_buf(),
            reference: Vec::new(),
            not_solved: 0,
            line_open: 0,
            firsts: Vec::new(),
            times: Vec::new(),
            iterations: Vec::new(),
            statuses: serde_json::Map::new(),
        })
    }

    fn tick(&mut self, mpc: &TeamMpc) -> anyhow::Result<()> {
        let c = match &mut self.clarabel {
            Some(c) => c,
            None => self
                .clarabel
                .insert(ClarabelQp::new(mpc.qp(), &self.limits).map_err(anyhow::Error::msg)?),
        };
        if mpc
            .qp()
            .tension_rows_active()
            .is_some_and(|a| a.contains(&false))
        {
            self.line_open += 1;
        }
        let t = Instant::now();
        let solve = c.solve(mpc.qp());
        self.times.push(t.elapsed().as_secs_f64() * 1e6);
        self.iterations.push(solve.iterations);
        let n = self.statuses.entry(solve.status.name()).or_insert(0.into());
        *n = (n.as_u64().unwrap_or(0) + 1).into();
        let mut x = [0.0; 16];
        let mut u = vec![0.0; mpc.first_input().len()];
        c.stage(0, &mut x, &mut u);
        self.firsts.push(u.clone());
        let snap = c.sparse();
        let tight_limits = Limits {
            tolerance: REFERENCE_TOLERANCE,
            max_iterations: 300,
            ..self.limits
        };
        let r = match &mut self.tight {
            Some(r) => r,
            None => self
                .tight
                .insert(ClarabelQp::new(mpc.qp(), &tight_limits).map_err(anyhow::Error::msg)?),
        };
        self.not_solved += u32::from(r.solve(mpc.qp()).status != SolveStatus::Solved);
        r.stage(0, &mut x, &mut u);
        self.reference.push(u);
        let (off, len) = snap.first_input;
        if self.header.is_none() {
            self.header = Some(serde_json::json!({
                "n": snap.n, "m": snap.b.len(), "m_eq": snap.m_eq,
                "first_input": [off, len],
                "nx": snap.nx, "nu": snap.nu, "stage_start": snap.stage_start,
                "P": {"indptr": snap.p.colptr, "indices": snap.p.rowval, "data": snap.p.nzval},
                "A": {"indptr": snap.a.colptr, "indices": snap.a.rowval},
                "a_nnz": snap.a.nzval.len(),
            }));
        }
        for v in snap.a.nzval.iter().chain(&snap.q).chain(&snap.b) {
            self.qp_file.write_all(&v.to_le_bytes())?;
        }
        self.qps.push(mpc.qp().clone());
        self.export_ocp(mpc)
    }

    /// The tick's problem as our split poses it (`ocp{part}.txt` once, then
    /// `ocp{part}.f64` per tick: team_mpc::backend::export).
    fn export_ocp(&mut self, mpc: &TeamMpc) -> anyhow::Result<()> {
        let (split, files) = match &mut self.ocp {
            Some(o) => o,
            None => {
                let mut split = SplitQp::new(mpc.qp(), &self.limits).map_err(anyhow::Error::msg)?;
                let mut files = Vec::new();
                for (p, part) in split.export(mpc.qp()).iter().enumerate() {
                    std::fs::write(self.dir.join(format!("ocp{p}.txt")), &part.shape)?;
                    let f = std::fs::File::create(self.dir.join(format!("ocp{p}.f64")))?;
                    files.push(std::io::BufWriter::new(f));
                }
                self.ocp.insert((split, files))
            }
        };
        for (part, file) in split.export(mpc.qp()).iter().zip(files.iter_mut()) {
            for v in &part.values {
                file.write_all(&v.to_le_bytes())?;
            }
        }
        Ok(())
    }

    /// Writes the header; returns (variables, constraints).
    fn finish(&mut self, dir: &Path) -> anyhow::Result<(usize, usize)> {
        self.qp_file.flush()?;
        for f in self.ocp.iter_mut().flat_map(|(_, f)| f.iter_mut()) {
            f.flush()?;
        }
        let header = self.header.take().context("no QP recorded")?;
        std::fs::write(dir.join("header.json"), serde_json::to_vec(&header)?)?;
        let size = |k: &str| {
            header[k]
                .as_u64()
                .and_then(|v| usize::try_from(v).ok())
                .unwrap_or(0)
        };
        Ok((size("n"), size("m")))
    }

    /// Clarabel's figures in the peers' shape.
    fn clarabel_json(&mut self) -> serde_json::Value {
        let t = timing(std::mem::take(&mut self.times));
        self.iterations.sort_unstable();
        let it = &self.iterations;
        serde_json::json!({
            "median_us": t.median_us, "p99_us": t.p99_us, "max_us": t.max_us,
            "iterations_median": it.get(it.len() / 2).copied().unwrap_or(0),
            "iterations_max": it.last().copied().unwrap_or(0),
            "statuses": std::mem::take(&mut self.statuses),
            "settings": format!("tolerance {:e}, set up once, updated in place (no warm start in clarabel)", self.limits.tolerance),
            "first_inputs": std::mem::take(&mut self.firsts),
        })
    }
}

/// A peer's raw figures (with its `first_inputs`) into [`Peer`].
fn peer_report(
    mut v: serde_json::Value,
    ours: &Ours,
    reference: &[Vec<f64>],
) -> anyhow::Result<serde_json::Value> {
    let firsts: Vec<Vec<f64>> =
        serde_json::from_value(v["first_inputs"].take()).context("a peer's first inputs")?;
    let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    let count = |k: &str| {
        v[k].as_u64()
            .and_then(|x| u32::try_from(x).ok())
            .unwrap_or(0)
    };
    let peer = Peer {
        median_us: f("median_us"),
        p99_us: f("p99_us"),
        max_us: f("max_us"),
        iterations_median: count("iterations_median"),
        iterations_max: count("iterations_max"),
        statuses: v["statuses"].as_object().cloned().unwrap_or_default(),
        first_input_diff: Diff::over(&firsts, reference),
        median_over_riccati: f("median_us") / ours.median_us,
        p99_over_riccati: f("p99_us") / ours.p99_us,
        settings: v["settings"].as_str().unwrap_or_default().to_string(),
    };
    let mut out = serde_json::to_value(peer)?;
    if let Some(version) = v.get("version") {
        out["version"] = version.clone();
    }
    Ok(out)
}

/// The peers' Python, which must exist (with the HPIPM harness beside it).
fn python_of(python: Option<&Path>) -> anyhow::Result<PathBuf> {
    let py = python
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(".venv-bench/bin/python"));
    for need in [&py, &bench_hpipm::harness()] {
        if !need.exists() {
            bail!(
                "{} not found: run scripts/bench-setup (a venv with PyPI's osqp, casadi, piqp, clarabel and HPIPM's C harness), or pass --python, or --no-peers",
                need.display()
            );
        }
    }
    Ok(py)
}

/// The PyPI peers on the exported QPs: name -> raw figures.
fn run_peers(
    dir: &Path,
    py: &Path,
    count: usize,
) -> anyhow::Result<serde_json::Map<String, serde_json::Value>> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/qp_peers.py");
    let mut cmd = std::process::Command::new(py);
    cmd.arg(&script).arg(dir).arg(count.to_string());
    match bench_hpipm::json_of(cmd, &script)? {
        serde_json::Value::Object(m) => Ok(m),
        _ => bail!("peer replay: not a JSON object"),
    }
}
