//! The MPC: reference shaping, QP assembly, solve, fallbacks, output.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use config::{Config, QpSolver};
use hal::frame::wrap_angle;
use hal::{EnuPoint, EnuVector, TeamState, ThrustCommand};
use nalgebra::{DMatrix, SMatrix};

use crate::model::{
    continuous, discrete_fixed, discrete_pair, discretise, ix, Dims, DiscreteModel, ModelParams,
    TetherLink, THRUST_UNIT_N,
};
use crate::ocp::{OcpSettings, OcpStatus};
use crate::riccati::{RiccatiQp, Tick};
use crate::sparse::Assembler;

/// The object's reference at one step of the horizon.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferencePoint {
    pub position: EnuPoint,
    pub velocity: EnuVector,
    /// The path a boat-to-object distance further on (position, velocity):
    /// where the boat should be. `None`: that distance straight ahead.
    pub ahead: Option<(EnuPoint, EnuVector)>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UsvWaypoint {
    /// Time after the tick, s.
    pub t_s: f64,
    pub position: EnuPoint,
    pub yaw_rad: f64,
    pub velocity: EnuVector,
    pub surge_m_s: f64,
    pub yaw_rate_rad_s: f64,
    /// The thrust planned over the interval that ends here, N.
    pub thrust: ThrustCommand,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UavWaypoint {
    pub t_s: f64,
    pub position: EnuPoint,
    pub velocity: EnuVector,
    /// Planned acceleration over the interval that ends here.
    pub acceleration: EnuVector,
}

/// How a tick's command was obtained when the solver did not give one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FallbackKind {
    /// The previous plan, shifted by the ticks since it was made.
    ShiftedPlan,
    /// No plan to shift: thrust zero, the UAV holds where it is.
    Safe,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MpcStatus {
    Solved,
    /// Solved to reduced accuracy; used.
    AlmostSolved,
    Fallback(FallbackKind),
}

/// The MPC's answer for one tick.
#[derive(Debug, Clone, PartialEq)]
pub struct MpcOutput {
    pub thrust: ThrustCommand,
    /// The UAV's first planned acceleration, world ENU (zero in usv-only).
    pub uav_acceleration: EnuVector,
    pub usv_trajectory: Vec<UsvWaypoint>,
    /// Empty in usv-only mode.
    pub uav_trajectory: Vec<UavWaypoint>,
    pub object_prediction: Vec<EnuPoint>,
    pub status: MpcStatus,
    /// The solver's own verdict, as text (`Solved`, `MaxIterations`...).
    pub solver_status: &'static str,
    pub iterations: u32,
    pub solve_time_us: f64,
    /// Largest slack used by the soft constraints (m or m/s).
    pub max_slack: f64,
}

/// Counters over the MPC's life.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MpcStats {
    pub ticks: u64,
    pub shifted_fallbacks: u64,
    pub safe_fallbacks: u64,
    pub slack_ticks: u64,
}

#[derive(Debug, thiserror::Error)]
pub enum MpcError {
    #[error("state has a non-finite value in {0}")]
    InvalidState(&'static str),
    #[error("reference is empty or non-finite")]
    InvalidReference,
    #[error("the state has no UAV but the MPC was built for the team (or the reverse)")]
    ModeMismatch,
    #[error("invalid configuration: {0}")]
    Config(String),
    #[error("solver set-up failed: {0}")]
    Setup(String),
}

/// One QP as handed to the solver: for exporting and replaying.
#[derive(Debug, Clone)]
pub struct QpSnapshot {
    pub n: usize,
    pub m_eq: usize,
    pub p: CscMatrix<f64>,
    pub q: Vec<f64>,
    pub a: CscMatrix<f64>,
    pub b: Vec<f64>,
    /// Offset of the first input in the variable vector, and its length.
    pub first_input: (usize, usize),
}

/// Index of variables and rows.
#[derive(Debug, Clone, Copy)]
struct Layout {
    n: usize,
    /// Velocity bounds apply at every `every`-th stage (and the last).
    every: usize,
    nx: usize,
    nu: usize,
    stage: usize,
    vars: usize,
    eq_rows: usize,
    rows: usize,
}

const NS: usize = 2;

impl Layout {
    fn new(dims: Dims, n: usize, every: usize) -> Self {
        let stage = dims.nu + dims.nx + NS;
        let every = every.max(1);
        let mut ineq = 0;
        for k in 0..n {
            ineq += 2 * dims.nu + if dims.with_uav { 4 } else { 0 } + NS;
            if k % every == every - 1 || k + 1 == n {
                ineq += if dims.with_uav { 6 } else { 0 } + 4;
            }
        }
        Layout {
            n,
            every,
            nx: dims.nx,
            nu: dims.nu,
            stage,
            vars: n * stage,
            eq_rows: n * dims.nx,
            rows: n * dims.nx + ineq,
        }
    }
    /// Whether stage k carries the velocity bounds.
    fn bounded(&self, k: usize) -> bool {
        k % self.every == self.every - 1 || k + 1 == self.n
    }
    fn u(&self, k: usize) -> usize {
        k * self.stage
    }
    /// State x_{k+1}.
    fn x(&self, k: usize) -> usize {
        k * self.stage + self.nu
    }
    fn s(&self, k: usize) -> usize {
        k * self.stage + self.nu + self.nx
    }
}

/// The frame of one tick: world axes rotated by the USV's heading, origin at the object.
#[derive(Debug, Clone, Copy)]
struct Frame {
    origin: EnuPoint,
    yaw: f64,
    c: f64,
    s: f64,
}

impl Frame {
    fn new(origin: EnuPoint, yaw: f64) -> Self {
        let (s, c) = yaw.sin_cos();
        Frame { origin, yaw, c, s }
    }
    fn vec_in(&self, x: f64, y: f64) -> [f64; 2] {
        [self.c * x + self.s * y, -self.s * x + self.c * y]
    }
    fn point_in(&self, p: EnuPoint) -> [f64; 2] {
        self.vec_in(p.x - self.origin.x, p.y - self.origin.y)
    }
    fn vec_out(&self, v: [f64; 2]) -> [f64; 2] {
        [self.c * v[0] - self.s * v[1], self.s * v[0] + self.c * v[1]]
    }
    fn point_out(&self, v: [f64; 2], z: f64) -> EnuPoint {
        let w = self.vec_out(v);
        EnuPoint::new(self.origin.x + w[0], self.origin.y + w[1], z)
    }
}

/// The team MPC. Build once; call [`TeamMpc::solve`] every control period.
pub struct TeamMpc {
    cfg: Config,
    dims: Dims,
    params: ModelParams,
    lay: Layout,
    /// Control period (first stage length), s.
    dt: f64,
    /// Length of each stage, s, and the time at its end.
    steps: Vec<f64>,
    times: Vec<f64>,
    solver: DefaultSolver<f64>,
    /// The Riccati solver; `None` runs clarabel.
    riccati: Option<RiccatiQp>,
    /// A copy solving each tick's QP again to 1e-10 (benchmarks only), and
    /// its first input (QP units).
    reference: Option<Box<RiccatiQp>>,
    reference_first: Vec<f64>,
    /// The latest solution in clarabel's variable layout (either solver).
    z: Vec<f64>,
    r_diag: Vec<f64>,
    stage_w: Vec<f64>,
    model_of: Vec<usize>,
    bounded: Vec<bool>,
    a_asm: Assembler,
    a_nz: Vec<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    p_csc: CscMatrix<f64>,
    a_pattern: Vec<(usize, usize)>,
    b_pattern: Vec<(usize, usize)>,
    q_diag: Vec<f64>,
    w_diag: Vec<f64>,
    last_input: Vec<f64>,
    prev: Option<MpcOutput>,
    prev_age: usize,
    out: MpcOutput,
    stats: MpcStats,
    ref_buf: Vec<f64>,
    normals: Vec<[f64; 2]>,
    radii: Vec<f64>,
    x0: Vec<f64>,
    umin: Vec<f64>,
    umax: Vec<f64>,
    /// Altitude band of the UAV above the object's centre, m.
    alt_band: (f64, f64),
    /// The object's drag secant: N/(m/s), plus N/(m/s) per m/s of speed.
    object_drag: (f64, f64),
}

impl std::fmt::Debug for TeamMpc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TeamMpc")
            .field("dims", &self.dims)
            .field("horizon", &self.lay.n)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

fn settings(cfg: &Config, tight: bool) -> Result<DefaultSettings<f64>, MpcError> {
    let tol = if tight {
        1e-10
    } else {
        cfg.mpc.solver_tolerance
    };
    DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(if tight {
            200
        } else {
            cfg.mpc.solver_max_iterations
        })
        .tol_gap_abs(tol)
        .tol_gap_rel(tol)
        .tol_feas(tol)
        .tol_ktratio(if tight { 1e-8 } else { 1e-6 })
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .iterative_refinement_enable(tight)
        .build()
        .map_err(|e| MpcError::Setup(e.to_string()))
}

fn pattern_of(m: &DMatrix<f64>) -> Vec<(usize, usize)> {
    let mut p = Vec::new();
    for i in 0..m.nrows() {
        for j in 0..m.ncols() {
            if m[(i, j)].abs() > 1e-14 {
                p.push((i, j));
            }
        }
    }
    p
}

impl TeamMpc {
    /// `with_uav` false gives the usv-only baseline: the same MPC without the UAV.
    pub fn new(cfg: &Config, with_uav: bool) -> Result<TeamMpc, MpcError> {
        Self::build(cfg, with_uav, false)
    }

