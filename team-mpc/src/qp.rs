//! The team QP of one tick, whichever back-end solves it: its data
//! ([`TickQp`]) and its inequality rows, declared once ([`stage_rows`]) and
//! valued once ([`RowDecl::value`]). Stage `k` is the input `u_k` and the
//! state it leads to, `x_{k+1}`; every row is `sum coef * var <= h`.
//!
//! Adding a constraint is one [`RowName`], its place in [`stage_rows`] and
//! its arm in [`RowDecl::value`]; both back-ends take their indices from the
//! declaration and refuse at set-up a row they cannot hold.

use crate::model::{ix, Dims, DiscreteModel};

/// The model's structural nonzeros: (row, column) of A, then of B.
pub(crate) type Pattern = (Vec<(usize, usize)>, Vec<(usize, usize)>);

/// Everything one tick's QP is made of, in the model's indices (QP units).
/// The structure (sizes, patterns, weights) is fixed at set-up; the rest is
/// written every tick before the solve and left as solved after it.
#[derive(Debug, Clone)]
pub struct TickQp {
    pub(crate) dims: Dims,
    /// The fine and the coarse stages' models.
    pub(crate) models: [DiscreteModel; 2],
    /// Per stage: 0 fine, 1 coarse.
    pub(crate) model_of: Vec<usize>,
    pub(crate) pattern: Pattern,
    /// Per stage: the previous tick's stage its warm start comes from.
    pub(crate) warm_source: Vec<usize>,
    pub(crate) x0: Vec<f64>,
    /// The input applied over the last tick (the rate penalty's base).
    pub(crate) last_input: Vec<f64>,
    /// Reference of x_{k+1}, `nx` per stage.
    pub(crate) reference: Vec<f64>,
    /// Per stage: its cost factor (its length, the terminal factor).
    pub(crate) stage_weight: Vec<f64>,
    pub(crate) q_diag: Vec<f64>,
    pub(crate) r_diag: Vec<f64>,
    /// Input-rate weights.
    pub(crate) w_diag: Vec<f64>,
    /// Soft rows' slack prices, linear and quadratic (cost `l1 s + l2 s^2`).
    pub(crate) slack_l1: f64,
    pub(crate) slack_l2: f64,
    pub(crate) umin: Vec<f64>,
    pub(crate) umax: Vec<f64>,
    /// Per stage: the tether band's normal (tick frame) and radius.
    pub(crate) normals: Vec<[f64; 2]>,
    pub(crate) radii: Vec<f64>,
    pub(crate) band_half_width: f64,
    /// Altitude band (absolute z), UAV speed bound (QP units).
    pub(crate) z_band: (f64, f64),
    pub(crate) uav_vmax: f64,
    pub(crate) surge: (f64, f64),
    pub(crate) yaw_rate_max: f64,
    /// Per stage: whether x_{k+1} carries the velocity bounds.
    pub(crate) bounded: Vec<bool>,
    /// The taut-tether model's rows are in the problem.
    pub(crate) tether_rows: bool,
    /// Their data (boat, UAV): unit vector along the line and the least
    /// offset along it (`TetherLink::stretch_floor`); `None` leaves the row
    /// open. The stern sits `attach_x_m` along the hull.
    pub(crate) tension: [Option<([f64; 2], f64)>; 2],
    pub(crate) attach_x_m: f64,
    /// The boat's heading change within the horizon, rad, either way.
    pub(crate) max_turn_rad: f64,
}

impl TickQp {
    pub fn horizon(&self) -> usize {
        self.model_of.len()
    }

    pub fn dims(&self) -> Dims {
        self.dims
    }

    /// Whether each line's tension row (boat, UAV) binds this tick (an
    /// open one holds the placeholder bound); `None` on a model without
    /// them.
    pub fn tension_rows_active(&self) -> Option<[bool; 2]> {
        self.tether_rows
            .then(|| [self.tension[0].is_some(), self.tension[1].is_some()])
    }

    pub(crate) fn model(&self, k: usize) -> &DiscreteModel {
        &self.models[self.model_of[k]]
    }
}

