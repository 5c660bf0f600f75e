//! The team QP cut into optimal-control problems for [`crate::ocp`].
//!
//! The model splits into parts nothing couples: the UAV's altitude (its own
//! states, input and rows; the tether band's radius is fixed per tick), and
//! the boat's sway (no input moves it: simulated, not optimised). What is
//! left (object, boat surge and yaw, UAV in the plane) is one problem. Each
//! part carries its previous inputs as states, so the rate penalty stays a
//! stage cost. The optimum is the same as the whole QP's, with one slack per
//! soft row instead of one per stage. Each declared row goes to the one part
//! that holds all its variables; a row no part holds is a set-up error.

use super::export::{self, OcpExport};
use super::{Limits, QpBackend, Solve, SolveStatus};
use crate::model::ix;
use crate::ocp::{OcpQp, OcpSettings, OcpSolver, OcpStatus, Row};
use crate::qp::{declare, Pattern, RowDecl, Slack, TickQp, Var, OPEN};

/// A declared row as a part holds it: its stage in the QP, and what it is.
#[derive(Debug, Clone, Copy)]
struct Held {
    stage: usize,
    decl: RowDecl,
}

/// One part of the problem: which model states and inputs it owns, and per
/// OCP stage the declared rows behind `qp.rows[k]`, in the same order.
#[derive(Debug, Clone)]
struct Part<const NX: usize, const NU: usize> {
    states: Vec<usize>,
    inputs: Vec<usize>,
    held: Vec<Vec<Held>>,
    qp: OcpQp<NX, NU>,
    solver: OcpSolver<NX, NU>,
}

/// What the split solver needs of a part, whatever its size.
trait Piece: std::fmt::Debug + Send {
    fn fill(&mut self, qp: &TickQp, free: &FreeStates);
    fn solve(&mut self) -> OcpStatus;
    fn iterations(&self) -> u32;
    fn warm_from(&mut self, source: &[usize]) -> Result<(), String>;
    /// Writes stage k's x_{k+1} and u_k into the model's indices and raises
    /// `slack` to this part's largest (band rows, other rows).
    fn stage(&self, k: usize, x: &mut [f64], u: &mut [f64], slack: &mut [f64; 2]);
    /// The filled problem, written out for a peer solver.
    fn export(&self) -> OcpExport;
}

impl<const NX: usize, const NU: usize> Part<NX, NU> {
    fn new(
        (states, inputs): Group,
        held: Vec<Vec<Held>>,
        settings: OcpSettings,
    ) -> Result<Self, String> {
        if states.len() + inputs.len() != NX || inputs.len() != NU {
            return Err("part sizes do not match".into());
        }
        let n = held.len().saturating_sub(1);
        let mut qp = OcpQp::<NX, NU>::zeros(n, 2);
        for (rows, held) in qp.rows.iter_mut().zip(&held) {
            *rows = held
                .iter()
                .map(|h| shaped_row(&h.decl, (states, inputs), NX))
                .collect::<Result<_, _>>()?;
        }
        let solver = OcpSolver::new(&qp, settings).map_err(|e| e.to_string())?;
        Ok(Part {
            states: states.to_vec(),
            inputs: inputs.to_vec(),
            held,
            qp,
            solver,
        })
    }

    /// The models and the cost, in this part's indices.
    fn fill_model(&mut self, t: &TickQp, free: &FreeStates) {
        let ns = self.states.len();
        for (m, model) in t.models.iter().enumerate() {
            let (a, b) = &mut self.qp.models[m];
            a.as_mut_slice().fill(0.0);
            b.as_mut_slice().fill(0.0);
            for (i, &si) in self.states.iter().enumerate() {
                for (j, &sj) in self.states.iter().enumerate() {
                    a[(i, j)] = model.a[(si, sj)];
                }
                for (j, &uj) in self.inputs.iter().enumerate() {
                    b[(i, j)] = model.b[(si, uj)];
                }
            }
            for j in 0..NU {
                b[(ns + j, j)] = 1.0;
            }
        }
        self.qp.model_of.copy_from_slice(&t.model_of);
        for (i, &si) in self.states.iter().enumerate() {
            self.qp.x0[i] = t.x0[si];
        }
        for (j, &uj) in self.inputs.iter().enumerate() {
            self.qp.x0[ns + j] = t.last_input[uj];
        }
        for k in 0..t.horizon() {
            let model = t.model(k);
            // The affine term, and what the free states push in.
            for (i, &si) in self.states.iter().enumerate() {
                let mut c: f64 = model.c[si];
                for (f, &sf) in free.states.iter().enumerate() {
                    c += model.a[(si, sf)] * free.x[k][f];
                }
                self.qp.c[k][i] = c;
            }
            for j in ns..NX {
                self.qp.c[k][j] = 0.0;
            }
        }
        self.fill_cost(t);
    }