    /// The same QP solved to 1e-10 with iterative refinement: the reference
    /// that benchmarks compare first inputs against.
    pub fn new_tight(cfg: &Config, with_uav: bool) -> Result<TeamMpc, MpcError> {
        Self::build(cfg, with_uav, true)
    }

    fn build(cfg: &Config, with_uav: bool, tight: bool) -> Result<TeamMpc, MpcError> {
        cfg.validate().map_err(|p| {
            MpcError::Config(
                p.iter()
                    .map(|x| x.to_string())
                    .collect::<Vec<_>>()
                    .join("; "),
            )
        })?;
        // The boat alone runs on its own model and tuning.
        let own;
        let cfg = if with_uav {
            cfg
        } else {
            own = Config {
                mpc: cfg.mpc.for_usv_only(),
                ..cfg.clone()
            };
            &own
        };
        let dims = Dims::new(with_uav);
        let params = ModelParams::from_config(cfg);
        let n = cfg.mpc.horizon;
        let lay = Layout::new(dims, n, cfg.mpc.state_bounds_every);
        let dt = cfg.mpc.dt_s;
        let steps: Vec<f64> = (0..n)
            .map(|k| {
                if k < cfg.mpc.fine_steps {
                    dt
                } else {
                    cfg.mpc.coarse_dt_s
                }
            })
            .collect();
        let times: Vec<f64> = steps
            .iter()
            .scan(0.0, |t, h| {
                *t += h;
                Some(*t)
            })
            .collect();
        // Structural patterns from a generic linearisation (all couplings present).
        let (ac, bc) = continuous(&params, dims, [1.0, 0.5, 0.2]);
        let (ad, bd) = discretise(&ac, &bc, dt);
        let a_pattern = pattern_of(&ad);
        let b_pattern = pattern_of(&bd);
        let models = Models {
            fine: discrete_fixed(&params, dims, [1.0, 0.5, 0.2], dt),
            coarse: discrete_fixed(&params, dims, [1.0, 0.5, 0.2], cfg.mpc.coarse_dt_s),
            fine_steps: cfg.mpc.fine_steps,
        };

        let (q_diag, r_diag, w_diag) = weights(cfg, dims);
        let p_csc = build_p(&lay, &q_diag, &r_diag, &w_diag, cfg, &steps);

        let alt_band = altitude_band(cfg);
        let mut mpc_normals = vec![[-1.0, 0.0]; n];
        let radii = vec![band_radius(cfg, 0.5 * (alt_band.0 + alt_band.1)); n];
        let mut a_asm = Assembler::new(lay.rows, lay.vars);
        fill_a(
            &mut a_asm,
            &lay,
            dims,
            &models,
            &a_pattern,
            &b_pattern,
            &mpc_normals,
        );
        let a_csc = a_asm.build();
        let a_nz = a_csc.nzval.clone();
        let q = vec![0.0; lay.vars];
        let b = vec![0.0; lay.rows];
        let cones = [
            SupportedConeT::ZeroConeT(lay.eq_rows),
            SupportedConeT::NonnegativeConeT(lay.rows - lay.eq_rows),
        ];
        let solver = DefaultSolver::new(&p_csc, &q, &a_csc, &b, &cones, settings(cfg, tight)?)
            .map_err(|e| MpcError::Setup(e.to_string()))?;
        mpc_normals.clear();
        mpc_normals.resize(n, [-1.0, 0.0]);
        let bounded: Vec<bool> = (0..n).map(|k| lay.bounded(k)).collect();
        let riccati = match cfg.mpc.solver {
            QpSolver::Clarabel => None,
            QpSolver::Riccati => Some(
                RiccatiQp::new(
                    dims,
                    n,
                    &bounded,
                    (&a_pattern, &b_pattern),
                    params.tether.is_some(),
                    OcpSettings {
                        max_iterations: if tight {
                            200
                        } else {
                            cfg.mpc.solver_max_iterations
                        },
                        tolerance: if tight {
                            1e-10
                        } else {
                            cfg.mpc.solver_tolerance
                        },
                        slack_l1: cfg.mpc.slack_l1,
                        slack_l2: 2.0 * cfg.mpc.slack_l2,
                        warm_floor: cfg.mpc.solver_warm_floor,
                    },
                    &warm_sources(&steps, dt),
                )
                .map_err(MpcError::Setup)?,
            ),
        };
        let stage_w = (0..n).map(|k| stage_weight(cfg, &steps, k)).collect();
        let model_of = (0..n)
            .map(|k| usize::from(k >= cfg.mpc.fine_steps))
            .collect();
        Ok(TeamMpc {
            cfg: cfg.clone(),
            dims,
            params,
            lay,
            dt,
            steps,
            times,
            solver,
            riccati,
            reference: None,
            reference_first: Vec::new(),
            z: vec![0.0; lay.vars],
            r_diag,
            stage_w,
            model_of,
            bounded,
            a_asm,
            a_nz,
            q,
            b,
            p_csc,
            a_pattern,
            b_pattern,
            q_diag,
            w_diag,
            last_input: vec![0.0; dims.nu],
            prev: None,
            prev_age: 0,
            out: empty_output(n, with_uav),
            stats: MpcStats::default(),
            ref_buf: vec![0.0; n * dims.nx],
            normals: mpc_normals,
            radii,
            x0: vec![0.0; dims.nx],
            umin: input_bounds(cfg, dims).0,
            umax: input_bounds(cfg, dims).1,
            alt_band,
            object_drag: cfg.object.drag_at_rest(&cfg.physics),
        })
    }

