//! clarabel on the whole sparse QP: variables `[u_k, x_{k+1}, s_k]` per
//! stage (`s_k`: one slack per soft row, as [`super::split`] has them, so
//! both solve the same QP), the dynamics as equalities, then each stage's
//! declared rows and its slacks' `s >= 0`. Set up once; every tick's values
//! are written in place.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::{Limits, QpBackend, Solve, SolveStatus};
use crate::qp::{declare, RowDecl, Slack, TickQp, Var};
use crate::sparse::Assembler;

/// Where each variable and row lives.
#[derive(Debug, Clone)]
struct Layout {
    n: usize,
    nx: usize,
    nu: usize,
    /// First variable of each stage (and the count last).
    start: Vec<usize>,
    vars: usize,
    eq_rows: usize,
    rows: usize,
    /// Per stage: its declared rows, then one `s >= 0` row per soft one.
    decls: Vec<Vec<RowDecl>>,
}

impl Layout {
    fn new(qp: &TickQp) -> Result<Self, String> {
        let (n, nx, nu) = (qp.horizon(), qp.dims.nx, qp.dims.nu);
        let decls = declare(qp)?;
        let soft = |d: &[RowDecl]| d.iter().filter(|r| r.slack != Slack::Hard).count();
        let mut start = Vec::with_capacity(n + 1);
        let mut at = 0;
        for d in &decls {
            start.push(at);
            at += nu + nx + soft(d);
        }
        start.push(at);
        let ineq: usize = decls.iter().map(|d| d.len() + soft(d)).sum();
        Ok(Layout {
            n,
            nx,
            nu,
            vars: at,
            start,
            eq_rows: n * nx,
            rows: n * nx + ineq,
            decls,
        })
    }
    fn u(&self, k: usize) -> usize {
        self.start[k]
    }
    /// State x_{k+1}.
    fn x(&self, k: usize) -> usize {
        self.start[k] + self.nu
    }
    /// Stage k's slack columns.
    fn slacks(&self, k: usize) -> std::ops::Range<usize> {
        self.start[k] + self.nu + self.nx..self.start[k + 1]
    }
    fn column(&self, k: usize, v: Var) -> usize {
        match v {
            Var::Input(j) => self.u(k) + j,
            Var::State(i) => self.x(k) + i,
        }
    }
    /// Each declared row of stage k with its slack's column, if soft.
    fn rows_with_slacks(&self, k: usize) -> impl Iterator<Item = (&RowDecl, Option<usize>)> {
        let mut next = self.slacks(k).start;
        self.decls[k].iter().map(move |d| {
            let s = (d.slack != Slack::Hard).then(|| {
                next += 1;
                next - 1
            });
            (d, s)
        })
    }
}

/// One QP as handed to clarabel: for exporting and replaying.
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
    /// The stage structure: states and inputs per stage, and where each
    /// stage's `[u_k, x_{k+1}, s_k]` starts (the count last).
    pub nx: usize,
    pub nu: usize,
    pub stage_start: Vec<usize>,
}

pub struct ClarabelQp {
    lay: Layout,
    solver: DefaultSolver<f64>,
    a_asm: Assembler,
    a_nz: Vec<f64>,
    p: CscMatrix<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    /// The latest usable answer.
    z: Vec<f64>,
}

impl std::fmt::Debug for ClarabelQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClarabelQp")
            .field("vars", &self.lay.vars)
            .field("rows", &self.lay.rows)
            .finish_non_exhaustive()
    }
}

fn settings(limits: &Limits) -> Result<DefaultSettings<f64>, String> {
    let tol = limits.tolerance;
    let tight = tol < 1e-7;
    DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(limits.max_iterations)
        .tol_gap_abs(tol)
        .tol_gap_rel(tol)
        .tol_feas(tol)
        // A reference solve (tight) needs the refinement; the control path not.
        .tol_ktratio(if tight { 1e-8 } else { 1e-6 })
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .iterative_refinement_enable(tight)
        .build()
        .map_err(|e| e.to_string())
}