/// The inequality rows of the QP, by what they mean.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RowName {
    /// Input `j` at most / at least its bound.
    InputHigh(usize),
    InputLow(usize),
    /// The UAV's horizontal distance from the object along the band's
    /// normal, within the band's half-width of its radius.
    BandOuter,
    BandInner,
    /// The UAV's altitude within the no-lift band.
    AltitudeHigh,
    AltitudeLow,
    /// A velocity state (the UAV's, the boat's surge and yaw rate) bounded.
    SpeedHigh(usize),
    SpeedLow(usize),
    /// The taut-tether model: neither line planned slack.
    TensionUsv,
    TensionUav,
    /// The boat's heading change within the horizon, both ways.
    TurnLeft,
    TurnRight,
}

impl RowName {
    /// A number per row, unique within a stage (for warm starts).
    pub fn tag(self) -> u16 {
        let of = |base: u16, i: usize| base + u16::try_from(i).unwrap_or(0xff);
        match self {
            RowName::InputHigh(j) => of(0x100, j),
            RowName::InputLow(j) => of(0x200, j),
            RowName::BandOuter => 1,
            RowName::BandInner => 2,
            RowName::AltitudeHigh => 3,
            RowName::AltitudeLow => 4,
            RowName::SpeedHigh(s) => of(0x300, s),
            RowName::SpeedLow(s) => of(0x400, s),
            RowName::TensionUsv => 5,
            RowName::TensionUav => 6,
            RowName::TurnLeft => 7,
            RowName::TurnRight => 8,
        }
    }
}

/// A variable of stage `k`: the input `u_k` or the state `x_{k+1}`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Var {
    Input(usize),
    State(usize),
}

/// How a row may be violated: never, or at a slack's price (the band's own,
/// or the one the other soft rows share where a back-end shares slacks).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Slack {
    Hard,
    Band,
    Bound,
}

/// Most variables in a row.
pub const ROW_VARS: usize = 5;

/// One declared row: what it is, on which variables, how soft.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RowDecl {
    pub name: RowName,
    vars: [Var; ROW_VARS],
    len: usize,
    pub slack: Slack,
}

/// An inactive row's bound: `0 <= OPEN`.
pub(crate) const OPEN: f64 = 1e3;

impl RowDecl {
    fn new(name: RowName, vars: &[Var], slack: Slack) -> Self {
        let mut v = [Var::State(0); ROW_VARS];
        let len = vars.len().min(ROW_VARS);
        v[..len].copy_from_slice(&vars[..len]);
        RowDecl {
            name,
            vars: v,
            len,
            slack,
        }
    }

    #[cfg(test)]
    pub(crate) fn new_for_test(name: RowName, vars: &[Var]) -> Self {
        RowDecl::new(name, vars, Slack::Bound)
    }

    pub fn vars(&self) -> &[Var] {
        &self.vars[..self.len]
    }

    /// The row's coefficients (one per [`RowDecl::vars`]) and bound at stage `k`.
    pub fn value(&self, qp: &TickQp, k: usize) -> ([f64; ROW_VARS], f64) {
        let mut c = [0.0; ROW_VARS];
        let h = match self.name {
            RowName::InputHigh(j) => {
                c[0] = 1.0;
                qp.umax[j]
            }
            RowName::InputLow(j) => {
                c[0] = -1.0;
                -qp.umin[j]
            }
            RowName::BandOuter | RowName::BandInner => band(&mut c, qp, k, self.name),
            RowName::AltitudeHigh => {
                c[0] = 1.0;
                qp.z_band.1
            }
            RowName::AltitudeLow => {
                c[0] = -1.0;
                -qp.z_band.0
            }
            RowName::SpeedHigh(s) => {
                c[0] = 1.0;
                speed_bound(qp, s).0
            }
            RowName::SpeedLow(s) => {
                c[0] = -1.0;
                speed_bound(qp, s).1
            }
            RowName::TensionUsv => usv_tension(&mut c, qp),
            RowName::TensionUav => uav_tension(&mut c, qp),
            RowName::TurnLeft => {
                c[0] = 1.0;
                qp.max_turn_rad
            }
            RowName::TurnRight => {
                c[0] = -1.0;
                qp.max_turn_rad
            }
        };
        (c, h)
    }
}

/// Two rows on `normal . (p_u - p_o)`: at most the radius plus the band's
/// half-width, at least the radius less it.
fn band(c: &mut [f64; ROW_VARS], qp: &TickQp, k: usize, name: RowName) -> f64 {
    let (nrm, r, e) = (qp.normals[k], qp.radii[k], qp.band_half_width);
    let (sign, h) = if name == RowName::BandOuter {
        (1.0, r + e)
    } else {
        (-1.0, -(r - e).max(0.0))
    };
    *c = [
        -sign * nrm[0],
        -sign * nrm[1],
        sign * nrm[0],
        sign * nrm[1],
        0.0,
    ];
    h
}