    pub fn horizon(&self) -> usize {
        self.lay.n
    }
    /// Times after the tick at which the stages end, s: where the object
    /// reference must be sampled for [`TeamMpc::solve`].
    pub fn stage_times(&self) -> &[f64] {
        &self.times
    }
    pub fn with_uav(&self) -> bool {
        self.dims.with_uav
    }
    pub fn stats(&self) -> MpcStats {
        self.stats
    }
    /// The UAV's altitude band above the object's centre (no-lift condition), m.
    pub fn altitude_band_m(&self) -> (f64, f64) {
        self.alt_band
    }

    /// The variable vector of the latest solve (QP units), in clarabel's
    /// layout whichever solver ran.
    pub fn last_solution(&self) -> &[f64] {
        &self.z
    }

    /// Benchmarks: from now on each tick's QP is solved a second time, to
    /// 1e-10, after the real solve (whose answer is the one used); the
    /// second answer's first input is [`TeamMpc::reference_first_input`].
    /// Riccati path only; a no-op on clarabel's.
    pub fn enable_reference_solves(&mut self) {
        if let Some(r) = &self.riccati {
            let mut copy = Box::new(r.clone());
            copy.set_limits(1e-10, 200);
            self.reference = Some(copy);
        }
    }

    /// The tight solve's first input of the latest tick, QP units (empty
    /// unless enabled).
    pub fn reference_first_input(&self) -> &[f64] {
        &self.reference_first
    }

    /// The QP of the latest tick as clarabel saw it, for export (allocates;
    /// not for the control path). `None` unless the MPC runs clarabel.
    pub fn snapshot(&self) -> Option<QpSnapshot> {
        if self.riccati.is_some() {
            return None;
        }
        let mut a = self.a_asm.clone().build();
        a.nzval.copy_from_slice(&self.a_nz);
        Some(QpSnapshot {
            n: self.lay.vars,
            m_eq: self.lay.eq_rows,
            p: self.p_csc.clone(),
            q: self.q.clone(),
            a,
            b: self.b.clone(),
            first_input: (self.lay.u(0), self.lay.nu),
        })
    }

    /// Solves the tick. `reference` gives the object's reference at the
    /// [`TeamMpc::stage_times`] after now (the last is repeated if it is shorter).
    pub fn solve(
        &mut self,
        state: &TeamState,
        reference: &[ReferencePoint],
    ) -> Result<&MpcOutput, MpcError> {
        check_state(state)?;
        if reference.is_empty()
            || reference.iter().any(|r| {
                !(r.position.is_finite()
                    && r.velocity.is_finite()
                    && r.ahead.is_none_or(|(p, v)| p.is_finite() && v.is_finite()))
            })
        {
            return Err(MpcError::InvalidReference);
        }
        if state.uav.is_some() != self.dims.with_uav {
            return Err(MpcError::ModeMismatch);
        }
        self.stats.ticks += 1;
        let frame = Frame::new(state.object_position, state.usv.yaw_rad);
        self.initial_state(state, &frame);
        self.linearise_band(state, &frame);
        let nu = [
            state.usv.surge_m_s,
            state.usv.sway_m_s,
            state.usv.yaw_rate_rad_s,
        ];
        if self.cfg.mpc.slack_aware_coupling {
            self.params.usv_coupling = self.usv_coupling(state);
            self.params.uav_coupling = self.uav_coupling(state);
        }
        if self.params.tether.is_some() {
            self.linearise_tethers(state, &frame);
        }
        let (fine, coarse) = discrete_pair(
            &self.params,
            self.dims,
            nu,
            self.dt,
            self.cfg.mpc.coarse_dt_s,
        );
        let models = Models {
            fine,
            coarse,
            fine_steps: self.cfg.mpc.fine_steps,
        };
        self.fill_reference(state, reference, &frame);
        let started = hal::Stopwatch::start();
        let (status, iterations, usable) = if self.riccati.is_some() {
            let (status, iterations) = self.solve_riccati(&models, state);
            (status, iterations, status == SolverStatus::Solved)
        } else {
            match self.solve_clarabel(&models, state) {
                Some(r) => r,
                None => return Ok(self.fallback(state)),
            }
        };
        let solve_time_us = started.elapsed().as_secs_f64() * 1e6;
        let usable = usable && self.z.iter().all(|v| v.is_finite());
        if !usable {
            tracing::warn!(?status, iterations, "MPC: no usable solution, falling back");
            let out = self.fallback(state);
            out.solver_status = status_name(status);
            out.iterations = iterations;
            out.solve_time_us = solve_time_us;
            return Ok(&self.out);
        }
        self.extract(&frame, state);
        self.out.status = if status == SolverStatus::Solved {
            MpcStatus::Solved
        } else {
            MpcStatus::AlmostSolved
        };
        self.out.solver_status = status_name(status);
        self.out.iterations = iterations;
        self.out.solve_time_us = solve_time_us;
        if self.out.max_slack > 1e-4 {
            self.stats.slack_ticks += 1;
        }
        match &mut self.prev {
            Some(p) => p.clone_from(&self.out),
            None => self.prev = Some(self.out.clone()),
        }
        self.prev_age = 0;
        Ok(&self.out)
    }