    fn fill_cost(&mut self, t: &TickQp) {
        let (ns, n, nx_model) = (self.states.len(), t.horizon(), t.dims.nx);
        for k in 0..n {
            let w = t.stage_weight[k];
            let later = k + 1 < n;
            for (i, &si) in self.states.iter().enumerate() {
                let q = 2.0 * w * t.q_diag[si];
                self.qp.q_diag[k][i] = q;
                self.qp.q[k][i] = -q * t.reference[k * nx_model + si];
            }
            self.qp.r_mat[k].as_mut_slice().fill(0.0);
            self.qp.s[k].as_mut_slice().fill(0.0);
            for (j, &uj) in self.inputs.iter().enumerate() {
                let (r, wr) = (t.r_diag[uj], t.w_diag[uj]);
                // The rate term of x_{k+1}'s previous input (u_k) belongs
                // to the next stage's (u_{k+1} - u_k)^2.
                self.qp.q_diag[k][ns + j] = if later { 2.0 * wr } else { 0.0 };
                self.qp.q[k][ns + j] = 0.0;
                self.qp.r_mat[k][(j, j)] = 2.0 * (r + wr);
                self.qp.r[k][j] = 0.0;
                self.qp.s[k][(j, ns + j)] = -2.0 * wr;
            }
        }
    }

    /// Every held row's values for this tick.
    fn fill_rows(&mut self, t: &TickQp) {
        for (rows, held) in self.qp.rows.iter_mut().zip(&self.held) {
            for (row, h) in rows.iter_mut().zip(held) {
                let (c, bound) = h.decl.value(t, h.stage);
                let len = usize::from(row.len).min(c.len());
                row.coef[..len].copy_from_slice(&c[..len]);
                row.h = bound;
            }
        }
    }
}

impl<const NX: usize, const NU: usize> Piece for Part<NX, NU> {
    fn fill(&mut self, qp: &TickQp, free: &FreeStates) {
        self.fill_model(qp, free);
        self.fill_rows(qp);
    }

    fn solve(&mut self) -> OcpStatus {
        self.solver.solve(&self.qp)
    }

    fn iterations(&self) -> u32 {
        self.solver.iterations
    }

    /// Where each stage's warm start comes from (see `OcpSolver::set_warm_source`).
    fn warm_from(&mut self, source: &[usize]) -> Result<(), String> {
        self.solver
            .set_warm_source(&self.qp, source)
            .map_err(|e| e.to_string())
    }

    fn stage(&self, k: usize, x: &mut [f64], u: &mut [f64], slack: &mut [f64; 2]) {
        let s = &self.solver;
        for (i, &m) in self.states.iter().enumerate() {
            x[m] = s.x[k + 1][i];
        }
        for (j, &m) in self.inputs.iter().enumerate() {
            u[m] = s.u[k][j];
        }
        for (j, h) in self.held[k + 1].iter().enumerate() {
            let class = match h.decl.slack {
                Slack::Hard => continue,
                Slack::Band => 0,
                Slack::Bound => 1,
            };
            slack[class] = slack[class].max(s.row_slack(k + 1, j));
        }
    }

    fn export(&self) -> OcpExport {
        let mut values = Vec::new();
        export::values(&self.qp, &mut values);
        OcpExport {
            shape: export::shape(&self.qp, &self.inputs, &self.solver.settings),
            values,
        }
    }
}

/// A declared row's shape in a part with `nx` OCP states (values come each
/// tick): a kept state's index, or `nx + j` for the part's input j.
fn shaped_row(d: &RowDecl, (states, inputs): Group, nx: usize) -> Result<Row, String> {
    let mut entries = Vec::with_capacity(d.vars().len());
    for &v in d.vars() {
        let i = match v {
            Var::State(s) => states.iter().position(|&m| m == s),
            Var::Input(u) => inputs.iter().position(|&m| m == u).map(|j| nx + j),
        };
        let i = i.ok_or_else(|| format!("row {:?}: {v:?} is not in its part", d.name))?;
        entries.push((i, 0.0));
    }
    let mut row = Row::new(&entries, OPEN, d.slack != Slack::Hard);
    row.tag = d.name.tag();
    Ok(row)
}