/// (upper bound, minus the lower bound) of a velocity state.
fn speed_bound(qp: &TickQp, s: usize) -> (f64, f64) {
    match s {
        ix::UB => (qp.surge.1, -qp.surge.0),
        ix::RB => (qp.yaw_rate_max, qp.yaw_rate_max),
        _ => (qp.uav_vmax, qp.uav_vmax),
    }
}

/// The boat's line on (p_o, x_b, y_b, psi): `n' (stern - p_o) >= floor`.
fn usv_tension(c: &mut [f64; ROW_VARS], qp: &TickQp) -> f64 {
    let a = qp.attach_x_m;
    match qp.tension[0] {
        Some((n, floor)) => {
            *c = [n[0], n[1], -n[0], -n[1], -n[1] * a];
            n[0] * a - floor
        }
        None => OPEN,
    }
}

/// The UAV's on (p_o, x_u, y_u): `n' (p_u - p_o) >= floor`.
fn uav_tension(c: &mut [f64; ROW_VARS], qp: &TickQp) -> f64 {
    match qp.tension[1] {
        Some((n, floor)) => {
            *c = [n[0], n[1], -n[0], -n[1], 0.0];
            -floor
        }
        None => OPEN,
    }
}

/// The rows of stage `k`, in the order every back-end keeps them.
pub fn stage_rows(qp: &TickQp, k: usize) -> Vec<RowDecl> {
    use RowName::*;
    use Var::{Input, State};
    let uav = qp.dims.with_uav;
    let mut v = Vec::new();
    for j in 0..qp.dims.nu {
        v.push(RowDecl::new(InputHigh(j), &[Input(j)], Slack::Hard));
        v.push(RowDecl::new(InputLow(j), &[Input(j)], Slack::Hard));
    }
    // The UAV's offset from the object in the plane: the band's and its line's rows.
    let offset = [
        State(ix::PO),
        State(ix::PO + 1),
        State(ix::XU),
        State(ix::YU),
    ];
    if uav {
        v.push(RowDecl::new(BandOuter, &offset, Slack::Band));
        v.push(RowDecl::new(BandInner, &offset, Slack::Band));
        v.push(RowDecl::new(AltitudeHigh, &[State(ix::ZU)], Slack::Bound));
        v.push(RowDecl::new(AltitudeLow, &[State(ix::ZU)], Slack::Bound));
    }
    if qp.bounded.get(k).copied().unwrap_or(false) {
        let speeds: &[usize] = if uav {
            &[ix::UU, ix::VU, ix::WU, ix::UB, ix::RB]
        } else {
            &[ix::UB, ix::RB]
        };
        for &s in speeds {
            v.push(RowDecl::new(SpeedHigh(s), &[State(s)], Slack::Bound));
            v.push(RowDecl::new(SpeedLow(s), &[State(s)], Slack::Bound));
        }
    }
    if qp.tether_rows {
        let stern = [
            State(ix::PO),
            State(ix::PO + 1),
            State(ix::XB),
            State(ix::YB),
            State(ix::PSI),
        ];
        v.push(RowDecl::new(TensionUsv, &stern, Slack::Bound));
        if uav {
            v.push(RowDecl::new(TensionUav, &offset, Slack::Bound));
        }
        v.push(RowDecl::new(TurnLeft, &[State(ix::PSI)], Slack::Bound));
        v.push(RowDecl::new(TurnRight, &[State(ix::PSI)], Slack::Bound));
    }
    v
}

/// Every stage's rows; an error names a row on a variable the model does not have.
pub fn declare(qp: &TickQp) -> Result<Vec<Vec<RowDecl>>, String> {
    let all: Vec<Vec<RowDecl>> = (0..qp.horizon()).map(|k| stage_rows(qp, k)).collect();
    for row in all.iter().flatten() {
        for v in row.vars() {
            let ok = match *v {
                Var::Input(j) => j < qp.dims.nu,
                Var::State(s) => s < qp.dims.nx,
            };
            if !ok {
                return Err(format!("row {:?} is on {v:?}, not in the model", row.name));
            }
        }
    }
    Ok(all)
}