    /// The Riccati path: the QP's data straight into the stage problems.
    fn solve_riccati(&mut self, models: &Models, st: &TeamState) -> (SolverStatus, u32) {
        let z_band = self.z_band(st);
        let uav_vmax = self.uav_vmax();
        let Some(ric) = self.riccati.as_mut() else {
            return (SolverStatus::NumericalError, 0);
        };
        let m = &self.cfg.mpc;
        let tick = Tick {
            models: [&models.fine, &models.coarse],
            model_of: &self.model_of,
            x0: &self.x0,
            last_input: &self.last_input,
            reference: &self.ref_buf,
            stage_weight: &self.stage_w,
            q_diag: &self.q_diag,
            r_diag: &self.r_diag,
            w_diag: &self.w_diag,
            umin: &self.umin,
            umax: &self.umax,
            normals: &self.normals,
            radii: &self.radii,
            band_half_width: m.tether_band_m,
            z_band,
            uav_vmax,
            surge: (m.usv_min_surge_m_s, m.usv_max_surge_m_s),
            yaw_rate_max: m.usv_max_yaw_rate_rad_s,
            bounded: &self.bounded,
            tension: self.params.tether.map_or([None, None], |t| {
                [
                    t.usv.stretch_floor(m.tether_min_tension_n),
                    t.uav.stretch_floor(m.tether_uav_min_tension_n),
                ]
            }),
            attach_x_m: self.cfg.usv.tether_attach_x_m,
            max_turn_rad: m.tether_max_turn_rad,
        };
        let status = ric.solve(&tick);
        if let Some(r) = self.reference.as_mut() {
            r.solve(&tick);
            let mut x = [0.0; crate::model::NX_MAX];
            let mut u = [0.0; crate::model::NU_MAX];
            r.stage(0, &mut x, &mut u);
            self.reference_first.clear();
            self.reference_first.extend_from_slice(&u[..self.lay.nu]);
        }
        let lay = self.lay;
        let mut x = [0.0; crate::model::NX_MAX];
        let mut u = [0.0; crate::model::NU_MAX];
        for k in 0..lay.n {
            let slack = ric.stage(k, &mut x, &mut u);
            self.z[lay.x(k)..lay.x(k) + lay.nx].copy_from_slice(&x[..lay.nx]);
            self.z[lay.u(k)..lay.u(k) + lay.nu].copy_from_slice(&u[..lay.nu]);
            self.z[lay.s(k)..lay.s(k) + NS].copy_from_slice(&slack);
        }
        let status = match status {
            OcpStatus::Solved => SolverStatus::Solved,
            OcpStatus::MaxIterations => SolverStatus::MaxIterations,
            OcpStatus::NumericalError => SolverStatus::NumericalError,
        };
        (status, ric.iterations)
    }

    /// The clarabel path: the sparse QP updated in place. `None`: no solve
    /// was possible (logged); the caller falls back.
    fn solve_clarabel(
        &mut self,
        models: &Models,
        st: &TeamState,
    ) -> Option<(SolverStatus, u32, bool)> {
        self.a_asm.begin();
        fill_a(
            &mut self.a_asm,
            &self.lay,
            self.dims,
            models,
            &self.a_pattern,
            &self.b_pattern,
            &self.normals,
        );
        if !self.a_asm.complete() {
            tracing::error!("MPC: constraint pattern changed between ticks");
            return None;
        }
        self.a_asm.scatter(&mut self.a_nz);
        self.fill_q();
        self.fill_b(models, st);
        let updated = self
            .solver
            .update_A(&self.a_nz)
            .and_then(|_| self.solver.update_q(&self.q))
            .and_then(|_| self.solver.update_b(&self.b));
        if let Err(e) = updated {
            tracing::error!(error = %e, "MPC: solver refused the data update");
            return None;
        }
        self.solver.solve();
        let sol = &self.solver.solution;
        let usable = matches!(
            sol.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        );
        if usable && sol.x.len() == self.z.len() {
            self.z.copy_from_slice(&sol.x);
        }
        Some((sol.status, sol.iterations, usable))
    }

    fn initial_state(&mut self, st: &TeamState, f: &Frame) {
        let a1 = self.params.uav_a1;
        let x = &mut self.x0;
        for v in x.iter_mut() {
            *v = 0.0;
        }
        let vo = f.vec_in(st.object_velocity.x, st.object_velocity.y);
        x[ix::VO] = vo[0];
        x[ix::VO + 1] = vo[1];
        let pb = f.point_in(st.usv.position);
        x[ix::XB] = pb[0];
        x[ix::YB] = pb[1];
        x[ix::PSI] = 0.0;
        x[ix::UB] = st.usv.surge_m_s;
        x[ix::VB] = st.usv.sway_m_s;
        x[ix::RB] = st.usv.yaw_rate_rad_s;
        if let Some(u) = st.uav {
            let pu = f.point_in(u.position);
            let vu = f.vec_in(u.velocity.x, u.velocity.y);
            x[ix::XU] = pu[0];
            x[ix::UU] = vu[0] / a1;
            x[ix::YU] = pu[1];
            x[ix::VU] = vu[1] / a1;
            x[ix::ZU] = u.position.z;
            x[ix::WU] = u.velocity.z / a1;
        }
    }

    /// Tether band normals and radii per step, from the previous plan
    /// (shifted) where there is one, else from the current geometry.
    fn linearise_band(&mut self, st: &TeamState, f: &Frame) {
        let Some(uav) = st.uav else { return };
        let n = self.lay.n;
        let now = {
            let d = f.vec_in(
                uav.position.x - st.object_position.x,
                uav.position.y - st.object_position.y,
            );
            let len = d[0].hypot(d[1]);
            if len > 0.3 {
                [d[0] / len, d[1] / len]
            } else {
                // Straight above: take "behind the boat's heading".
                [-1.0, 0.0]
            }
        };
        let dz_now = uav.position.z - st.object_position.z;
        for k in 0..n {
            let mut normal = now;
            let mut dz = dz_now;
            if let Some(p) = &self.prev {
                // The previous plan's waypoint nearest to this stage's time.
                let t = self.times[k] + (self.prev_age + 1) as f64 * self.dt;
                let j = p
                    .uav_trajectory
                    .iter()
                    .position(|w| w.t_s >= t - 1e-9)
                    .unwrap_or(n - 1);
                if let (Some(u), Some(o)) = (p.uav_trajectory.get(j), p.object_prediction.get(j)) {
                    let d = f.vec_in(u.position.x - o.x, u.position.y - o.y);
                    let len = d[0].hypot(d[1]);
                    if len > 0.3 {
                        normal = [d[0] / len, d[1] / len];
                    }
                    dz = u.position.z - st.object_position.z;
                }
            }
            self.normals[k] = normal;
            self.radii[k] = band_radius(&self.cfg, dz);
        }
    }