/// Model states no input reaches: simulated over the horizon.
#[derive(Debug, Clone)]
struct FreeStates {
    states: Vec<usize>,
    /// Value at the start of each stage (x_k), k = 0..=N.
    x: Vec<[f64; 2]>,
}

impl FreeStates {
    fn simulate(&mut self, t: &TickQp) {
        if self.states.is_empty() {
            return;
        }
        let mut now = [0.0; 2];
        for (f, &s) in self.states.iter().enumerate() {
            now[f] = t.x0[s];
        }
        self.x[0] = now;
        for k in 0..t.horizon() {
            let m = t.model(k);
            let mut next = [0.0; 2];
            for (f, &s) in self.states.iter().enumerate() {
                let mut v: f64 = m.c[s];
                for (g, &sg) in self.states.iter().enumerate() {
                    v += m.a[(s, sg)] * now[g];
                }
                next[f] = v;
            }
            self.x[k + 1] = next;
            now = next;
        }
    }
}

/// A part's model states and inputs.
type Group = (&'static [usize], &'static [usize]);

const TOW_STATES: [usize; 8] = [
    ix::PO,
    ix::PO + 1,
    ix::VO,
    ix::VO + 1,
    ix::XB,
    ix::PSI,
    ix::UB,
    ix::RB,
];
/// The team in the plane: object, boat surge and yaw, UAV.
const PLANE_STATES: [usize; 12] = join(TOW_STATES, [ix::XU, ix::UU, ix::YU, ix::VU]);
/// With the sway kept (appended: the other states keep their places).
const TOW_STATES_SWAY: [usize; 10] = join(TOW_STATES, FREE);
const PLANE_STATES_SWAY: [usize; 14] = join(PLANE_STATES, FREE);
const PLANE_INPUTS: [usize; 4] = [ix::TP, ix::TS, ix::AX, ix::AY];
const TOW_INPUTS: [usize; 2] = [ix::TP, ix::TS];
/// The UAV's altitude: z, w (+ previous a_z).
const ALT: Group = (&[ix::ZU, ix::WU], &[ix::AZ]);
const FREE: [usize; 2] = [ix::YB, ix::VB];

/// `a` then `b` (C = A + B, checked when the constant is evaluated).
const fn join<const A: usize, const B: usize, const C: usize>(
    a: [usize; A],
    b: [usize; B],
) -> [usize; C] {
    let mut out = [0; C];
    let mut i = 0;
    while i < A {
        out[i] = a[i];
        i += 1;
    }
    while i < C {
        out[i] = b[i - A];
        i += 1;
    }
    out
}

/// The team QP solved part by part with the Riccati interior point.
#[derive(Debug)]
pub struct SplitQp {
    nx: usize,
    parts: Vec<Box<dyn Piece>>,
    free: FreeStates,
}

impl SplitQp {
    /// Set up for `qp`'s structure: the split checked against the model's
    /// pattern, each declared row placed in its part.
    pub fn new(qp: &TickQp, limits: &Limits) -> Result<Self, String> {
        let uav = qp.dims.with_uav;
        let main: Group = if uav {
            (&PLANE_STATES, &PLANE_INPUTS)
        } else {
            (&TOW_STATES, &TOW_INPUTS)
        };
        let with_alt = |m: Group| if uav { vec![m, ALT] } else { vec![m] };
        // The sway is simulated apart where nothing drives it; else it joins the main part.
        let sway_free = check_split(&with_alt(main), &FREE, &qp.pattern).is_ok();
        let groups = if sway_free {
            with_alt(main)
        } else {
            let states: &'static [usize] = if uav {
                &PLANE_STATES_SWAY
            } else {
                &TOW_STATES_SWAY
            };
            let g = with_alt((states, main.1));
            check_split(&g, &[], &qp.pattern)?;
            g
        };
        let settings = OcpSettings {
            max_iterations: limits.max_iterations,
            tolerance: limits.tolerance,
            slack_l1: qp.slack_l1,
            slack_l2: 2.0 * qp.slack_l2,
            warm_floor: limits.warm_floor,
        };
        let mut held = place_rows(&declare(qp)?, &groups)?.into_iter();
        let mut next = || held.next().unwrap_or_default();
        let main_part: Box<dyn Piece> = match (uav, sway_free) {
            (true, true) => Box::new(Part::<16, 4>::new(groups[0], next(), settings)?),
            (true, false) => Box::new(Part::<18, 4>::new(groups[0], next(), settings)?),
            (false, true) => Box::new(Part::<10, 2>::new(groups[0], next(), settings)?),
            (false, false) => Box::new(Part::<12, 2>::new(groups[0], next(), settings)?),
        };
        let mut parts = vec![main_part];
        if uav {
            parts.push(Box::new(Part::<3, 1>::new(groups[1], next(), settings)?));
        }
        for p in &mut parts {
            p.warm_from(&qp.warm_source)?;
        }
        let free: &[usize] = if sway_free { &FREE } else { &[] };
        Ok(SplitQp {
            nx: qp.dims.nx,
            parts,
            free: FreeStates {
                states: free.to_vec(),
                x: vec![[0.0; 2]; qp.horizon() + 1],
            },
        })
    }
}