/// The structure of the team's QP from the configuration (its values are
/// set each tick): the models and patterns from a generic linearisation
/// (every coupling present), the weights, the bounds.
pub(crate) fn for_config(
    cfg: &config::Config,
    dims: Dims,
    params: &crate::model::ModelParams,
    h: &crate::horizon::Horizon,
) -> TickQp {
    use crate::model::{continuous, discrete_fixed, discretise};
    let n = h.len();
    let m = &cfg.mpc;
    let generic = [1.0, 0.5, 0.2];
    let (ac, bc) = continuous(params, dims, generic);
    let (ad, bd) = discretise(&ac, &bc, h.dt);
    let (q_diag, r_diag, w_diag) = weights(cfg, dims);
    let (umin, umax) = input_bounds(cfg, dims);
    let alt_band = crate::tethers::altitude_band(cfg);
    let radius = crate::tethers::band_radius(cfg, 0.5 * (alt_band.0 + alt_band.1));
    TickQp {
        dims,
        models: [
            discrete_fixed(params, dims, generic, h.dt),
            discrete_fixed(params, dims, generic, m.coarse_dt_s),
        ],
        model_of: h.model_of.clone(),
        pattern: (pattern_of(&ad), pattern_of(&bd)),
        warm_source: h.warm_source.clone(),
        x0: vec![0.0; dims.nx],
        last_input: vec![0.0; dims.nu],
        reference: vec![0.0; n * dims.nx],
        stage_weight: h.stage_weight.clone(),
        q_diag,
        r_diag,
        w_diag,
        slack_l1: m.slack_l1,
        slack_l2: m.slack_l2,
        umin,
        umax,
        normals: vec![[-1.0, 0.0]; n],
        radii: vec![radius; n],
        band_half_width: m.tether_band_m,
        z_band: alt_band,
        uav_vmax: m.uav_max_speed_m_s / params.uav_a1,
        surge: (m.usv_min_surge_m_s, m.usv_max_surge_m_s),
        yaw_rate_max: m.usv_max_yaw_rate_rad_s,
        bounded: h.bounded.clone(),
        tether_rows: params.tether.is_some(),
        tension: [None, None],
        attach_x_m: cfg.usv.tether_attach_x_m,
        max_turn_rad: m.tether_max_turn_rad,
    }
}

fn pattern_of(m: &nalgebra::DMatrix<f64>) -> Vec<(usize, usize)> {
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

/// Stage weights (Q diagonal per state, R and rate weights per input).
fn weights(cfg: &config::Config, dims: Dims) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let w = &cfg.mpc.weights;
    let boat: [(&[usize], f64); 6] = [
        (&[ix::PO, ix::PO + 1], w.object_position),
        (&[ix::VO, ix::VO + 1], w.object_velocity),
        (&[ix::XB, ix::YB], w.usv_position),
        (&[ix::PSI], w.usv_heading),
        (&[ix::UB, ix::VB], w.usv_velocity),
        (&[ix::RB], w.usv_yaw_rate),
    ];
    let uav: [(&[usize], f64); 3] = [
        (&[ix::XU, ix::YU], w.uav_position),
        (&[ix::UU, ix::VU, ix::WU], w.uav_velocity),
        (&[ix::ZU], w.uav_altitude),
    ];
    let mut q = vec![0.0; dims.nx];
    let with_uav: &[(&[usize], f64)] = if dims.with_uav { &uav } else { &[] };
    for &(states, weight) in boat.iter().chain(with_uav) {
        for &i in states {
            q[i] = weight;
        }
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
fn input_bounds(cfg: &config::Config, dims: Dims) -> (Vec<f64>, Vec<f64>) {
    let c = &cfg.usv.thrust_curve;
    let unit = crate::model::THRUST_UNIT_N;
    let mut lo = vec![c.reachable_reverse_n() / unit; dims.nu];
    let mut hi = vec![c.reachable_forward_n() / unit; dims.nu];
    for j in 2..dims.nu {
        lo[j] = -cfg.mpc.uav_max_acceleration_m_s2 / cfg.mpc.uav_b1;
        hi[j] = cfg.mpc.uav_max_acceleration_m_s2 / cfg.mpc.uav_b1;
    }
    (lo, hi)
}