    fn fill_reference(&mut self, st: &TeamState, reference: &[ReferencePoint], f: &Frame) {
        let nx = self.dims.nx;
        let l_usv = self.cfg.tethers.usv.length_m - self.cfg.usv.tether_attach_x_m;
        let z_mid = st.object_position.z + 0.5 * (self.alt_band.0 + self.alt_band.1);
        let r_uav = band_radius(&self.cfg, z_mid - st.object_position.z);
        // Where the reference stands still, keep the boat's heading (the
        // direction from the object to the boat flips as the boat moves past).
        let mut tangent = [f.c, f.s];
        // Line of sight: the boat heads for a point `los_lookahead_m` down its
        // path from its sideways offset (pure pursuit), and the UAV's station
        // turns with the object's own offset. In the paper's model the boat
        // cannot pull sideways within a horizon, so without this a lateral
        // error never closes.
        let la = self.cfg.mpc.los_lookahead_m;
        let los = |target: EnuPoint, v: EnuVector, from: EnuPoint| {
            let speed = v.horizontal_norm();
            if speed > 1e-3 && la > 0.0 {
                let left = [-v.y / speed, v.x / speed];
                let lateral = (target.x - from.x) * left[0] + (target.y - from.y) * left[1];
                (lateral / la).atan()
            } else {
                0.0
            }
        };
        let r0 = reference[0];
        let los_object = los(r0.position, r0.velocity, st.object_position);
        let los_boat = match r0.ahead {
            Some((p, v)) => los(p, v, st.usv.position),
            None => los_object,
        };
        let rotate = |v: [f64; 2], a: f64| {
            let (s, c) = a.sin_cos();
            [c * v[0] - s * v[1], s * v[0] + c * v[1]]
        };
        let mut boat_tangent = tangent;
        let mut prev_heading: Option<f64> = None;
        for k in 0..self.lay.n {
            let r = reference[k.min(reference.len() - 1)];
            let speed = r.velocity.horizontal_norm();
            if speed > 1e-3 {
                let t = [r.velocity.x / speed, r.velocity.y / speed];
                tangent = rotate(t, los_object);
                boat_tangent = match r.ahead {
                    Some((_, v)) if v.horizontal_norm() > 1e-3 => {
                        let n = v.horizontal_norm();
                        rotate([v.x / n, v.y / n], los_boat)
                    }
                    _ => rotate(t, los_boat),
                };
            }
            let heading = boat_tangent[1].atan2(boat_tangent[0]);
            let yaw_rate = prev_heading.map_or(0.0, |h| wrap_angle(heading - h) / self.steps[k]);
            prev_heading = Some(heading);
            let base = k * nx;
            let x = &mut self.ref_buf[base..base + nx];
            let po = f.point_in(r.position);
            let vo = f.vec_in(r.velocity.x, r.velocity.y);
            x[ix::PO] = po[0];
            x[ix::PO + 1] = po[1];
            x[ix::VO] = vo[0];
            x[ix::VO + 1] = vo[1];
            let pb = f.point_in(r.ahead.map_or(
                EnuPoint::new(
                    r.position.x + l_usv * tangent[0],
                    r.position.y + l_usv * tangent[1],
                    0.0,
                ),
                |(p, _)| p,
            ));
            x[ix::XB] = pb[0];
            x[ix::YB] = pb[1];
            x[ix::PSI] = wrap_angle(heading - f.yaw);
            x[ix::UB] = speed;
            x[ix::VB] = 0.0;
            x[ix::RB] = if k == 0 { 0.0 } else { yaw_rate };
            if self.dims.with_uav {
                let pu = f.point_in(EnuPoint::new(
                    r.position.x - r_uav * tangent[0],
                    r.position.y - r_uav * tangent[1],
                    0.0,
                ));
                x[ix::XU] = pu[0];
                x[ix::UU] = vo[0] / self.params.uav_a1;
                x[ix::YU] = pu[1];
                x[ix::VU] = vo[1] / self.params.uav_a1;
                x[ix::ZU] = z_mid;
                x[ix::WU] = 0.0;
            }
        }
        // The first step's yaw-rate reference copies the second's.
        if self.lay.n > 1 {
            self.ref_buf[ix::RB] = self.ref_buf[nx + ix::RB];
        }
    }

    fn fill_q(&mut self) {
        let lay = self.lay;
        for v in &mut self.q {
            *v = 0.0;
        }
        for k in 0..lay.n {
            let terminal = stage_weight(&self.cfg, &self.steps, k);
            for i in 0..lay.nx {
                self.q[lay.x(k) + i] =
                    -2.0 * terminal * self.q_diag[i] * self.ref_buf[k * lay.nx + i];
            }
            self.q[lay.s(k)] = self.cfg.mpc.slack_l1;
            self.q[lay.s(k) + 1] = self.cfg.mpc.slack_l1;
        }
        for j in 0..lay.nu {
            self.q[lay.u(0) + j] = -2.0 * self.w_diag[j] * self.last_input[j];
        }
    }

    /// 1 with the boat's tether taut, falling to 0 as it goes 0.5 m slack.
    fn usv_coupling(&self, st: &TeamState) -> f64 {
        let (s, c) = st.usv.yaw_rad.sin_cos();
        let ax = self.cfg.usv.tether_attach_x_m;
        let d = (st.usv.position.x + c * ax - st.object_position.x)
            .hypot(st.usv.position.y + s * ax - st.object_position.y);
        taut_fraction(d, self.cfg.tethers.usv.length_m)
    }

    /// The same for the UAV's tether.
    fn uav_coupling(&self, st: &TeamState) -> f64 {
        st.uav.map_or(0.0, |u| {
            taut_fraction(
                u.position.distance(st.object_position),
                self.cfg.tethers.uav.length_m,
            )
        })
    }

    /// The taut-tether model at this tick's geometry. The tensions are not
    /// measured: they are the pair that balances the object's drag at its
    /// current velocity (least squares, leaning on a nominal split where
    /// the lines are nearly in line and any pair would do).
    fn linearise_tethers(&mut self, st: &TeamState, f: &Frame) {
        let m = &self.cfg.mpc;
        let speed = st.object_velocity.horizontal_norm();
        let drag = self.object_drag.0 + self.object_drag.1 * speed;
        self.params.object_damping_n_s_m = drag;
        let vo = f.vec_in(st.object_velocity.x, st.object_velocity.y);
        let need = [drag * vo[0], drag * vo[1]];
        let (s, c) = st.usv.yaw_rad.sin_cos();
        let ax = self.cfg.usv.tether_attach_x_m;
        let d_b = f.vec_in(
            st.usv.position.x + c * ax - st.object_position.x,
            st.usv.position.y + s * ax - st.object_position.y,
        );
        let taut_b = self.usv_coupling(st);
        let (d_u, taut_u, hfrac) = match st.uav {
            Some(u) => {
                let d = f.vec_in(
                    u.position.x - st.object_position.x,
                    u.position.y - st.object_position.y,
                );
                let len = u.position.distance(st.object_position);
                let h = if len > 1e-3 {
                    d[0].hypot(d[1]) / len
                } else {
                    0.0
                };
                (d, self.uav_coupling(st), h)
            }
            None => ([0.0, 0.0], 0.0, 0.0),
        };
        let (n_b, n_u) = (unit(d_b), unit(d_u));
        let e_b = [taut_b * n_b[0], taut_b * n_b[1]];
        let e_u = [taut_u * n_u[0], taut_u * n_u[1]];
        let nominal = [
            (need[0] * n_b[0] + need[1] * n_b[1]).max(0.0),
            m.tether_uav_nominal_tension_n * hfrac,
        ];
        let tension = balance(e_b, e_u, need, nominal);
        let (k, cd) = (m.tether_axial_stiffness_n_m, m.tether_axial_damping_n_s_m);
        if let Some(t) = self.params.tether.as_mut() {
            t.usv = TetherLink::taut(d_b, tension[0], k, cd, taut_b);
            t.uav = TetherLink::taut(
                d_u,
                tension[1],
                k * hfrac * hfrac,
                cd * hfrac * hfrac,
                taut_u,
            );
        }
    }