impl SplitQp {
    /// Each part's problem for `qp`, as [`QpBackend::solve`] would pose it.
    pub fn export(&mut self, qp: &TickQp) -> Vec<OcpExport> {
        self.free.simulate(qp);
        for p in &mut self.parts {
            p.fill(qp, &self.free);
        }
        self.parts.iter().map(|p| p.export()).collect()
    }
}

impl QpBackend for SplitQp {
    fn solve(&mut self, qp: &TickQp) -> Solve {
        self.free.simulate(qp);
        let mut status = OcpStatus::Solved;
        let mut iterations = 0;
        for p in &mut self.parts {
            p.fill(qp, &self.free);
        }
        for p in &mut self.parts {
            status = worst(status, p.solve());
            iterations = iterations.max(p.iterations());
        }
        let status = match status {
            OcpStatus::Solved => SolveStatus::Solved,
            OcpStatus::MaxIterations => SolveStatus::MaxIterations,
            OcpStatus::NumericalError => SolveStatus::NumericalError,
        };
        Solve {
            status,
            iterations,
            usable: status == SolveStatus::Solved,
        }
    }

    fn stage(&self, k: usize, x: &mut [f64], u: &mut [f64]) -> [f64; 2] {
        for v in x.iter_mut().take(self.nx) {
            *v = 0.0;
        }
        for (f, &s) in self.free.states.iter().enumerate() {
            if s < self.nx {
                x[s] = self.free.x[k + 1][f];
            }
        }
        let mut slack = [0.0f64; 2];
        for p in &self.parts {
            p.stage(k, x, u, &mut slack);
        }
        slack
    }
}

/// The worse of two parts' statuses.
fn worst(a: OcpStatus, b: OcpStatus) -> OcpStatus {
    match (a, b) {
        (OcpStatus::NumericalError, _) | (_, OcpStatus::NumericalError) => {
            OcpStatus::NumericalError
        }
        (OcpStatus::MaxIterations, _) | (_, OcpStatus::MaxIterations) => OcpStatus::MaxIterations,
        _ => OcpStatus::Solved,
    }
}

/// The part that holds all of a row's variables; an error if none does or
/// if it mixes an input with a state (stage k's are u_k and x_{k+1}, which
/// the OCP keeps in different stages).
fn owner(d: &RowDecl, groups: &[Group]) -> Result<usize, String> {
    let inputs = d.vars().iter().all(|v| matches!(v, Var::Input(_)));
    let states = d.vars().iter().all(|v| matches!(v, Var::State(_)));
    if inputs == states {
        return Err(format!("row {:?} mixes inputs and states", d.name));
    }
    let holds = |(st, inp): &Group| {
        d.vars().iter().all(|v| match *v {
            Var::State(s) => st.contains(&s),
            Var::Input(u) => inp.contains(&u),
        })
    };
    groups
        .iter()
        .position(holds)
        .ok_or_else(|| format!("row {:?} is on variables no one part holds", d.name))
}

/// Per part, per OCP stage k: the input rows of QP stage k (k < N), then
/// the state rows of QP stage k - 1 (k >= 1), in declared order.
fn place_rows(decls: &[Vec<RowDecl>], groups: &[Group]) -> Result<Vec<Vec<Vec<Held>>>, String> {
    let n = decls.len();
    let mut out = vec![vec![Vec::new(); n + 1]; groups.len()];
    for (stage, rows) in decls.iter().enumerate() {
        for d in rows {
            let p = owner(d, groups)?;
            let on_input = matches!(d.vars().first(), Some(Var::Input(_)));
            let k = if on_input { stage } else { stage + 1 };
            out[p][k].push(Held { stage, decl: *d });
        }
    }
    // Input rows were pushed at their stage before the previous stage's
    // state rows reached it: put each stage's input rows first.
    for part in &mut out {
        for rows in part.iter_mut() {
            rows.sort_by_key(|h| {
                usize::from(!matches!(h.decl.vars().first(), Some(Var::Input(_))))
            });
        }
    }
    Ok(out)
}