impl ClarabelQp {
    /// Set up for `qp`'s structure; its values fill the pattern.
    pub fn new(qp: &TickQp, limits: &Limits) -> Result<Self, String> {
        let lay = Layout::new(qp)?;
        let p = build_p(&lay, qp);
        let mut a_asm = Assembler::new(lay.rows, lay.vars);
        fill_a(&mut a_asm, &lay, qp);
        let a = a_asm.build();
        let a_nz = a.nzval.clone();
        let q = vec![0.0; lay.vars];
        let b = vec![0.0; lay.rows];
        let cones = [
            SupportedConeT::ZeroConeT(lay.eq_rows),
            SupportedConeT::NonnegativeConeT(lay.rows - lay.eq_rows),
        ];
        let solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings(limits)?)
            .map_err(|e| e.to_string())?;
        Ok(ClarabelQp {
            z: vec![0.0; lay.vars],
            lay,
            solver,
            a_asm,
            a_nz,
            p,
            q,
            b,
        })
    }

    /// The QP of the latest solve as clarabel saw it (allocates; not for
    /// the control path).
    pub fn sparse(&self) -> QpSnapshot {
        let mut a = self.a_asm.clone().build();
        a.nzval.copy_from_slice(&self.a_nz);
        QpSnapshot {
            n: self.lay.vars,
            m_eq: self.lay.eq_rows,
            p: self.p.clone(),
            q: self.q.clone(),
            a,
            b: self.b.clone(),
            first_input: (self.lay.u(0), self.lay.nu),
            nx: self.lay.nx,
            nu: self.lay.nu,
            stage_start: self.lay.start.clone(),
        }
    }

    /// Writes the tick's values into the solver. `false`: it refused (logged).
    fn load(&mut self, qp: &TickQp) -> bool {
        self.a_asm.begin();
        fill_a(&mut self.a_asm, &self.lay, qp);
        if !self.a_asm.complete() {
            tracing::error!("MPC: constraint pattern changed between ticks");
            return false;
        }
        self.a_asm.scatter(&mut self.a_nz);
        fill_q(&mut self.q, &self.lay, qp);
        fill_b(&mut self.b, &self.lay, qp);
        let updated = self
            .solver
            .update_A(&self.a_nz)
            .and_then(|_| self.solver.update_q(&self.q))
            .and_then(|_| self.solver.update_b(&self.b));
        if let Err(e) = updated {
            tracing::error!(error = %e, "MPC: solver refused the data update");
            return false;
        }
        true
    }
}