    /// The UAV's altitude band, absolute z, m.
    fn z_band(&self, st: &TeamState) -> (f64, f64) {
        let z = st.object_position.z;
        (z + self.alt_band.0, z + self.alt_band.1)
    }

    /// The UAV's speed bound in the model's velocity units.
    fn uav_vmax(&self) -> f64 {
        self.cfg.mpc.uav_max_speed_m_s / self.params.uav_a1
    }

    fn fill_b(&mut self, models: &Models, st: &TeamState) {
        let lay = self.lay;
        let m = &self.cfg.mpc;
        for v in &mut self.b {
            *v = 0.0;
        }
        let ad = &models.fine.a;
        for i in 0..lay.nx {
            self.b[i] = (0..lay.nx).map(|j| ad[(i, j)] * self.x0[j]).sum();
        }
        for k in 0..lay.n {
            let c = &models.model(k).c;
            for i in 0..lay.nx {
                self.b[k * lay.nx + i] += c[i];
            }
        }
        let (umin, umax) = (&self.umin, &self.umax);
        let (z_lo, z_hi) = self.z_band(st);
        let vmax = self.uav_vmax();
        let mut row = lay.eq_rows;
        for k in 0..lay.n {
            for j in 0..lay.nu {
                self.b[row] = umax[j];
                self.b[row + 1] = -umin[j];
                row += 2;
            }
            if self.dims.with_uav {
                let r = self.radii[k];
                let e = m.tether_band_m;
                self.b[row] = r + e;
                self.b[row + 1] = -(r - e).max(0.0);
                self.b[row + 2] = z_hi;
                self.b[row + 3] = -z_lo;
                row += 4;
            }
            if lay.bounded(k) {
                if self.dims.with_uav {
                    for _ in 0..6 {
                        self.b[row] = vmax;
                        row += 1;
                    }
                }
                self.b[row] = m.usv_max_surge_m_s;
                self.b[row + 1] = -m.usv_min_surge_m_s;
                self.b[row + 2] = m.usv_max_yaw_rate_rad_s;
                self.b[row + 3] = m.usv_max_yaw_rate_rad_s;
                row += 4;
            }
            // Slacks >= 0.
            row += NS;
        }
    }

    fn extract(&mut self, f: &Frame, st: &TeamState) {
        let lay = self.lay;
        let z = &self.z;
        let a1 = self.params.uav_a1;
        let mut max_slack: f64 = 0.0;
        self.out.usv_trajectory.clear();
        self.out.uav_trajectory.clear();
        self.out.object_prediction.clear();
        for k in 0..lay.n {
            let x = &z[lay.x(k)..lay.x(k) + lay.nx];
            let u = &z[lay.u(k)..lay.u(k) + lay.nu];
            let thrust = ThrustCommand {
                port_n: u[ix::TP] * THRUST_UNIT_N,
                starboard_n: u[ix::TS] * THRUST_UNIT_N,
            };
            let yaw = f.yaw + x[ix::PSI];
            let (sy, cy) = yaw.sin_cos();
            let v = [
                cy * x[ix::UB] - sy * x[ix::VB],
                sy * x[ix::UB] + cy * x[ix::VB],
            ];
            self.out.usv_trajectory.push(UsvWaypoint {
                t_s: self.times[k],
                position: f.point_out([x[ix::XB], x[ix::YB]], st.usv.position.z),
                yaw_rad: wrap_angle(yaw),
                velocity: EnuVector::new(v[0], v[1], 0.0),
                surge_m_s: x[ix::UB],
                yaw_rate_rad_s: x[ix::RB],
                thrust,
            });
            self.out
                .object_prediction
                .push(f.point_out([x[ix::PO], x[ix::PO + 1]], st.object_position.z));
            if self.dims.with_uav {
                let vu = f.vec_out([x[ix::UU] * a1, x[ix::VU] * a1]);
                let au = f.vec_out([
                    u[ix::AX] * self.params.uav_b1,
                    u[ix::AY] * self.params.uav_b1,
                ]);
                self.out.uav_trajectory.push(UavWaypoint {
                    t_s: self.times[k],
                    position: f.point_out([x[ix::XU], x[ix::YU]], x[ix::ZU]),
                    velocity: EnuVector::new(vu[0], vu[1], x[ix::WU] * a1),
                    acceleration: EnuVector::new(au[0], au[1], u[ix::AZ] * self.params.uav_b1),
                });
            }
            let s = &z[lay.s(k)..lay.s(k) + NS];
            max_slack = max_slack.max(s[0]).max(s[1]);
        }
        let u0 = &z[lay.u(0)..lay.u(0) + lay.nu];
        self.last_input.copy_from_slice(u0);
        self.out.thrust = self.out.usv_trajectory[0].thrust;
        self.out.uav_acceleration = self
            .out
            .uav_trajectory
            .first()
            .map_or(EnuVector::zero(), |w| w.acceleration);
        self.out.max_slack = max_slack;
    }