/// Every model state a kept state depends on is in its part or free, and
/// free states depend only on free states; else the split is wrong.
fn check_split(groups: &[Group], free: &[usize], (a, b): &Pattern) -> Result<(), String> {
    let group_of = |s: usize| groups.iter().position(|(st, _)| st.contains(&s));
    for &(i, j) in a {
        if free.contains(&i) {
            if !free.contains(&j) {
                return Err(format!("free state {i} depends on state {j}"));
            }
        } else if let Some(g) = group_of(i) {
            if !(free.contains(&j) || groups[g].0.contains(&j)) {
                return Err(format!("state {i} depends on state {j} of another part"));
            }
        }
    }
    for &(i, u) in b {
        if free.contains(&i) {
            return Err(format!("free state {i} is driven by input {u}"));
        }
        if let Some(g) = group_of(i) {
            if !groups[g].1.contains(&u) {
                return Err(format!("state {i} is driven by input {u} of another part"));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::horizon::Horizon;
    use crate::model::{Dims, ModelParams};
    use crate::qp::{for_config, stage_rows, RowName};

    fn qp_for(model: config::PredictionModel, with_uav: bool) -> TickQp {
        let mut cfg = config::Config::default();
        cfg.mpc.model = model;
        let params = ModelParams::from_config(&cfg);
        for_config(&cfg, Dims::new(with_uav), &params, &Horizon::new(&cfg.mpc))
    }

    fn limits() -> Limits {
        Limits::from_config(&config::Config::default().mpc)
    }

    /// Every declared row lands in exactly one part, once.
    #[test]
    fn each_declared_row_is_held_by_one_part() {
        use config::PredictionModel::{Paper, TautTether};
        for (model, uav) in [
            (Paper, true),
            (Paper, false),
            (TautTether, true),
            (TautTether, false),
        ] {
            let qp = qp_for(model, uav);
            let declared: usize = (0..qp.horizon()).map(|k| stage_rows(&qp, k).len()).sum();
            let split = SplitQp::new(&qp, &limits()).expect("the split sets up");
            assert_eq!(split.parts.len(), if uav { 2 } else { 1 });
            let decls = declare(&qp).expect("declared");
            let groups = if uav {
                vec![(&PLANE_STATES_SWAY[..], &PLANE_INPUTS[..]), ALT]
            } else {
                vec![(&TOW_STATES_SWAY[..], &TOW_INPUTS[..])]
            };
            let placed = place_rows(&decls, &groups).expect("placed");
            let held: usize = placed.iter().flatten().map(Vec::len).sum();
            assert_eq!(held, declared, "{model:?} uav {uav}");
        }
    }

    /// The boat's tension row is on its sway, which the paper's model leaves
    /// free: declaring it there is refused at set-up, not mis-solved.
    #[test]
    fn a_row_no_part_holds_is_a_setup_error() {
        let mut qp = qp_for(config::PredictionModel::Paper, true);
        qp.tether_rows = true;
        let err = SplitQp::new(&qp, &limits()).expect_err("refused");
        assert!(err.contains("TensionUsv"), "{err}");
    }

    /// A row on a state no part holds (the UAV's, usv-only), or mixing an
    /// input with a state (different OCP stages), has no owner.
    #[test]
    fn rows_a_part_cannot_hold_are_refused() {
        let groups = vec![(&TOW_STATES[..], &TOW_INPUTS[..])];
        let off = RowDecl::new_for_test(RowName::AltitudeHigh, &[Var::State(ix::ZU)]);
        let err = owner(&off, &groups).expect_err("no owner");
        assert!(err.contains("no one part"), "{err}");
        let mixed = RowDecl::new_for_test(RowName::TurnLeft, &[Var::Input(0), Var::State(ix::PSI)]);
        let err = owner(&mixed, &groups).expect_err("mixed");
        assert!(err.contains("mixes"), "{err}");
        let fine = RowDecl::new_for_test(RowName::TurnLeft, &[Var::State(ix::PSI)]);
        assert_eq!(owner(&fine, &groups), Ok(0));
    }
}
