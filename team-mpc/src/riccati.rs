//! The team QP as optimal-control problems for [`crate::ocp`].
//!
//! The model splits into parts nothing couples: the UAV's altitude (its own
//! states, input and rows; the tether band's radius is fixed per tick), and
//! the boat's sway (no input moves it: simulated, not optimised). What is
//! left (object, boat surge and yaw, UAV in the plane) is one problem. Each
//! part carries its previous inputs as states, so the rate penalty stays a
//! stage cost. The optimum is the same as the whole QP's, with one slack per
//! soft row instead of one per stage.

use crate::model::{ix, Dims, DiscreteModel, NU_MAX, NX_MAX};
use crate::ocp::{OcpQp, OcpSettings, OcpSolver, OcpStatus, Row};

/// What one tick's QP is made of, in the model's indices (QP units).
pub(crate) struct Tick<'a> {
    pub models: [&'a DiscreteModel; 2],
    /// Per stage: 0 fine, 1 coarse.
    pub model_of: &'a [usize],
    pub x0: &'a [f64],
    pub last_input: &'a [f64],
    /// Reference of x_{k+1}, `nx` per stage.
    pub reference: &'a [f64],
    /// Per stage: the stage's weight factor (its length, the terminal factor).
    pub stage_weight: &'a [f64],
    pub q_diag: &'a [f64],
    pub r_diag: &'a [f64],
    pub w_diag: &'a [f64],
    pub umin: &'a [f64],
    pub umax: &'a [f64],
    /// Per stage: the band's normal (tick frame) and radius.
    pub normals: &'a [[f64; 2]],
    pub radii: &'a [f64],
    pub band_half_width: f64,
    /// Altitude band (absolute z), UAV speed bound (QP units).
    pub z_band: (f64, f64),
    pub uav_vmax: f64,
    pub surge: (f64, f64),
    pub yaw_rate_max: f64,
    /// Per stage: whether x_{k+1} carries the velocity bounds.
    pub bounded: &'a [bool],
    /// The taut-tether model's rows (boat, UAV): unit vector along the line
    /// and the least offset along it (`TetherLink::stretch_floor`); `None`
    /// leaves the row slack. The stern sits `attach_x_m` along the hull.
    pub tension: [Option<([f64; 2], f64)>; 2],
    pub attach_x_m: f64,
    /// With those rows: the boat's heading change within the horizon, rad,
    /// either way (the model is linear in it).
    pub max_turn_rad: f64,
}

/// An inactive row: `0 <= OPEN`.
const OPEN: f64 = 1e3;

/// The boat's tension row on (p_o, x_b, y_b, psi): `n' (stern - p_o) >= floor`.
fn usv_tension_row(row: &mut Row, t: &Tick) {
    let a = t.attach_x_m;
    match t.tension[0] {
        Some((n, floor)) => {
            row.coef = [n[0], n[1], -n[0], -n[1], -n[1] * a];
            row.h = n[0] * a - floor;
        }
        None => {
            row.coef = [0.0; 5];
            row.h = OPEN;
        }
    }
}

/// The UAV's on (p_o, x_u, y_u): `n' (p_u - p_o) >= floor`.
fn uav_tension_row(row: &mut Row, t: &Tick) {
    match t.tension[1] {
        Some((n, floor)) => {
            row.coef = [n[0], n[1], -n[0], -n[1], 0.0];
            row.h = -floor;
        }
        None => {
            row.coef = [0.0; 5];
            row.h = OPEN;
        }
    }
}

/// One part of the problem: which model states and inputs it owns.
#[derive(Debug, Clone)]
struct Part<const NX: usize, const NU: usize> {
    states: Vec<usize>,
    inputs: Vec<usize>,
    qp: OcpQp<NX, NU>,
    solver: OcpSolver<NX, NU>,
}

impl<const NX: usize, const NU: usize> Part<NX, NU> {
    fn new(
        states: &[usize],
        inputs: &[usize],
        n: usize,
        rows: impl Fn(usize) -> Vec<Row>,
        settings: OcpSettings,
    ) -> Result<Self, String> {
        if states.len() + inputs.len() != NX || inputs.len() != NU {
            return Err("part sizes do not match".into());
        }
        let mut qp = OcpQp::<NX, NU>::zeros(n, 2);
        for k in 0..=n {
            qp.rows[k] = rows(k);
        }
        let solver = OcpSolver::new(&qp, settings).map_err(|e| e.to_string())?;
        Ok(Part {
            states: states.to_vec(),
            inputs: inputs.to_vec(),
            qp,
            solver,
        })
    }

