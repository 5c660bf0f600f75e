//! A Riccati-based interior-point solver for optimal-control QPs.
//!
//! The MPC's QP is an optimal-control problem: stages `k = 0..N-1` with the
//! state `x_k` (`x_0` given) and the input `u_k`, linear dynamics, a cost
//! separable by stage, and inequality rows on one stage's `(x_k, u_k)` each,
//! hard or soft (each soft row has its own slack, priced `l1 s + l2 s^2 / 2`).
//! A general sparse solver factors the whole KKT matrix every iteration; here
//! each Newton system is solved by a Riccati recursion, whose cost grows with
//! `N (nx^2 nu + nnz(A) nx)` and which skips the zeros of the models. The
//! iteration is Mehrotra's predictor-corrector with one step length.
//!
//! No allocation after [`OcpSolver::new`]; failures are statuses, not panics.

use nalgebra::{SMatrix, SVector};

/// Extra room of every row at the start (fewest iterations: docs/tuning.md).
const START_ROOM: f64 = 10.0;

/// Largest number of entries in one inequality row.
pub const ROW_MAX: usize = 5;

/// One inequality `g' [x_k; u_k] <= h`. Indices below `NX` are states, the
/// rest inputs (`NX + j` is input `j`). At the last stage only states.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    pub idx: [u8; ROW_MAX],
    pub coef: [f64; ROW_MAX],
    pub len: u8,
    pub h: f64,
    /// Soft rows may be violated at the slack's price.
    pub soft: bool,
    /// What the row is (the caller's name for it): a warm start carries a
    /// row's values over to the row with the same tag, entries and softness.
    pub tag: u16,
}

impl Row {
    /// `[x; u] += f g` (entries beyond `u` are dropped).
    fn add_to(&self, x: &mut [f64], u: &mut [f64], f: f64) {
        let nx = x.len();
        for e in 0..usize::from(self.len).min(ROW_MAX) {
            let j = usize::from(self.idx[e]);
            if j < nx {
                x[j] += self.coef[e] * f;
            } else if let Some(v) = u.get_mut(j - nx) {
                *v += self.coef[e] * f;
            }
        }
    }

    /// `g' [x; u]` (`x` has the states, `u` the inputs; a missing entry is 0).
    fn dot(&self, x: &[f64], u: &[f64]) -> f64 {
        let nx = x.len();
        let mut acc = 0.0;
        for e in 0..usize::from(self.len).min(ROW_MAX) {
            let j = usize::from(self.idx[e]);
            let v = if j < nx {
                x[j]
            } else {
                u.get(j - nx).copied().unwrap_or(0.0)
            };
            acc += self.coef[e] * v;
        }
        acc
    }