    /// The previous plan shifted, or the safe command; counted and logged.
    fn fallback(&mut self, st: &TeamState) -> &mut MpcOutput {
        self.prev_age += 1;
        let n = self.lay.n;
        let elapsed = self.prev_age as f64 * self.dt;
        let shifted = match &self.prev {
            Some(p) if p.usv_trajectory.iter().any(|w| w.t_s > elapsed + 1e-9) => {
                let mut o = p.clone();
                // Drop what is now in the past, and re-time the rest from now.
                let gone = o
                    .usv_trajectory
                    .iter()
                    .take_while(|w| w.t_s <= elapsed + 1e-9)
                    .count();
                o.usv_trajectory.drain(..gone);
                o.uav_trajectory.drain(..gone.min(o.uav_trajectory.len()));
                o.object_prediction
                    .drain(..gone.min(o.object_prediction.len()));
                for w in &mut o.usv_trajectory {
                    w.t_s -= elapsed;
                }
                for w in &mut o.uav_trajectory {
                    w.t_s -= elapsed;
                }
                o.thrust = o
                    .usv_trajectory
                    .first()
                    .map_or(ThrustCommand::ZERO, |w| w.thrust);
                o.uav_acceleration = o
                    .uav_trajectory
                    .first()
                    .map_or(EnuVector::zero(), |w| w.acceleration);
                Some(o)
            }
            _ => None,
        };
        match shifted {
            Some(mut o) => {
                self.stats.shifted_fallbacks += 1;
                tracing::warn!(age = self.prev_age, "MPC fallback: previous plan shifted");
                o.status = MpcStatus::Fallback(FallbackKind::ShiftedPlan);
                self.out = o;
            }
            None => {
                self.stats.safe_fallbacks += 1;
                tracing::warn!("MPC fallback: safe command (thrust 0, UAV holds)");
                self.out = safe_output(st, n, self.dt);
            }
        }
        &mut self.out
    }
}

/// `d` over its length (zero for a point).
fn unit(d: [f64; 2]) -> [f64; 2] {
    let r = d[0].hypot(d[1]);
    if r > 1e-3 {
        [d[0] / r, d[1] / r]
    } else {
        [0.0, 0.0]
    }
}

/// Tensions `t >= 0` with `t0 e_b + t1 e_u` closest to `need`, regularised
/// towards `nominal` (weight 0.05) so that lines in line still get a split.
fn balance(e_b: [f64; 2], e_u: [f64; 2], need: [f64; 2], nominal: [f64; 2]) -> [f64; 2] {
    const W: f64 = 0.05;
    let dot = |a: [f64; 2], b: [f64; 2]| a[0] * b[0] + a[1] * b[1];
    let (a, b, d) = (dot(e_b, e_b) + W, dot(e_b, e_u), dot(e_u, e_u) + W);
    let (r0, r1) = (
        dot(e_b, need) + W * nominal[0],
        dot(e_u, need) + W * nominal[1],
    );
    let det = a * d - b * b;
    let t = if det > 1e-12 {
        [(d * r0 - b * r1) / det, (a * r1 - b * r0) / det]
    } else {
        nominal
    };
    [t[0].max(0.0), t[1].max(0.0)]
}

/// For each stage, the previous tick's stage that covers its start one
/// tick later (ticks are `dt` apart): the warm start's source.
fn warm_sources(steps: &[f64], dt: f64) -> Vec<usize> {
    let starts: Vec<f64> = steps
        .iter()
        .scan(0.0, |t, h| {
            let s = *t;
            *t += h;
            Some(s)
        })
        .collect();
    let last = steps.len().saturating_sub(1);
    starts
        .iter()
        .map(|&s| {
            starts
                .iter()
                .rposition(|&j| j <= s + dt + 1e-9)
                .unwrap_or(last)
        })
        .collect()
}

/// 1 at or beyond taut, 0 at 0.5 m slack, linear between.
fn taut_fraction(distance_m: f64, length_m: f64) -> f64 {
    const RAMP_M: f64 = 0.5;
    ((distance_m - (length_m - RAMP_M)) / RAMP_M).clamp(0.0, 1.0)
}

fn status_name(s: SolverStatus) -> &'static str {
    match s {
        SolverStatus::Solved => "Solved",
        SolverStatus::AlmostSolved => "AlmostSolved",
        SolverStatus::MaxIterations => "MaxIterations",
        SolverStatus::MaxTime => "MaxTime",
        SolverStatus::PrimalInfeasible => "PrimalInfeasible",
        SolverStatus::DualInfeasible => "DualInfeasible",
        SolverStatus::NumericalError => "NumericalError",
        SolverStatus::InsufficientProgress => "InsufficientProgress",
        _ => "Other",
    }
}

fn check_state(s: &TeamState) -> Result<(), MpcError> {
    if !s.object_position.is_finite() {
        return Err(MpcError::InvalidState("object_position"));
    }
    if !s.object_velocity.is_finite() {
        return Err(MpcError::InvalidState("object_velocity"));
    }
    let u = &s.usv;
    if !(u.position.is_finite()
        && u.yaw_rad.is_finite()
        && u.surge_m_s.is_finite()
        && u.sway_m_s.is_finite()
        && u.yaw_rate_rad_s.is_finite())
    {
        return Err(MpcError::InvalidState("usv"));
    }
    if let Some(a) = s.uav {
        if !(a.position.is_finite() && a.velocity.is_finite()) {
            return Err(MpcError::InvalidState("uav"));
        }
    }
    Ok(())
}

fn empty_output(n: usize, with_uav: bool) -> MpcOutput {
    MpcOutput {
        thrust: ThrustCommand::ZERO,
        uav_acceleration: EnuVector::zero(),
        usv_trajectory: Vec::with_capacity(n),
        uav_trajectory: Vec::with_capacity(if with_uav { n } else { 0 }),
        object_prediction: Vec::with_capacity(n),
        status: MpcStatus::Fallback(FallbackKind::Safe),
        solver_status: "Unsolved",
        iterations: 0,
        solve_time_us: 0.0,
        max_slack: 0.0,
    }
}

/// Thrust zero; the USV and the UAV "trajectories" stay where they are.
fn safe_output(st: &TeamState, n: usize, dt: f64) -> MpcOutput {
    let mut o = empty_output(n, st.uav.is_some());
    for k in 0..n {
        let t_s = (k + 1) as f64 * dt;
        o.usv_trajectory.push(UsvWaypoint {
            t_s,
            position: st.usv.position,
            yaw_rad: st.usv.yaw_rad,
            velocity: EnuVector::zero(),
            surge_m_s: 0.0,
            yaw_rate_rad_s: 0.0,
            thrust: ThrustCommand::ZERO,
        });
        o.object_prediction.push(st.object_position);
        if let Some(u) = st.uav {
            o.uav_trajectory.push(UavWaypoint {
                t_s,
                position: u.position,
                velocity: EnuVector::zero(),
                acceleration: EnuVector::zero(),
            });
        }
    }
    o.status = MpcStatus::Fallback(FallbackKind::Safe);
    o.solver_status = "None";
    o
}

/// Stage weights (Q diagonal per state, R and rate weights per input).
fn weights(cfg: &Config, dims: Dims) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let w = &cfg.mpc.weights;
    let mut q = vec![0.0; dims.nx];
    q[ix::PO] = w.object_position;
    q[ix::PO + 1] = w.object_position;
    q[ix::VO] = w.object_velocity;
    q[ix::VO + 1] = w.object_velocity;
    q[ix::XB] = w.usv_position;
    q[ix::YB] = w.usv_position;
    q[ix::PSI] = w.usv_heading;
    q[ix::UB] = w.usv_velocity;
    q[ix::VB] = w.usv_velocity;
    q[ix::RB] = w.usv_yaw_rate;
    if dims.with_uav {
        q[ix::XU] = w.uav_position;
        q[ix::YU] = w.uav_position;
        q[ix::UU] = w.uav_velocity;
        q[ix::VU] = w.uav_velocity;
        q[ix::ZU] = w.uav_altitude;
        q[ix::WU] = w.uav_velocity;
    }
    let mut r = vec![cfg.mpc.weight_thrust; dims.nu];
    let mut d = vec![cfg.mpc.weight_thrust_rate; dims.nu];
    for j in 2..dims.nu {
        r[j] = cfg.mpc.weight_uav_acceleration;
        d[j] = cfg.mpc.weight_uav_jerk;
    }
    (q, r, d)
}