    /// Where each stage's warm start comes from (see `OcpSolver::set_warm_source`).
    fn warm_from(&mut self, source: &[usize]) -> Result<(), String> {
        self.solver
            .set_warm_source(&self.qp, source)
            .map_err(|e| e.to_string())
    }

    /// OCP index of a model state.
    fn pos(&self, model_state: usize) -> Option<usize> {
        self.states.iter().position(|&s| s == model_state)
    }

    fn fill(&mut self, t: &Tick, free: &FreeStates) {
        let ns = self.states.len();
        let nx_model = t.x0.len();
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
        let n = t.model_of.len();
        self.qp.model_of.copy_from_slice(t.model_of);
        for (i, &si) in self.states.iter().enumerate() {
            self.qp.x0[i] = t.x0[si];
        }
        for (j, &uj) in self.inputs.iter().enumerate() {
            self.qp.x0[ns + j] = t.last_input[uj];
        }
        for k in 0..n {
            let model = t.models[t.model_of[k]];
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

    fn solve(&mut self) -> OcpStatus {
        self.solver.solve(&self.qp)
    }
}

/// The model's structural nonzeros: (row, column) of A, then of B.
pub(crate) type ModelPattern<'a> = (&'a [(usize, usize)], &'a [(usize, usize)]);

/// Model states no input reaches: simulated over the horizon.
#[derive(Debug, Clone)]
struct FreeStates {
    states: Vec<usize>,
    /// Value at the start of each stage (x_k), k = 0..=N.
    x: Vec<[f64; 2]>,
}

impl FreeStates {
    fn simulate(&mut self, t: &Tick) {
        if self.states.is_empty() {
            return;
        }
        let mut now = [0.0; 2];
        for (f, &s) in self.states.iter().enumerate() {
            now[f] = t.x0[s];
        }
        self.x[0] = now;
        for k in 0..t.model_of.len() {
            let m = t.models[t.model_of[k]];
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

/// Main team part: object, boat surge/yaw, UAV in the plane; 12 states + 4
/// previous inputs (with the boat's sway where the model couples it: 14 + 4).
type TeamPlane<const NX: usize> = Part<NX, 4>;
/// The UAV's altitude: z, w + previous a_z.
type Altitude = Part<3, 1>;
/// Usv-only: object and boat surge/yaw; 8 states + 2 previous inputs (10 + 2
/// with the sway).
type Towing<const NX: usize> = Part<NX, 2>;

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
const PLANE_STATES: [usize; 12] = join(TOW_STATES, [ix::XU, ix::UU, ix::YU, ix::VU]);
/// With the sway kept (appended: the other states keep their places).
const TOW_STATES_SWAY: [usize; 10] = join(TOW_STATES, FREE);
const PLANE_STATES_SWAY: [usize; 14] = join(PLANE_STATES, FREE);
const PLANE_INPUTS: [usize; 4] = [ix::TP, ix::TS, ix::AX, ix::AY];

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
const TOW_INPUTS: [usize; 2] = [ix::TP, ix::TS];
const ALT_STATES: [usize; 2] = [ix::ZU, ix::WU];
const ALT_INPUTS: [usize; 1] = [ix::AZ];
const FREE: [usize; 2] = [ix::YB, ix::VB];

#[derive(Debug, Clone)]
enum Parts {
    Team(Box<TeamPlane<16>>, Box<Altitude>),
    /// The boat's sway coupled (the taut-tether model pulls it sideways).
    TeamSway(Box<TeamPlane<18>>, Box<Altitude>),
    UsvOnly(Box<Towing<10>>),
    UsvOnlySway(Box<Towing<12>>),
}

/// The team QP solved part by part with the Riccati interior point.
#[derive(Debug, Clone)]
pub(crate) struct RiccatiQp {
    dims: Dims,
    parts: Parts,
    free: FreeStates,
    pub iterations: u32,
}

/// Placeholder rows with the right shape: (entries, soft). Values come each tick.
fn box_rows(nx: usize, nu: usize) -> Vec<Row> {
    let mut v = Vec::new();
    for j in 0..nu {
        v.push(Row::new(&[(nx + j, 1.0)], 0.0, false));
        v.push(Row::new(&[(nx + j, -1.0)], 0.0, false));
    }
    v
}

impl RiccatiQp {
    /// `pattern`: the model's structural nonzeros (A, then B), to check the split.
    pub fn new(
        dims: Dims,
        n: usize,
        bounded: &[bool],
        pattern: ModelPattern,
        tension_rows: bool,
        settings: OcpSettings,
        warm_source: &[usize],
    ) -> Result<Self, String> {
        let (states, inputs): (&[usize], &[usize]) = if dims.with_uav {
            (&PLANE_STATES, &PLANE_INPUTS)
        } else {
            (&TOW_STATES, &TOW_INPUTS)
        };
        let alt: (&[usize], &[usize]) = (&ALT_STATES, &ALT_INPUTS);
        let groups = |main: (&'static [usize], &'static [usize])| {
            let mut g = vec![main];
            if dims.with_uav {
                g.push(alt);
            }
            g
        };
        // The sway is simulated apart where nothing drives it; else it joins the main part.
        let sway_free = check_split(&groups((states, inputs)), &FREE, pattern).is_ok();
        let free: &[usize] = if sway_free { &FREE } else { &[] };
        if !sway_free {
            let with_sway: &'static [usize] = if dims.with_uav {
                &PLANE_STATES_SWAY
            } else {
                &TOW_STATES_SWAY
            };
            check_split(&groups((with_sway, inputs)), &[], pattern)?;
        }
        if tension_rows && sway_free {
            return Err("tension rows need the sway in the problem".into());
        }
        let bounded_at = |k: usize| k >= 1 && bounded.get(k - 1).copied().unwrap_or(false);
        let mut parts = match (dims.with_uav, sway_free) {
            (true, true) => Parts::Team(
                Box::new(plane_part(&PLANE_STATES, n, &bounded_at, false, settings)?),
                Box::new(alt_part(n, &bounded_at, settings)?),
            ),
            (true, false) => Parts::TeamSway(
                Box::new(plane_part(
                    &PLANE_STATES_SWAY,
                    n,
                    &bounded_at,
                    tension_rows,
                    settings,
                )?),
                Box::new(alt_part(n, &bounded_at, settings)?),
            ),
            (false, true) => Parts::UsvOnly(Box::new(tow_part(
                &TOW_STATES,
                n,
                &bounded_at,
                false,
                settings,
            )?)),
            (false, false) => Parts::UsvOnlySway(Box::new(tow_part(
                &TOW_STATES_SWAY,
                n,
                &bounded_at,
                tension_rows,
                settings,
            )?)),
        };
        match &mut parts {
            Parts::Team(p, a) => {
                p.warm_from(warm_source)?;
                a.warm_from(warm_source)?;
            }
            Parts::TeamSway(p, a) => {
                p.warm_from(warm_source)?;
                a.warm_from(warm_source)?;
            }
            Parts::UsvOnly(t) => t.warm_from(warm_source)?,
            Parts::UsvOnlySway(t) => t.warm_from(warm_source)?,
        }
        Ok(RiccatiQp {
            dims,
            parts,
            free: FreeStates {
                states: free.to_vec(),
                x: vec![[0.0; 2]; n + 1],
            },
            iterations: 0,
        })
    }

    /// Every part's stopping rule.
    pub fn set_limits(&mut self, tolerance: f64, max_iterations: u32) {
        let set = |s: &mut OcpSettings| {
            s.tolerance = tolerance;
            s.max_iterations = max_iterations;
        };
        match &mut self.parts {
            Parts::Team(p, a) => {
                set(&mut p.solver.settings);
                set(&mut a.solver.settings);
            }
            Parts::TeamSway(p, a) => {
                set(&mut p.solver.settings);
                set(&mut a.solver.settings);
            }
            Parts::UsvOnly(t) => set(&mut t.solver.settings),
            Parts::UsvOnlySway(t) => set(&mut t.solver.settings),
        }
    }

    /// Fills and solves; `Ok` with the worse part's status.
    pub fn solve(&mut self, t: &Tick) -> OcpStatus {
        self.free.simulate(t);
        match &mut self.parts {
            Parts::Team(plane, alt) => {
                let s = solve_team(plane, alt, t, &self.free);
                self.iterations = plane.solver.iterations.max(alt.solver.iterations);
                s
            }
            Parts::TeamSway(plane, alt) => {
                let s = solve_team(plane, alt, t, &self.free);
                self.iterations = plane.solver.iterations.max(alt.solver.iterations);
                s
            }
            Parts::UsvOnly(tow) => {
                let s = solve_tow(tow, t, &self.free);
                self.iterations = tow.solver.iterations;
                s
            }
            Parts::UsvOnlySway(tow) => {
                let s = solve_tow(tow, t, &self.free);
                self.iterations = tow.solver.iterations;
                s
            }
        }
    }

    /// Stage k's solution in the model's indices: x_{k+1}, u_k, and the
    /// largest slack of the band rows and of the others.
    pub fn stage(&self, k: usize, x: &mut [f64], u: &mut [f64]) -> [f64; 2] {
        let nx = self.dims.nx;
        for v in x.iter_mut().take(nx) {
            *v = 0.0;
        }
        for (f, &s) in self.free.states.iter().enumerate() {
            if s < nx {
                x[s] = self.free.x[k + 1][f];
            }
        }
        let mut slack = [0.0f64; 2];
        let mut copy = |states: &[usize], inputs: &[usize], xs: &[f64], us: &[f64]| {
            for (i, &s) in states.iter().enumerate() {
                x[s] = xs[i];
            }
            for (j, &m) in inputs.iter().enumerate() {
                u[m] = us[j];
            }
        };
        match &self.parts {
            Parts::Team(plane, alt) => team_stage(plane, alt, k, &mut copy, &mut slack),
            Parts::TeamSway(plane, alt) => team_stage(plane, alt, k, &mut copy, &mut slack),
            Parts::UsvOnly(tow) => tow_stage(tow, k, &mut copy, &mut slack),
            Parts::UsvOnlySway(tow) => tow_stage(tow, k, &mut copy, &mut slack),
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

fn solve_team<const NX: usize>(
    plane: &mut TeamPlane<NX>,
    alt: &mut Altitude,
    t: &Tick,
    free: &FreeStates,
) -> OcpStatus {
    plane.fill(t, free);
    fill_plane_rows(plane, t);
    alt.fill(t, free);
    fill_alt_rows(alt, t);
    let a = plane.solve();
    let b = alt.solve();
    worst(a, b)
}

fn solve_tow<const NX: usize>(tow: &mut Towing<NX>, t: &Tick, free: &FreeStates) -> OcpStatus {
    tow.fill(t, free);
    fill_tow_rows(tow, t);
    tow.solve()
}

type Copy<'a> = dyn FnMut(&[usize], &[usize], &[f64], &[f64]) + 'a;

fn team_stage<const NX: usize>(
    plane: &TeamPlane<NX>,
    alt: &Altitude,
    k: usize,
    copy: &mut Copy,
    slack: &mut [f64; 2],
) {
    let (p, a) = (&plane.solver, &alt.solver);
    copy(
        &plane.states,
        &plane.inputs,
        p.x[k + 1].as_slice(),
        p.u[k].as_slice(),
    );
    copy(
        &alt.states,
        &alt.inputs,
        a.x[k + 1].as_slice(),
        a.u[k].as_slice(),
    );
    // Plane rows at stage k+1: 8 box rows (if k+1 < N), 2 band, then bounds.
    let boxes = if k + 1 < plane.qp.horizon() { 8 } else { 0 };
    for j in 0..plane.qp.rows[k + 1].len() {
        let s = p.row_slack(k + 1, j);
        let band = j >= boxes && j < boxes + 2;
        let i = usize::from(!band);
        slack[i] = slack[i].max(s);
    }
    for j in 0..alt.qp.rows[k + 1].len() {
        slack[1] = slack[1].max(a.row_slack(k + 1, j));
    }
}

fn tow_stage<const NX: usize>(tow: &Towing<NX>, k: usize, copy: &mut Copy, slack: &mut [f64; 2]) {
    let t = &tow.solver;
    copy(
        &tow.states,
        &tow.inputs,
        t.x[k + 1].as_slice(),
        t.u[k].as_slice(),
    );
    for j in 0..tow.qp.rows[k + 1].len() {
        slack[1] = slack[1].max(t.row_slack(k + 1, j));
    }
}

/// `tether_rows`: every stage after the first carries the taut-tether rows
/// (after the bounds): the lines' tensions, then the turn's two sides.
fn plane_part<const NX: usize>(
    states: &[usize],
    n: usize,
    bounded_at: &dyn Fn(usize) -> bool,
    tether_rows: bool,
    settings: OcpSettings,
) -> Result<TeamPlane<NX>, String> {
    TeamPlane::<NX>::new(
        states,
        &PLANE_INPUTS,
        n,
        |k| {
            let mut v = if k < n { box_rows(NX, 4) } else { Vec::new() };
            if k >= 1 {
                // Band: two rows on normal . (p_u - p_o).
                for _ in 0..2 {
                    v.push(Row::new(
                        &[(0, 0.0), (1, 0.0), (8, 0.0), (10, 0.0)],
                        0.0,
                        true,
                    ));
                }
            }
            if bounded_at(k) {
                for s in [9, 11, 6, 7] {
                    v.push(Row::new(&[(s, 1.0)], 0.0, true));
                    v.push(Row::new(&[(s, -1.0)], 0.0, true));
                }
            }
            if tether_rows && k >= 1 {
                // Boat (p_o, x_b, y_b, psi), then UAV (p_o, x_u, y_u).
                v.push(Row::new(
                    &[(0, 0.0), (1, 0.0), (4, 0.0), (12, 0.0), (5, 0.0)],
                    OPEN,
                    true,
                ));
                v.push(Row::new(
                    &[(0, 0.0), (1, 0.0), (8, 0.0), (10, 0.0), (8, 0.0)],
                    OPEN,
                    true,
                ));
                // The turn within the horizon, both ways (psi: index 5).
                v.push(Row::new(&[(5, 1.0)], OPEN, true));
                v.push(Row::new(&[(5, -1.0)], OPEN, true));
            }
            v
        },
        settings,
    )
}

fn alt_part(
    n: usize,
    bounded_at: &dyn Fn(usize) -> bool,
    settings: OcpSettings,
) -> Result<Altitude, String> {
    Altitude::new(
        &ALT_STATES,
        &ALT_INPUTS,
        n,
        |k| {
            let mut v = if k < n { box_rows(3, 1) } else { Vec::new() };
            if k >= 1 {
                v.push(Row::new(&[(0, 1.0)], 0.0, true));
                v.push(Row::new(&[(0, -1.0)], 0.0, true));
            }
            if bounded_at(k) {
                v.push(Row::new(&[(1, 1.0)], 0.0, true));
                v.push(Row::new(&[(1, -1.0)], 0.0, true));
            }
            v
        },
        settings,
    )
}

fn tow_part<const NX: usize>(
    states: &[usize],
    n: usize,
    bounded_at: &dyn Fn(usize) -> bool,
    tether_rows: bool,
    settings: OcpSettings,
) -> Result<Towing<NX>, String> {
    Towing::<NX>::new(
        states,
        &TOW_INPUTS,
        n,
        |k| {
            let mut v = if k < n { box_rows(NX, 2) } else { Vec::new() };
            if bounded_at(k) {
                for s in [6, 7] {
                    v.push(Row::new(&[(s, 1.0)], 0.0, true));
                    v.push(Row::new(&[(s, -1.0)], 0.0, true));
                }
            }
            if tether_rows && k >= 1 {
                v.push(Row::new(
                    &[(0, 0.0), (1, 0.0), (4, 0.0), (8, 0.0), (5, 0.0)],
                    OPEN,
                    true,
                ));
                v.push(Row::new(&[(5, 1.0)], OPEN, true));
                v.push(Row::new(&[(5, -1.0)], OPEN, true));
            }
            v
        },
        settings,
    )
}

/// Every model state a kept state depends on is in its part or free, and
/// free states depend only on free states; else the split is wrong.
fn check_split(
    groups: &[(&[usize], &[usize])],
    free: &[usize],
    (a, b): ModelPattern,
) -> Result<(), String> {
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

/// Writes every stage's rows: the input boxes (stages before the last),
/// then `rest(rows after the boxes, stage)`.
fn fill_rows<const NX: usize, const NU: usize>(
    part: &mut Part<NX, NU>,
    t: &Tick,
    mut rest: impl FnMut(&mut [Row], usize),
) {
    let n = part.qp.horizon();
    for k in 0..=n {
        // Rows are indexed as `RiccatiQp::new` made them; `get` keeps a
        // mismatch from panicking (the solver then refuses the shape).
        let Some(rows) = part.qp.rows.get_mut(k) else {
            return;
        };
        let boxes = if k < n { 2 * part.inputs.len() } else { 0 };
        if k < n {
            let bounds = part.inputs.iter().flat_map(|&m| [t.umax[m], -t.umin[m]]);
            for (row, h) in rows.iter_mut().zip(bounds) {
                row.h = h;
            }
        }
        if let Some(rest_rows) = rows.get_mut(boxes..) {
            rest(rest_rows, k);
        }
    }
}

/// The boat's surge and yaw-rate bounds, in the order the rows were made.
fn usv_bounds(rows: &mut [Row], t: &Tick) {
    set_bounds(
        rows,
        [t.surge.1, -t.surge.0, t.yaw_rate_max, t.yaw_rate_max],
    );
}

fn set_bounds<const K: usize>(rows: &mut [Row], h: [f64; K]) {
    for (row, h) in rows.iter_mut().zip(h) {
        row.h = h;
    }
}

fn fill_plane_rows<const NX: usize>(p: &mut TeamPlane<NX>, t: &Tick) {
    debug_assert_eq!(p.pos(ix::XU), Some(8));
    fill_rows(p, t, |rows, k| {
        if k == 0 {
            return;
        }
        let nrm = t.normals[k - 1];
        let rad = t.radii[k - 1];
        let e = t.band_half_width;
        for (row, (sign, h)) in rows
            .iter_mut()
            .zip([(1.0, rad + e), (-1.0, -(rad - e).max(0.0))])
        {
            row.coef = [
                -sign * nrm[0],
                -sign * nrm[1],
                sign * nrm[0],
                sign * nrm[1],
                0.0,
            ];
            row.h = h;
        }
        let mut after = 2;
        if t.bounded[k - 1] {
            let v = t.uav_vmax;
            if let Some(r) = rows.get_mut(2..) {
                set_bounds(r, [v; 4]);
            }
            if let Some(r) = rows.get_mut(6..) {
                usv_bounds(r, t);
            }
            after += 8;
        }
        if let Some([boat, uav, left, right]) = rows.get_mut(after..after + 4) {
            usv_tension_row(boat, t);
            uav_tension_row(uav, t);
            left.h = t.max_turn_rad;
            right.h = t.max_turn_rad;
        }
    });
}

fn fill_alt_rows(p: &mut Altitude, t: &Tick) {
    fill_rows(p, t, |rows, k| {
        if k == 0 {
            return;
        }
        let v = t.uav_vmax;
        if t.bounded[k - 1] {
            set_bounds(rows, [t.z_band.1, -t.z_band.0, v, v]);
        } else {
            set_bounds(rows, [t.z_band.1, -t.z_band.0]);
        }
    });
}

fn fill_tow_rows<const NX: usize>(p: &mut Towing<NX>, t: &Tick) {
    fill_rows(p, t, |rows, k| {
        if k == 0 {
            return;
        }
        let mut after = 0;
        if t.bounded[k - 1] {
            usv_bounds(rows, t);
            after = 4;
        }
        if let Some([boat, left, right]) = rows.get_mut(after..after + 3) {
            usv_tension_row(boat, t);
            left.h = t.max_turn_rad;
            right.h = t.max_turn_rad;
        }
    });
}

/// Sizes the model must fit (checked at compile time where they are used).
const _: () = assert!(NX_MAX == 16 && NU_MAX == 5);