    /// A row with the given (index, coefficient) entries; more than
    /// [`ROW_MAX`] are an error at [`OcpSolver::new`], reported then.
    pub fn new(entries: &[(usize, f64)], h: f64, soft: bool) -> Row {
        let mut r = Row {
            idx: [0; ROW_MAX],
            coef: [0.0; ROW_MAX],
            len: u8::try_from(entries.len()).unwrap_or(u8::MAX),
            h,
            soft,
            tag: 0,
        };
        for (i, &(j, c)) in entries.iter().take(ROW_MAX).enumerate() {
            r.idx[i] = u8::try_from(j).unwrap_or(u8::MAX);
            r.coef[i] = c;
        }
        r
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OcpSettings {
    pub max_iterations: u32,
    /// On the complementarity, the rows' residuals and the stationarity.
    pub tolerance: f64,
    /// Price of a soft row's slack: linear and quadratic.
    pub slack_l1: f64,
    pub slack_l2: f64,
    /// Warm start: row variables start at least this far from zero.
    pub warm_floor: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OcpStatus {
    Solved,
    MaxIterations,
    /// A factorisation failed or a value went non-finite.
    NumericalError,
}

#[derive(Debug, thiserror::Error)]
pub enum OcpError {
    #[error("stage {stage}: {what}")]
    Shape { stage: usize, what: &'static str },
}

/// The problem's data. Sizes are fixed at [`OcpSolver::new`]; values are
/// rewritten every tick in place.
#[derive(Debug, Clone)]
pub struct OcpQp<const NX: usize, const NU: usize> {
    /// Stage models `x_{k+1} = a x_k + b u_k + c_k`; stage k uses `models[model_of[k]]`.
    pub models: Vec<(SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>)>,
    pub model_of: Vec<usize>,
    pub c: Vec<SVector<f64, NX>>,
    pub x0: SVector<f64, NX>,
    /// Cost of `x_k`, k = 1..=N at index k-1: `x' diag(q_diag) x / 2 + q' x`.
    pub q_diag: Vec<SVector<f64, NX>>,
    pub q: Vec<SVector<f64, NX>>,
    /// Cost of `u_k`: `u' r_mat u / 2 + r' u + u' s x_k`.
    pub r_mat: Vec<SMatrix<f64, NU, NU>>,
    pub r: Vec<SVector<f64, NU>>,
    pub s: Vec<SMatrix<f64, NU, NX>>,
    /// Rows of stage k = 0..=N (stage 0 may not use `x_0`: it is fixed).
    pub rows: Vec<Vec<Row>>,
}

impl<const NX: usize, const NU: usize> OcpQp<NX, NU> {
    /// Zero data for `n` stages with `models` models.
    pub fn zeros(n: usize, models: usize) -> Self {
        OcpQp {
            models: vec![(SMatrix::zeros(), SMatrix::zeros()); models.max(1)],
            model_of: vec![0; n],
            c: vec![SVector::zeros(); n],
            x0: SVector::zeros(),
            q_diag: vec![SVector::zeros(); n],
            q: vec![SVector::zeros(); n],
            r_mat: vec![SMatrix::zeros(); n],
            r: vec![SVector::zeros(); n],
            s: vec![SMatrix::zeros(); n],
            rows: vec![Vec::new(); n + 1],
        }
    }
    pub fn horizon(&self) -> usize {
        self.model_of.len()
    }
}

/// How far an iterate is from optimal.
#[derive(Debug, Clone, Copy)]
struct Residuals {
    /// Mean complementarity (the centring target).
    mu: f64,
    /// Largest complementarity: a mean over hundreds of idle rows would
    /// hide the few active ones, where the first input is decided.
    comp_max: f64,
    /// Largest row residual relative to its row's scale `1 + |h|`: per
    /// row, so an inactive row's placeholder bound does not loosen the rest.
    primal: f64,
    dual: f64,
}

impl Residuals {
    fn finite(&self) -> bool {
        self.mu.is_finite() && self.primal.is_finite() && self.dual.is_finite()
    }
    fn met(&self, tol: f64, tol_dual: f64) -> bool {
        self.comp_max <= tol && self.primal <= tol && self.dual <= tol_dual
    }
}

/// Per-row interior-point variables, in stage order.
#[derive(Debug, Clone, Default)]
struct RowVars {
    t: Vec<f64>,
    lam: Vec<f64>,
    s: Vec<f64>,
    mu: Vec<f64>,
}

impl RowVars {
    fn new(m: usize) -> Self {
        RowVars {
            t: vec![0.0; m],
            lam: vec![0.0; m],
            s: vec![0.0; m],
            mu: vec![0.0; m],
        }
    }
}

#[derive(Debug, Clone)]
pub struct OcpSolver<const NX: usize, const NU: usize> {
    pub settings: OcpSettings,
    n: usize,
    /// First row of each stage in the flat row arrays; `row_start[N+1]` = rows.
    row_start: Vec<usize>,
    /// Scratch for re-checking the shape every solve without allocating.
    shape_buf: Vec<usize>,
    /// A transposed (column r is row r of A) and A's non-zero rows: the
    /// products with A' become sums of contiguous columns.
    a_t: Vec<SMatrix<f64, NX, NX>>,
    a_rows: Vec<Vec<usize>>,
    /// The same for B.
    b_t: Vec<SMatrix<f64, NU, NX>>,
    b_rows: Vec<Vec<usize>>,
    /// A's and B's non-zero columns (for A x + B u).
    a_cols: Vec<Vec<usize>>,
    b_cols: Vec<Vec<usize>>,
    /// Iterate.
    pub x: Vec<SVector<f64, NX>>,
    pub u: Vec<SVector<f64, NU>>,
    v: RowVars,
    /// Which rows are soft (have a slack).
    soft: Vec<bool>,
    /// Newton direction (affine, then combined).
    dx: Vec<SVector<f64, NX>>,
    du: Vec<SVector<f64, NU>>,
    d: RowVars,
    /// Per row: g'z, primal residual, soft-slack residual, weight, rhs term.
    gz: Vec<f64>,
    rp: Vec<f64>,
    rs: Vec<f64>,
    w: Vec<f64>,
    rho: Vec<f64>,
    rt: Vec<f64>,
    rm: Vec<f64>,
    /// Gradients of the Lagrangian (without the dynamics) per stage.
    gx: Vec<SVector<f64, NX>>,
    gu: Vec<SVector<f64, NU>>,
    /// Riccati factors per stage: Cholesky of R-hat and S-hat.
    chol: Vec<SMatrix<f64, NU, NU>>,
    shat: Vec<SMatrix<f64, NU, NX>>,
    kff: Vec<SVector<f64, NU>>,
    lx: Vec<SVector<f64, NX>>,
    lu: Vec<SVector<f64, NU>>,
    pub iterations: u32,
    pub status: OcpStatus,
    /// Start from the previous solution (see [`OcpSolver::initialise`]).
    pub warm: bool,
    has_prev: bool,
    /// Warm start: where stage k's inputs and each row's variables come from
    /// in the previous solution (see [`OcpSolver::set_warm_source`]).
    warm_stage: Vec<usize>,
    warm_row: Vec<usize>,
}

impl<const NX: usize, const NU: usize> OcpSolver<NX, NU> {
    /// Checks the problem's shape and sizes the workspace for it.
    pub fn new(qp: &OcpQp<NX, NU>, settings: OcpSettings) -> Result<Self, OcpError> {
        let mut row_start = Vec::with_capacity(qp.rows.len() + 1);
        check_shape(qp, &mut row_start)?;
        let n = qp.horizon();
        let m = row_start[n + 1];
        let mut solver = OcpSolver {
            settings,
            n,
            shape_buf: Vec::with_capacity(row_start.len()),
            row_start,
            a_t: vec![SMatrix::zeros(); qp.models.len()],
            a_rows: vec![Vec::with_capacity(NX); qp.models.len()],
            b_t: vec![SMatrix::zeros(); qp.models.len()],
            b_rows: vec![Vec::with_capacity(NX); qp.models.len()],
            a_cols: vec![Vec::with_capacity(NX); qp.models.len()],
            b_cols: vec![Vec::with_capacity(NU); qp.models.len()],
            x: vec![SVector::zeros(); n + 1],
            u: vec![SVector::zeros(); n],
            v: RowVars::new(m),
            soft: qp.rows.iter().flatten().map(|r| r.soft).collect(),
            dx: vec![SVector::zeros(); n + 1],
            du: vec![SVector::zeros(); n],
            d: RowVars::new(m),
            gz: vec![0.0; m],
            rp: vec![0.0; m],
            rs: vec![0.0; m],
            w: vec![0.0; m],
            rho: vec![0.0; m],
            rt: vec![0.0; m],
            rm: vec![0.0; m],
            gx: vec![SVector::zeros(); n + 1],
            gu: vec![SVector::zeros(); n],
            chol: vec![SMatrix::zeros(); n],
            shat: vec![SMatrix::zeros(); n],
            kff: vec![SVector::zeros(); n],
            lx: vec![SVector::zeros(); n + 1],
            lu: vec![SVector::zeros(); n],
            iterations: 0,
            status: OcpStatus::MaxIterations,
            warm: true,
            has_prev: false,
            warm_stage: (0..n).map(|k| (k + 1).min(n.saturating_sub(1))).collect(),
            warm_row: Vec::new(),
        };
        solver.match_rows(qp);
        Ok(solver)
    }

    /// Which stage of the previous solution starts each stage of the next
    /// (`source[k]`, k < N): one stage on for a uniform horizon (the
    /// default), the same stage where a longer stage still covers the new
    /// start. Rows follow their stage, matched by their entries.
    pub fn set_warm_source(
        &mut self,
        qp: &OcpQp<NX, NU>,
        source: &[usize],
    ) -> Result<(), OcpError> {
        if source.len() != self.n {
            return Err(OcpError::Shape {
                stage: source.len(),
                what: "warm-start sources: one per stage",
            });
        }
        if let Some(k) = source.iter().position(|&s| s >= self.n) {
            return Err(OcpError::Shape {
                stage: k,
                what: "warm-start source beyond the horizon",
            });
        }
        let mut shape = Vec::with_capacity(self.row_start.len());
        check_shape(qp, &mut shape)?;
        if shape != self.row_start {
            return Err(OcpError::Shape {
                stage: 0,
                what: "not the problem the solver was set up for",
            });
        }
        self.warm_stage.copy_from_slice(source);
        self.match_rows(qp);
        Ok(())
    }

    /// Each row's source: the first unused row of the source stage with the
    /// same entries and softness; itself if none.
    fn match_rows(&mut self, qp: &OcpQp<NX, NU>) {
        let same = |a: &Row, b: &Row| {
            a.soft == b.soft
                && a.tag == b.tag
                && a.len == b.len
                && a.idx[..usize::from(a.len)] == b.idx[..usize::from(b.len)]
        };
        self.warm_row.clear();
        for k in 0..=self.n {
            let src = if k < self.n {
                self.warm_stage[k]
            } else {
                self.n
            };
            let mut used = vec![false; qp.rows[src].len()];
            for (j, row) in qp.rows[k].iter().enumerate() {
                let found = qp.rows[src]
                    .iter()
                    .enumerate()
                    .position(|(i, r)| !used[i] && same(row, r));
                let i = match found {
                    Some(i) => {
                        used[i] = true;
                        self.row_start[src] + i
                    }
                    None => self.row_start[k] + j,
                };
                self.warm_row.push(i);
            }
        }
    }

    /// Complementarity pairs: one per row, two per soft row.
    fn pairs(&self) -> f64 {
        (self.soft.len() + self.soft.iter().filter(|&&s| s).count()).max(1) as f64
    }

    /// Solves `qp` (whose shape must be the one given to [`OcpSolver::new`]:
    /// row counts are checked, and a mismatch is a `NumericalError`).
    pub fn solve(&mut self, qp: &OcpQp<NX, NU>) -> OcpStatus {
        self.iterations = 0;
        self.status = run_for_cpu(self, qp);
        if self.status != OcpStatus::Solved && self.warm && self.has_prev {
            // A warm start far from the new answer: once more from cold.
            let used = self.iterations;
            self.has_prev = false;
            self.status = run_for_cpu(self, qp);
            self.iterations += used;
        }
        self.has_prev = self.status == OcpStatus::Solved;
        self.status
    }

    #[inline(always)]
    fn run(&mut self, qp: &OcpQp<NX, NU>) -> OcpStatus {
        // The shape must be the one the workspace was sized for.
        let mut shape = std::mem::take(&mut self.shape_buf);
        let same = check_shape(qp, &mut shape).is_ok()
            && shape == self.row_start
            && qp.models.len() == self.a_t.len()
            && qp
                .rows
                .iter()
                .flatten()
                .map(|r| r.soft)
                .eq(self.soft.iter().copied());
        self.shape_buf = shape;
        if !same {
            tracing::error!("OCP solver: the problem's shape changed after set-up");
            return OcpStatus::NumericalError;
        }
        if !data_finite(qp) {
            return OcpStatus::NumericalError;
        }
        for (i, (a, b)) in qp.models.iter().enumerate() {
            self.a_t[i] = a.transpose();
            self.b_t[i] = b.transpose();
            nonzero(&mut self.a_rows[i], NX, NX, |r, c| a[(r, c)]);
            nonzero(&mut self.b_rows[i], NX, NU, |r, c| b[(r, c)]);
            nonzero(&mut self.a_cols[i], NX, NX, |c, r| a[(r, c)]);
            nonzero(&mut self.b_cols[i], NU, NX, |c, r| b[(r, c)]);
        }
        self.initialise(qp);
        let tol = self.settings.tolerance;
        // Each row's residual is judged against its own bound (see
        // `residuals`); the dual one against the cost's size: rounding keeps
        // it above an absolute 1e-10 on large gradients.
        let tol_d = dual_tolerance(qp, tol);
        let m = self.pairs();
        for it in 0..self.settings.max_iterations {
            self.iterations = it;
            let res = self.residuals(qp);
            if !res.finite() {
                return OcpStatus::NumericalError;
            }
            if res.met(tol, tol_d) {
                return OcpStatus::Solved;
            }
            let mu = res.mu;
            if !self.factor(qp) {
                return OcpStatus::NumericalError;
            }
            // Predictor: the affine-scaling direction.
            for i in 0..self.v.t.len() {
                self.rt[i] = self.v.t[i] * self.v.lam[i];
                self.rm[i] = self.v.s[i] * self.v.mu[i];
            }
            self.direction(qp);
            let a_aff = self.step_length(1.0);
            let mut mu_aff = 0.0;
            for i in 0..self.v.t.len() {
                mu_aff +=
                    (self.v.t[i] + a_aff * self.d.t[i]) * (self.v.lam[i] + a_aff * self.d.lam[i]);
                if self.soft[i] {
                    mu_aff +=
                        (self.v.s[i] + a_aff * self.d.s[i]) * (self.v.mu[i] + a_aff * self.d.mu[i]);
                }
            }
            mu_aff /= m;
            let sigma = (mu_aff / mu).clamp(0.0, 1.0).powi(3);
            // Corrector: centring plus the second-order term.
            for i in 0..self.v.t.len() {
                self.rt[i] = self.v.t[i] * self.v.lam[i] + self.d.t[i] * self.d.lam[i] - sigma * mu;
                if self.soft[i] {
                    self.rm[i] =
                        self.v.s[i] * self.v.mu[i] + self.d.s[i] * self.d.mu[i] - sigma * mu;
                }
            }
            self.direction(qp);
            let alpha = 0.99 * self.step_length(1.0 / 0.99);
            let alpha = alpha.min(1.0);
            self.take_step(alpha);
        }
        self.iterations = self.settings.max_iterations;
        if self.residuals(qp).met(tol, tol_d) {
            OcpStatus::Solved
        } else {
            OcpStatus::MaxIterations
        }
    }

    /// The start: cold (inputs zero, rows with room), or warm from the last
    /// solution (its inputs one stage on, its row variables kept off the
    /// boundary by the settings' `warm_floor`).
    #[inline(always)]
    fn initialise(&mut self, qp: &OcpQp<NX, NU>) {
        let theta = self.settings.warm_floor;
        let warm = self.warm && self.has_prev;
        if warm {
            // The direction's buffers hold the previous solution meanwhile.
            self.du.copy_from_slice(&self.u);
            self.d.t.copy_from_slice(&self.v.t);
            self.d.lam.copy_from_slice(&self.v.lam);
            self.d.s.copy_from_slice(&self.v.s);
            self.d.mu.copy_from_slice(&self.v.mu);
        }
        self.x[0] = qp.x0;
        for k in 0..self.n {
            if warm {
                self.u[k] = self.du[self.warm_stage[k]];
            } else {
                self.u[k].as_mut_slice().fill(0.0);
            }
            let mi = qp.model_of[k];
            let mut next = qp.c[k];
            self.step(qp, mi, &mut next, &self.x[k], &self.u[k]);
            self.x[k + 1] = next;
        }
        for k in 0..=self.n {
            for (j, row) in qp.rows[k].iter().enumerate() {
                let i = self.row_start[k] + j;
                let gz = self.row_dot(row, k);
                let room = row.h - gz;
                if warm {
                    let from = self.warm_row[i];
                    self.v.t[i] = room.max(theta);
                    self.v.lam[i] = self.d.lam[from].max(theta);
                    if row.soft {
                        self.v.s[i] = self.d.s[from].max(theta);
                        self.v.mu[i] = self.d.mu[from].max(theta);
                    }
                    continue;
                }
                self.v.t[i] = room.max(0.0) + START_ROOM;
                self.v.lam[i] = 1.0;
                if row.soft {
                    // The slack's stationarity holds from the start.
                    self.v.s[i] = 1.0;
                    self.v.mu[i] = (self.settings.slack_l1 + self.settings.slack_l2 - 1.0).max(1.0);
                } else {
                    // Zero marks a hard row in the slack arrays.
                    self.v.s[i] = 0.0;
                    self.v.mu[i] = 0.0;
                }
            }
        }
    }

    /// `next += A x + B u` with model `mi`.
    fn step(
        &self,
        qp: &OcpQp<NX, NU>,
        mi: usize,
        next: &mut SVector<f64, NX>,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) {
        let (a, b) = &qp.models[mi];
        let out = next.as_mut_slice();
        add_to(
            out,
            &combine::<NX>(a.as_slice(), &self.a_cols[mi], x.as_slice()),
        );
        add_to(
            out,
            &combine::<NX>(b.as_slice(), &self.b_cols[mi], u.as_slice()),
        );
    }

    fn row_dot(&self, row: &Row, k: usize) -> f64 {
        let u = self.u.get(k).map_or(&[][..], |u| u.as_slice());
        row.dot(self.x[k].as_slice(), u)
    }

    fn row_dot_dir(&self, row: &Row, k: usize) -> f64 {
        let u = self.du.get(k).map_or(&[][..], |u| u.as_slice());
        row.dot(self.dx[k].as_slice(), u)
    }

    /// Row residuals and gradients at the iterate.
    #[inline(always)]
    fn residuals(&mut self, qp: &OcpQp<NX, NU>) -> Residuals {
        let (l1, l2) = (self.settings.slack_l1, self.settings.slack_l2);
        let n = self.n;
        let mut comp = 0.0;
        let mut comp_max: f64 = 0.0;
        let mut res_p: f64 = 0.0;
        let mut res_d: f64 = 0.0;
        for k in 0..=n {
            if k >= 1 {
                let j = k - 1;
                let mut g = qp.q_diag[j].component_mul(&self.x[k]) + qp.q[j];
                if k < n {
                    g += qp.s[k].tr_mul(&self.u[k]);
                }
                self.gx[k] = g;
            } else {
                self.gx[0].as_mut_slice().fill(0.0);
            }
            if k < n {
                self.gu[k] = qp.r_mat[k] * self.u[k] + qp.r[k] + qp.s[k] * self.x[k];
            }
            for (j, row) in qp.rows[k].iter().enumerate() {
                let i = self.row_start[k] + j;
                let gz = self.row_dot(row, k);
                self.gz[i] = gz;
                let (t, lam) = (self.v.t[i], self.v.lam[i]);
                comp += t * lam;
                comp_max = comp_max.max(t * lam);
                if row.soft {
                    let (s, mu) = (self.v.s[i], self.v.mu[i]);
                    comp += s * mu;
                    comp_max = comp_max.max(s * mu);
                    self.rp[i] = gz + t - row.h - s;
                    self.rs[i] = l2 * s + l1 - lam - mu;
                    res_d = res_d.max(self.rs[i].abs());
                } else {
                    self.rp[i] = gz + t - row.h;
                    self.rs[i] = 0.0;
                }
                res_p = res_p.max(self.rp[i].abs() / (1.0 + row.h.abs()));
                let gu = self.gu.get_mut(k).map_or(&mut [][..], |g| g.as_mut_slice());
                row.add_to(self.gx[k].as_mut_slice(), gu, lam);
            }
        }
        // Costates that zero the state gradients; what is left is on the inputs.
        let mut nu_next = -self.gx[n];
        for k in (0..n).rev() {
            let mi = qp.model_of[k];
            let mut ru = self.gu[k];
            let bn = combine::<NU>(
                self.b_t[mi].as_slice(),
                &self.b_rows[mi],
                nu_next.as_slice(),
            );
            for (r, v) in ru.iter_mut().zip(bn) {
                *r -= v;
            }
            res_d = res_d.max(ru.amax());
            if k >= 1 {
                let mut nu = -self.gx[k];
                add_to(
                    nu.as_mut_slice(),
                    &combine::<NX>(
                        self.a_t[mi].as_slice(),
                        &self.a_rows[mi],
                        nu_next.as_slice(),
                    ),
                );
                nu_next = nu;
            }
        }
        Residuals {
            mu: comp / self.pairs(),
            comp_max,
            primal: res_p,
            dual: res_d,
        }
    }

    /// Row weights and the Riccati factorisation of the Newton matrix.
    #[inline(always)]
    fn factor(&mut self, qp: &OcpQp<NX, NU>) -> bool {
        let l2 = self.settings.slack_l2;
        let n = self.n;
        for i in 0..self.v.t.len() {
            let mut w = self.v.t[i] / self.v.lam[i];
            if self.soft[i] {
                w += 1.0 / (l2 + self.v.mu[i] / self.v.s[i]);
            }
            self.w[i] = w;
        }
        // P at stage N.
        let mut p = SMatrix::<f64, NX, NX>::from_diagonal(&qp.q_diag[n - 1]);
        self.add_rows_xx(qp, n, &mut p);
        let mut m = SMatrix::<f64, NX, NX>::zeros();
        let mut pb = SMatrix::<f64, NX, NU>::zeros();
        let mut qh = SMatrix::<f64, NX, NX>::zeros();
        for k in (0..n).rev() {
            let mi = qp.model_of[k];
            let (a, b) = &qp.models[mi];
            let (at, a_rows, a_cols) =
                (self.a_t[mi].as_slice(), &self.a_rows[mi], &self.a_cols[mi]);
            let (bt, b_rows) = (self.b_t[mi].as_slice(), &self.b_rows[mi]);
            // Column-major slices: column c of an NX-row matrix is [c*NX, (c+1)*NX).
            // M = P A and N = P B over their non-zero columns (the others stay 0).
            m.as_mut_slice().fill(0.0);
            pb.as_mut_slice().fill(0.0);
            {
                let (ps, ms, ns) = (p.as_slice(), m.as_mut_slice(), pb.as_mut_slice());
                for &c in a_cols {
                    let col = combine::<NX>(ps, a_rows, &a.as_slice()[c * NX..(c + 1) * NX]);
                    ms[c * NX..(c + 1) * NX].copy_from_slice(&col);
                }
                for &c in &self.b_cols[mi] {
                    let col = combine::<NX>(ps, b_rows, &b.as_slice()[c * NX..(c + 1) * NX]);
                    ns[c * NX..(c + 1) * NX].copy_from_slice(&col);
                }
            }
            // R-hat = R + B'PB + rows; S-hat = S + B'PA + rows; Q-hat = Q + A'PA + rows.
            let mut rh = qp.r_mat[k];
            let mut sh = qp.s[k];
            {
                let ns = pb.as_slice();
                let shs = sh.as_mut_slice();
                let rhs = rh.as_mut_slice();
                for u in 0..NU {
                    let nu_col = &ns[u * NX..(u + 1) * NX];
                    // S-hat' = A'N, column by column.
                    let col = combine::<NX>(at, a_rows, nu_col);
                    for (c, v) in col.iter().enumerate() {
                        shs[c * NU + u] += v;
                    }
                    add_to(
                        &mut rhs[u * NU..(u + 1) * NU],
                        &combine::<NU>(bt, b_rows, nu_col),
                    );
                }
            }
            if k >= 1 {
                qh.as_mut_slice().fill(0.0);
                for i in 0..NX {
                    qh[(i, i)] = qp.q_diag[k - 1][i];
                }
                let ms = m.as_slice();
                let qs = qh.as_mut_slice();
                // M's zero columns add nothing.
                for &j in a_cols {
                    let col = combine::<NX>(at, a_rows, &ms[j * NX..(j + 1) * NX]);
                    add_to(&mut qs[j * NX..(j + 1) * NX], &col);
                }
                self.add_rows_xx(qp, k, &mut qh);
            }
            self.add_rows_u(qp, k, &mut rh, &mut sh);
            let Some(l) = cholesky(&rh) else {
                return false;
            };
            self.chol[k] = l;
            self.shat[k] = sh;
            if k >= 1 {
                // P = Q-hat - S-hat' R-hat^-1 S-hat = Q-hat - Y'Y, Y = L^-1 S-hat,
                // column by column over Y' (NX x NU), then made exactly symmetric.
                let y = lower_solve(&l, &sh);
                let yt = y.transpose();
                let (ys, yts, qs) = (y.as_slice(), yt.as_slice(), qh.as_slice());
                let all: [usize; NU] = std::array::from_fn(|u| u);
                let ps = p.as_mut_slice();
                for j in 0..NX {
                    let yy = combine::<NX>(yts, &all, &ys[j * NU..(j + 1) * NU]);
                    for i in j..NX {
                        ps[j * NX + i] = qs[j * NX + i] - yy[i];
                    }
                }
                for j in 0..NX {
                    for i in j + 1..NX {
                        ps[i * NX + j] = ps[j * NX + i];
                    }
                }
            }
        }
        true
    }

    /// Adds the rows' `g_x g_x' / w` of stage k to `h`.
    #[inline(always)]
    fn add_rows_xx(&self, qp: &OcpQp<NX, NU>, k: usize, h: &mut SMatrix<f64, NX, NX>) {
        for (j, row) in qp.rows[k].iter().enumerate() {
            let wi = 1.0 / self.w[self.row_start[k] + j];
            for a in 0..row.len as usize {
                let ia = row.idx[a] as usize;
                if ia >= NX {
                    continue;
                }
                for b in 0..row.len as usize {
                    let ib = row.idx[b] as usize;
                    if ib < NX {
                        h[(ia, ib)] += wi * row.coef[a] * row.coef[b];
                    }
                }
            }
        }
    }

    /// Adds the rows' input and cross terms of stage k.
    #[inline(always)]
    fn add_rows_u(
        &self,
        qp: &OcpQp<NX, NU>,
        k: usize,
        rh: &mut SMatrix<f64, NU, NU>,
        sh: &mut SMatrix<f64, NU, NX>,
    ) {
        for (j, row) in qp.rows[k].iter().enumerate() {
            let wi = 1.0 / self.w[self.row_start[k] + j];
            for a in 0..row.len as usize {
                let ia = row.idx[a] as usize;
                if ia < NX {
                    continue;
                }
                for b in 0..row.len as usize {
                    let ib = row.idx[b] as usize;
                    let v = wi * row.coef[a] * row.coef[b];
                    if ib >= NX {
                        rh[(ia - NX, ib - NX)] += v;
                    } else {
                        sh[(ia - NX, ib)] += v;
                    }
                }
            }
        }
    }

    /// The Newton direction for the current `rt`, `rm` (factor first).
    #[inline(always)]
    fn direction(&mut self, qp: &OcpQp<NX, NU>) {
        let l2 = self.settings.slack_l2;
        let n = self.n;
        // Row terms of the right-hand side.
        for i in 0..self.v.t.len() {
            let lam = self.v.lam[i];
            let mut rho = self.rp[i] - self.rt[i] / lam;
            if self.soft[i] {
                let (s, mu) = (self.v.s[i], self.v.mu[i]);
                rho += (self.rs[i] + self.rm[i] / s) / (l2 + mu / s);
            }
            self.rho[i] = rho;
        }
        for k in 0..=n {
            self.lx[k] = self.gx[k];
            if k < n {
                self.lu[k] = self.gu[k];
            }
            for (j, row) in qp.rows[k].iter().enumerate() {
                let i = self.row_start[k] + j;
                let f = self.rho[i] / self.w[i];
                let lu = self.lu.get_mut(k).map_or(&mut [][..], |g| g.as_mut_slice());
                row.add_to(self.lx[k].as_mut_slice(), lu, f);
            }
        }
        // Backward: p_k = q-hat + S-hat' k_ff, with q-hat = l_x + A' p_{k+1}.
        let mut p = self.lx[n];
        for k in (0..n).rev() {
            let mi = qp.model_of[k];
            let mut sh = self.lu[k];
            add_to(
                sh.as_mut_slice(),
                &combine::<NU>(self.b_t[mi].as_slice(), &self.b_rows[mi], p.as_slice()),
            );
            let kff = -chol_solve(&self.chol[k], &sh);
            self.kff[k] = kff;
            if k >= 1 {
                let mut next = self.lx[k];
                let shs = self.shat[k].as_slice();
                for (c, v) in next.iter_mut().enumerate() {
                    let col = &shs[c * NU..(c + 1) * NU];
                    *v += col.iter().zip(kff.iter()).map(|(a, b)| a * b).sum::<f64>();
                }
                add_to(
                    next.as_mut_slice(),
                    &combine::<NX>(self.a_t[mi].as_slice(), &self.a_rows[mi], p.as_slice()),
                );
                p = next;
            }
        }
        // Forward.
        self.dx[0].as_mut_slice().fill(0.0);
        for k in 0..n {
            let mi = qp.model_of[k];
            let sx = mat_vec(&self.shat[k], &self.dx[k]);
            let du = self.kff[k] - chol_solve(&self.chol[k], &sx);
            self.du[k] = du;
            let mut next = SVector::<f64, NX>::zeros();
            self.step(qp, mi, &mut next, &self.dx[k], &du);
            self.dx[k + 1] = next;
        }
        // Rows' directions.
        for k in 0..=n {
            for (j, row) in qp.rows[k].iter().enumerate() {
                let i = self.row_start[k] + j;
                let dgz = self.row_dot_dir(row, k);
                let (t, lam) = (self.v.t[i], self.v.lam[i]);
                let dlam = (dgz + self.rho[i]) / self.w[i];
                self.d.lam[i] = dlam;
                self.d.t[i] = (-self.rt[i] - t * dlam) / lam;
                if row.soft {
                    let (s, mu) = (self.v.s[i], self.v.mu[i]);
                    let ds = (dlam - self.rs[i] - self.rm[i] / s) / (l2 + mu / s);
                    self.d.s[i] = ds;
                    self.d.mu[i] = (-self.rm[i] - mu * ds) / s;
                } else {
                    self.d.s[i] = 0.0;
                    self.d.mu[i] = 0.0;
                }
            }
        }
    }

    /// Largest step (at most `cap`) keeping the row variables positive.
    #[inline(always)]
    fn step_length(&self, cap: f64) -> f64 {
        // A hard row's slack direction is zero: it never limits.
        let limit = |a: f64, v: &[f64], d: &[f64]| {
            v.iter()
                .zip(d)
                .fold(a, |a, (&v, &d)| if d < 0.0 { a.min(-v / d) } else { a })
        };
        let a = limit(cap, &self.v.t, &self.d.t);
        let a = limit(a, &self.v.lam, &self.d.lam);
        let a = limit(a, &self.v.s, &self.d.s);
        limit(a, &self.v.mu, &self.d.mu)
    }

    #[inline(always)]
    fn take_step(&mut self, alpha: f64) {
        for k in 0..=self.n {
            self.x[k] += alpha * self.dx[k];
        }
        for k in 0..self.n {
            self.u[k] += alpha * self.du[k];
        }
        for i in 0..self.v.t.len() {
            self.v.t[i] += alpha * self.d.t[i];
            self.v.lam[i] += alpha * self.d.lam[i];
            if self.soft[i] {
                self.v.s[i] += alpha * self.d.s[i];
                self.v.mu[i] += alpha * self.d.mu[i];
            }
        }
    }

    /// The slack of row `i` of stage `k` (0 for hard rows).
    pub fn row_slack(&self, k: usize, j: usize) -> f64 {
        self.v.s.get(self.row_start[k] + j).copied().unwrap_or(0.0)
    }
    /// Largest soft-row slack.
    pub fn max_slack(&self) -> f64 {
        self.v.s.iter().copied().fold(0.0, f64::max)
    }
}

/// One solve, compiled also for AVX2 with FMA and chosen at run time where
/// the CPU has them: the kernels are small fixed-size products, and the
/// build itself targets any x86-64.
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn run_for_cpu<const NX: usize, const NU: usize>(
    solver: &mut OcpSolver<NX, NU>,
    qp: &OcpQp<NX, NU>,
) -> OcpStatus {
    solver.run(qp)
}

/// Checks sizes and row indices; `row_start` gets where each stage's rows
/// start (and the row count last).
fn check_shape<const NX: usize, const NU: usize>(
    qp: &OcpQp<NX, NU>,
    row_start: &mut Vec<usize>,
) -> Result<(), OcpError> {
    let n = qp.horizon();
    let shape = |stage, what| Err(OcpError::Shape { stage, what });
    if n == 0 {
        return shape(0, "no stages");
    }
    if NX + NU > usize::from(u8::MAX) {
        return shape(0, "more states than the solver takes");
    }
    if qp.rows.len() != n + 1
        || qp.c.len() != n
        || qp.q_diag.len() != n
        || qp.q.len() != n
        || qp.r_mat.len() != n
        || qp.r.len() != n
        || qp.s.len() != n
    {
        return shape(0, "data vectors do not match the horizon");
    }
    for (k, &m) in qp.model_of.iter().enumerate() {
        if m >= qp.models.len() {
            return shape(k, "model index out of range");
        }
    }
    row_start.clear();
    let mut m = 0;
    for (k, rows) in qp.rows.iter().enumerate() {
        row_start.push(m);
        for r in rows {
            if r.len as usize > ROW_MAX {
                return shape(k, "row with too many entries");
            }
            for &j in &r.idx[..r.len as usize] {
                let j = j as usize;
                if j >= NX + NU || (k == n && j >= NX) {
                    return shape(k, "row index out of range");
                }
                if k == 0 && j < NX {
                    return shape(k, "row on the fixed initial state");
                }
            }
        }
        m += rows.len();
    }
    row_start.push(m);
    Ok(())
}

/// The dual tolerance: `tol` times one plus the largest cost term.
fn dual_tolerance<const NX: usize, const NU: usize>(qp: &OcpQp<NX, NU>, tol: f64) -> f64 {
    let amax = |v: &[f64]| v.iter().fold(0.0_f64, |a, x| a.max(x.abs()));
    let g =
        qp.q.iter()
            .map(|v| amax(v.as_slice()))
            .chain(qp.r.iter().map(|v| amax(v.as_slice())))
            .fold(0.0_f64, f64::max);
    tol * (1.0 + g)
}

fn data_finite<const NX: usize, const NU: usize>(qp: &OcpQp<NX, NU>) -> bool {
    let fin = |v: &[f64]| v.iter().all(|x| x.is_finite());
    qp.models
        .iter()
        .all(|(a, b)| fin(a.as_slice()) && fin(b.as_slice()))
        && fin(qp.x0.as_slice())
        && qp.c.iter().all(|v| fin(v.as_slice()))
        && qp.q_diag.iter().all(|v| fin(v.as_slice()))
        && qp.q.iter().all(|v| fin(v.as_slice()))
        && qp.r_mat.iter().all(|v| fin(v.as_slice()))
        && qp.r.iter().all(|v| fin(v.as_slice()))
        && qp.s.iter().all(|v| fin(v.as_slice()))
        && qp
            .rows
            .iter()
            .flatten()
            .all(|r| r.h.is_finite() && fin(&r.coef))
}

/// The `i < n` for which some `j < m` has `at(i, j) != 0`, into `dst`.
fn nonzero(dst: &mut Vec<usize>, n: usize, m: usize, at: impl Fn(usize, usize) -> f64) {
    dst.clear();
    dst.extend((0..n).filter(|&i| (0..m).any(|j| at(i, j) != 0.0)));
}

/// `sum over c in cols of v[c] M[:, c]`, M column-major with `N`-long
/// columns (the other columns zero). With M = A' (`a_t`) it is A'v, the
/// columns being A's non-zero rows. The sum stays in registers: one store
/// per column, not one per term.
fn combine<const N: usize>(m: &[f64], cols: &[usize], v: &[f64]) -> [f64; N] {
    let mut acc = [0.0; N];
    for &c in cols {
        let (Some(col), Some(&x)) = (m.get(c * N..(c + 1) * N), v.get(c)) else {
            continue;
        };
        let Ok(col) = <&[f64; N]>::try_from(col) else {
            continue;
        };
        for (o, a) in acc.iter_mut().zip(col) {
            *o += a * x;
        }
    }
    acc
}

/// `out += v`.
fn add_to(out: &mut [f64], v: &[f64]) {
    for (o, x) in out.iter_mut().zip(v) {
        *o += x;
    }
}

/// Lower Cholesky factor, or `None` if `a` is not positive definite.
fn cholesky<const N: usize>(a: &SMatrix<f64, N, N>) -> Option<SMatrix<f64, N, N>> {
    let mut l = SMatrix::<f64, N, N>::zeros();
    for j in 0..N {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        if !(d > 0.0 && d.is_finite()) {
            return None;
        }
        let d = d.sqrt();
        l[(j, j)] = d;
        for i in j + 1..N {
            let mut v = a[(i, j)];
            for k in 0..j {
                v -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = v / d;
        }
    }
    Some(l)
}

/// `m v`, column by column.
fn mat_vec<const R: usize, const C: usize>(
    m: &SMatrix<f64, R, C>,
    v: &SVector<f64, C>,
) -> SVector<f64, R> {
    let mut out = [0.0; R];
    let ms = m.as_slice();
    for c in 0..C {
        let col = &ms[c * R..(c + 1) * R];
        let x = v[c];
        for (o, a) in out.iter_mut().zip(col) {
            *o += a * x;
        }
    }
    SVector::from(out)
}

/// `L^-1 B` for lower-triangular `L` (one division per row of `L`, not
/// per entry: divisions are slow and serial).
fn lower_solve<const N: usize, const C: usize>(
    l: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, C>,
) -> SMatrix<f64, N, C> {
    let inv: [f64; N] = std::array::from_fn(|i| 1.0 / l[(i, i)]);
    let mut y = *b;
    for c in 0..C {
        for i in 0..N {
            let mut v = y[(i, c)];
            for k in 0..i {
                v -= l[(i, k)] * y[(k, c)];
            }
            y[(i, c)] = v * inv[i];
        }
    }
    y
}

/// `(L L')^-1 b`.
fn chol_solve<const N: usize>(l: &SMatrix<f64, N, N>, b: &SVector<f64, N>) -> SVector<f64, N> {
    let inv: [f64; N] = std::array::from_fn(|i| 1.0 / l[(i, i)]);
    let mut y = *b;
    for i in 0..N {
        let mut v = y[i];
        for k in 0..i {
            v -= l[(i, k)] * y[k];
        }
        y[i] = v * inv[i];
    }
    for i in (0..N).rev() {
        let mut v = y[i];
        for k in i + 1..N {
            v -= l[(k, i)] * y[k];
        }
        y[i] = v * inv[i];
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> OcpSettings {
        OcpSettings {
            max_iterations: 50,
            tolerance: 1e-9,
            slack_l1: 100.0,
            slack_l2: 1.0,
            warm_floor: 0.3,
        }
    }

    /// A double integrator driven to 1 m: unconstrained, the answer is the LQR's.
    fn double_integrator(n: usize) -> OcpQp<2, 1> {
        let mut qp = OcpQp::<2, 1>::zeros(n, 1);
        let dt = 0.1;
        qp.models[0] = (
            SMatrix::<f64, 2, 2>::new(1.0, dt, 0.0, 1.0),
            SMatrix::<f64, 2, 1>::new(0.5 * dt * dt, dt),
        );
        for k in 0..n {
            qp.q_diag[k] = SVector::<f64, 2>::new(10.0, 1.0);
            qp.q[k] = SVector::<f64, 2>::new(-10.0, 0.0);
            qp.r_mat[k] = SMatrix::<f64, 1, 1>::new(0.1);
        }
        qp
    }

    #[test]
    fn unconstrained_matches_the_normal_equations() {
        let n = 15;
        let qp = double_integrator(n);
        let mut s = OcpSolver::new(&qp, settings()).unwrap();
        assert_eq!(s.solve(&qp), OcpStatus::Solved);
        // Condensed: x = G u + x0-terms; minimise over u by least squares.
        let (a, b) = qp.models[0];
        let mut g = nalgebra::DMatrix::<f64>::zeros(2 * n, n);
        for k in 0..n {
            let mut col = b;
            for j in k..n {
                g.view_mut((2 * j, k), (2, 1)).copy_from(&col);
                col = a * col;
            }
        }
        let qd = nalgebra::DMatrix::from_diagonal(&nalgebra::DVector::from_fn(2 * n, |i, _| {
            if i % 2 == 0 {
                10.0
            } else {
                1.0
            }
        }));
        let lin = nalgebra::DVector::from_fn(2 * n, |i, _| if i % 2 == 0 { -10.0 } else { 0.0 });
        let h = g.transpose() * &qd * &g + nalgebra::DMatrix::identity(n, n) * 0.1;
        let f = g.transpose() * lin;
        let u = h.lu().solve(&(-f)).unwrap();
        for k in 0..n {
            assert!(
                (s.u[k][0] - u[k]).abs() < 1e-6,
                "{k}: {} vs {}",
                s.u[k][0],
                u[k]
            );
        }
    }

    /// The double integrator with its input within +-0.5.
    fn bounded_input(n: usize) -> OcpQp<2, 1> {
        let mut qp = double_integrator(n);
        for k in 0..n {
            qp.rows[k] = vec![
                Row::new(&[(2, 1.0)], 0.5, false),
                Row::new(&[(2, -1.0)], 0.5, false),
            ];
        }
        qp
    }

    #[test]
    fn input_bounds_hold_and_bind() {
        let n = 15;
        let qp = bounded_input(n);
        let mut s = OcpSolver::new(&qp, settings()).unwrap();
        assert_eq!(s.solve(&qp), OcpStatus::Solved);
        assert!(s.iterations < 30, "{}", s.iterations);
        assert!((s.u[0][0] - 0.5).abs() < 1e-6, "{}", s.u[0][0]);
        assert!(s.u.iter().all(|u| u[0].abs() <= 0.5 + 1e-7));
    }

    #[test]
    fn a_soft_state_bound_is_violated_only_as_priced() {
        let n = 15;
        let mut qp = double_integrator(n);
        // Velocity <= 0.2, softly, cheap: the pull to 1 m wins a little.
        for k in 1..=n {
            qp.rows[k] = vec![Row::new(&[(1, 1.0)], 0.2, true)];
        }
        let mut cheap = settings();
        cheap.slack_l1 = 0.0;
        let mut s = OcpSolver::new(&qp, cheap).unwrap();
        assert_eq!(s.solve(&qp), OcpStatus::Solved);
        let vmax = s.x.iter().map(|x| x[1]).fold(f64::MIN, f64::max);
        assert!(vmax > 0.2 + 1e-3, "cheap slack unused: {vmax}");
        // An exact penalty: with a high linear price, the bound holds.
        let mut s = OcpSolver::new(&qp, settings()).unwrap();
        assert_eq!(s.solve(&qp), OcpStatus::Solved);
        let vmax = s.x.iter().map(|x| x[1]).fold(f64::MIN, f64::max);
        assert!(vmax <= 0.2 + 1e-6, "{vmax}");
        assert!(s.max_slack() < 1e-6);
    }

    #[test]
    fn bad_shapes_are_errors() {
        let mut qp = double_integrator(5);
        qp.rows[0] = vec![Row::new(&[(0, 1.0)], 1.0, false)];
        assert!(OcpSolver::new(&qp, settings()).is_err());
        let mut qp = double_integrator(5);
        qp.rows[5] = vec![Row::new(&[(2, 1.0)], 1.0, false)];
        assert!(OcpSolver::new(&qp, settings()).is_err());
        let mut qp = double_integrator(5);
        qp.model_of[2] = 3;
        assert!(OcpSolver::new(&qp, settings()).is_err());
    }

    #[test]
    fn a_shape_changed_after_set_up_is_a_status_not_a_panic() {
        let mut qp = double_integrator(5);
        qp.rows[3] = vec![Row::new(&[(2, 1.0)], 1.0, false)];
        let mut s = OcpSolver::new(&qp, settings()).unwrap();
        assert_eq!(s.solve(&qp), OcpStatus::Solved);
        qp.rows[3][0].idx[0] = 200;
        assert_eq!(s.solve(&qp), OcpStatus::NumericalError);
        qp.rows[3][0].idx[0] = 2;
        qp.rows[2].push(Row::new(&[(2, 1.0)], 1.0, false));
        assert_eq!(s.solve(&qp), OcpStatus::NumericalError);
        qp.rows[2].clear();
        qp.rows.pop();
        assert_eq!(s.solve(&qp), OcpStatus::NumericalError);
    }

    /// Warm starts change where the iteration starts, never the answer:
    /// after a tick's shift, from either source map, the solution is the
    /// cold one's. Rows of another stage shape still find their match.
    #[test]
    fn a_warm_start_from_any_source_reaches_the_cold_answer() {
        let n = 12;
        let mut qp = bounded_input(n);
        for k in (2..n).step_by(3) {
            qp.rows[k].push(Row::new(&[(1, 1.0)], 0.3, true));
        }
        let cold = |qp: &OcpQp<2, 1>| {
            let mut s = OcpSolver::new(qp, settings()).unwrap();
            s.warm = false;
            assert_eq!(s.solve(qp), OcpStatus::Solved);
            s.u.clone()
        };
        // Stages 0..6 one tick long, the rest two: those map to themselves.
        let shifted: Vec<usize> = (0..n).map(|k| if k < 6 { k + 1 } else { k }).collect();
        for source in [None, Some(shifted)] {
            let mut s = OcpSolver::new(&qp, settings()).unwrap();
            if let Some(src) = &source {
                s.set_warm_source(&qp, src).unwrap();
            }
            assert_eq!(s.solve(&qp), OcpStatus::Solved);
            // The next tick: moved on and with a new goal.
            let mut next = qp.clone();
            next.x0 = SVector::<f64, 2>::new(0.3, 0.4);
            for k in 0..n {
                next.q[k] = SVector::<f64, 2>::new(-10.0 * 1.5, 0.0);
            }
            assert_eq!(s.solve(&next), OcpStatus::Solved);
            let want = cold(&next);
            for k in 0..n {
                assert!((s.u[k][0] - want[k][0]).abs() < 1e-6, "{source:?} {k}");
            }
        }
        let mut s = OcpSolver::new(&qp, settings()).unwrap();
        assert!(s.set_warm_source(&qp, &[1; 5]).is_err());
        assert!(s.set_warm_source(&qp, &vec![n; n]).is_err());
        let other = bounded_input(n);
        assert!(s.set_warm_source(&other, &vec![1; n]).is_err());
    }

    /// A line gone slack leaves its row open (`h` = 1e3, as the MPC's
    /// placeholder): the active input bound must still be met to the
    /// tolerance, and the answer be the one without the open row.
    #[test]
    fn an_open_row_does_not_loosen_the_active_rows() {
        let n = 15;
        let mut loose = settings();
        loose.tolerance = 1e-4;
        let with_open = |open: bool| {
            let mut qp = bounded_input(n);
            for k in 0..n {
                qp.rows[k][0].h = 0.05;
                qp.q[k] = SVector::<f64, 2>::new(-50.0, 0.0);
                if open {
                    qp.rows[k + 1].push(Row::new(&[(0, 1.0), (1, 1.0)], 1e3, true));
                }
            }
            qp
        };
        let qp = with_open(true);
        let mut s = OcpSolver::new(&qp, loose).unwrap();
        s.warm = false;
        assert_eq!(s.solve(&qp), OcpStatus::Solved);
        let reference = with_open(false);
        let mut r = OcpSolver::new(&reference, settings()).unwrap();
        assert_eq!(r.solve(&reference), OcpStatus::Solved);
        for k in 0..n {
            let over = s.u[k][0] - 0.05;
            assert!(over <= 1e-4 * 1.05, "stage {k}: bound exceeded by {over}");
            let d = (s.u[k][0] - r.u[k][0]).abs();
            assert!(d < 1e-3, "stage {k}: {} vs {}", s.u[k][0], r.u[k][0]);
        }
    }

    #[test]
    fn nan_data_is_a_status_not_a_panic() {
        let mut qp = double_integrator(5);
        qp.q[2][0] = f64::NAN;
        let mut s = OcpSolver::new(&qp, settings()).unwrap();
        assert_eq!(s.solve(&qp), OcpStatus::NumericalError);
    }
}