impl QpBackend for ClarabelQp {
    fn solve(&mut self, qp: &TickQp) -> Solve {
        if !self.load(qp) {
            return Solve {
                status: SolveStatus::Refused,
                iterations: 0,
                usable: false,
            };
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
        Solve {
            status: status_of(sol.status),
            iterations: sol.iterations,
            usable,
        }
    }

    fn stage(&self, k: usize, x: &mut [f64], u: &mut [f64]) -> [f64; 2] {
        let lay = &self.lay;
        let z = &self.z;
        x[..lay.nx].copy_from_slice(&z[lay.x(k)..lay.x(k) + lay.nx]);
        u[..lay.nu].copy_from_slice(&z[lay.u(k)..lay.u(k) + lay.nu]);
        let mut largest = [0.0_f64; 2];
        for (d, col) in lay.rows_with_slacks(k) {
            let class = usize::from(d.slack == Slack::Bound);
            if let Some(c) = col {
                largest[class] = largest[class].max(z[c]);
            }
        }
        largest
    }

    fn snapshot(&self) -> Option<QpSnapshot> {
        Some(self.sparse())
    }
}

fn status_of(s: SolverStatus) -> SolveStatus {
    match s {
        SolverStatus::Solved => SolveStatus::Solved,
        SolverStatus::AlmostSolved => SolveStatus::AlmostSolved,
        SolverStatus::MaxIterations => SolveStatus::MaxIterations,
        SolverStatus::NumericalError => SolveStatus::NumericalError,
        SolverStatus::MaxTime => SolveStatus::Other("MaxTime"),
        SolverStatus::PrimalInfeasible => SolveStatus::Other("PrimalInfeasible"),
        SolverStatus::DualInfeasible => SolveStatus::Other("DualInfeasible"),
        SolverStatus::InsufficientProgress => SolveStatus::Other("InsufficientProgress"),
        _ => SolveStatus::Other("Other"),
    }
}

/// The cost's Hessian: state weights, input and input-rate weights, slacks.
fn build_p(lay: &Layout, qp: &TickQp) -> CscMatrix<f64> {
    let (q, r, w) = (&qp.q_diag, &qp.r_diag, &qp.w_diag);
    let mut asm = Assembler::new(lay.vars, lay.vars);
    for k in 0..lay.n {
        let terminal = qp.stage_weight[k];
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
        for c in lay.slacks(k) {
            asm.push(c, c, 2.0 * qp.slack_l2);
        }
    }
    asm.build()
}

fn fill_q(q: &mut [f64], lay: &Layout, qp: &TickQp) {
    q.fill(0.0);
    for k in 0..lay.n {
        let terminal = qp.stage_weight[k];
        for i in 0..lay.nx {
            q[lay.x(k) + i] = -2.0 * terminal * qp.q_diag[i] * qp.reference[k * lay.nx + i];
        }
        for c in lay.slacks(k) {
            q[c] = qp.slack_l1;
        }
    }
    for j in 0..lay.nu {
        q[lay.u(0) + j] = -2.0 * qp.w_diag[j] * qp.last_input[j];
    }
}

/// The dynamics' equalities, then each stage's rows and slack rows.
fn fill_a(asm: &mut Assembler, lay: &Layout, qp: &TickQp) {
    let (a_pattern, b_pattern) = (&qp.pattern.0, &qp.pattern.1);
    let nx = lay.nx;
    let mut row = 0;
    for k in 0..lay.n {
        let m = qp.model(k);
        for i in 0..nx {
            asm.push(row + i, lay.x(k) + i, 1.0);
        }
        if k > 0 {
            for &(i, j) in a_pattern {
                asm.push(row + i, lay.x(k - 1) + j, -m.a[(i, j)]);
            }
        }
        for &(i, j) in b_pattern {
            asm.push(row + i, lay.u(k) + j, -m.b[(i, j)]);
        }
        row += nx;
    }
    for k in 0..lay.n {
        for (d, slack) in lay.rows_with_slacks(k) {
            let (c, _) = d.value(qp, k);
            for (e, &v) in d.vars().iter().enumerate() {
                asm.push(row, lay.column(k, v), c[e]);
            }
            if let Some(s) = slack {
                asm.push(row, s, -1.0);
            }
            row += 1;
        }
        for s in lay.slacks(k) {
            asm.push(row, s, -1.0);
            row += 1;
        }
    }
}

fn fill_b(b: &mut [f64], lay: &Layout, qp: &TickQp) {
    b.fill(0.0);
    let ad = &qp.model(0).a;
    for i in 0..lay.nx {
        b[i] = (0..lay.nx).map(|j| ad[(i, j)] * qp.x0[j]).sum();
    }
    for k in 0..lay.n {
        let c = &qp.model(k).c;
        for i in 0..lay.nx {
            b[k * lay.nx + i] += c[i];
        }
    }
    let mut row = lay.eq_rows;
    for (k, decls) in lay.decls.iter().enumerate() {
        for d in decls {
            b[row] = d.value(qp, k).1;
            row += 1;
        }
        row += lay.slacks(k).len();
    }
}