/// Input bounds in QP units.
fn input_bounds(cfg: &Config, dims: Dims) -> (Vec<f64>, Vec<f64>) {
    let c = &cfg.usv.thrust_curve;
    let mut lo = vec![c.reachable_reverse_n() / THRUST_UNIT_N; dims.nu];
    let mut hi = vec![c.reachable_forward_n() / THRUST_UNIT_N; dims.nu];
    for j in 2..dims.nu {
        lo[j] = -cfg.mpc.uav_max_acceleration_m_s2 / cfg.mpc.uav_b1;
        hi[j] = cfg.mpc.uav_max_acceleration_m_s2 / cfg.mpc.uav_b1;
    }
    (lo, hi)
}

/// (lowest, highest) UAV altitude above the object's centre, m: the floor,
/// and the no-lift ceiling (see the crate docs).
pub fn altitude_band(cfg: &Config) -> (f64, f64) {
    let g = cfg.physics.gravity_m_s2;
    let spare = (cfg.uav.max_thrust_n - cfg.uav.mass_kg * g).max(1e-3);
    let sin_max = (cfg.mpc.no_lift_fraction * cfg.object.mass_kg * g / spare).min(0.95);
    let l = cfg.tethers.uav.length_m;
    let hi = l * sin_max;
    let lo = cfg.mpc.uav_min_altitude_m.min(hi - 0.2);
    (lo, hi)
}

/// Horizontal radius of the taut UAV tether at height `dz` above the object.
fn band_radius(cfg: &Config, dz: f64) -> f64 {
    let l = cfg.tethers.uav.length_m;
    let dz = dz.clamp(0.0, 0.95 * l);
    (l * l - dz * dz).sqrt()
}

/// Stage cost weight: proportional to the time the stage covers, times the
/// terminal factor at the end.
fn stage_weight(cfg: &Config, steps: &[f64], k: usize) -> f64 {
    let t = steps[k] / cfg.mpc.dt_s;
    if k + 1 == steps.len() {
        t * cfg.mpc.terminal_factor
    } else {
        t
    }
}

/// Discrete models for the fine and the coarse stages.
struct Models {
    fine: DiscreteModel,
    coarse: DiscreteModel,
    fine_steps: usize,
}

impl Models {
    fn model(&self, k: usize) -> &DiscreteModel {
        if k < self.fine_steps {
            &self.fine
        } else {
            &self.coarse
        }
    }
    fn at(&self, k: usize) -> (&SMatrix<f64, 16, 16>, &SMatrix<f64, 16, 5>) {
        let m = self.model(k);
        (&m.a, &m.b)
    }
}

fn build_p(
    lay: &Layout,
    q: &[f64],
    r: &[f64],
    w: &[f64],
    cfg: &Config,
    steps: &[f64],
) -> CscMatrix<f64> {
    let mut asm = Assembler::new(lay.vars, lay.vars);
    for k in 0..lay.n {
        let terminal = stage_weight(cfg, steps, k);
        let later = if k + 1 < lay.n { 1.0 } else { 0.0 };
        for j in 0..lay.nu {
            let c = lay.u(k) + j;
            if k > 0 {
                asm.push(lay.u(k - 1) + j, c, -2.0 * w[j]);
            }
            asm.push(c, c, 2.0 * (r[j] + w[j] * (1.0 + later)));
        }
        for i in 0..lay.nx {
            let c = lay.x(k) + i;
            asm.push(c, c, 2.0 * terminal * q[i]);
        }
        for i in 0..NS {
            let c = lay.s(k) + i;
            asm.push(c, c, 2.0 * cfg.mpc.slack_l2);
        }
    }
    asm.build()
}

#[allow(clippy::too_many_arguments)]
fn fill_a(
    asm: &mut Assembler,
    lay: &Layout,
    dims: Dims,
    models: &Models,
    a_pattern: &[(usize, usize)],
    b_pattern: &[(usize, usize)],
    normals: &[[f64; 2]],
) {
    let nx = lay.nx;
    let mut row = 0;
    for k in 0..lay.n {
        let (ad, bd) = models.at(k);
        for i in 0..nx {
            asm.push(row + i, lay.x(k) + i, 1.0);
        }
        if k > 0 {
            for &(i, j) in a_pattern {
                asm.push(row + i, lay.x(k - 1) + j, -ad[(i, j)]);
            }
        }
        for &(i, j) in b_pattern {
            asm.push(row + i, lay.u(k) + j, -bd[(i, j)]);
        }
        row += nx;
    }
    for k in 0..lay.n {
        let x = lay.x(k);
        let s = lay.s(k);
        for j in 0..lay.nu {
            asm.push(row, lay.u(k) + j, 1.0);
            asm.push(row + 1, lay.u(k) + j, -1.0);
            row += 2;
        }
        if dims.with_uav {
            let nrm = normals[k];
            for sign in [1.0, -1.0] {
                asm.push(row, x + ix::PO, -sign * nrm[0]);
                asm.push(row, x + ix::PO + 1, -sign * nrm[1]);
                asm.push(row, x + ix::XU, sign * nrm[0]);
                asm.push(row, x + ix::YU, sign * nrm[1]);
                asm.push(row, s, -1.0);
                row += 1;
            }
            for sign in [1.0, -1.0] {
                asm.push(row, x + ix::ZU, sign);
                asm.push(row, s + 1, -1.0);
                row += 1;
            }
        }
        if lay.bounded(k) {
            let uav: &[usize] = if dims.with_uav {
                &[ix::UU, ix::VU, ix::WU]
            } else {
                &[]
            };
            for &v in uav.iter().chain(&[ix::UB, ix::RB]) {
                for sign in [1.0, -1.0] {
                    asm.push(row, x + v, sign);
                    asm.push(row, s + 1, -1.0);
                    row += 1;
                }
            }
        }
        for i in 0..NS {
            asm.push(row, s + i, -1.0);
            row += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::warm_sources;

    /// 10 x 0.1 s then 0.2 s stages, ticks 0.1 s apart: a fine stage starts
    /// from the next one, a coarse stage from itself (half of it is left).
    #[test]
    fn warm_sources_follow_the_stage_lengths() {
        let steps: Vec<f64> = (0..14).map(|k| if k < 10 { 0.1 } else { 0.2 }).collect();
        let want: Vec<usize> = (0..14).map(|k| if k < 10 { k + 1 } else { k }).collect();
        assert_eq!(warm_sources(&steps, 0.1), want);
        // Uniform: one on, the last repeated.
        let src = warm_sources(&[0.1; 5], 0.1);
        assert_eq!(src, vec![1, 2, 3, 4, 4]);
    }
}
