//! The paper's prediction model in the vessel-parallel frame, discretised
//! exactly (zero-order hold, matrix exponential).
//!
//! State (with the UAV; `usv-only` drops the last six):
//! `[p_o(2), v_o(2), x_b, y_b, psi_b, u_b, v_b, r_b, x_u, u_u, y_u, v_u, z_u, w_u]`,
//! positions relative to the object at the start of the tick, axes rotated
//! by the USV's heading then. Input: `[T_port, T_starboard]` in units of
//! [`THRUST_UNIT_N`] (scaling keeps the QP well conditioned), then the UAV's
//! acceleration `[a_x, a_y, a_z]` in m/s^2.

use config::Config;
use nalgebra::{DMatrix, SMatrix, SVector};

/// Largest state and input counts (the team); usv-only uses the leading blocks.
pub const NX_MAX: usize = 16;
pub const NU_MAX: usize = 5;

/// Discrete model at full size; rows and columns beyond the mode's are zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscreteModel {
    pub a: SMatrix<f64, NX_MAX, NX_MAX>,
    pub b: SMatrix<f64, NX_MAX, NU_MAX>,
    /// Affine term over the step (the taut-tether model's forces at the
    /// linearisation point; zero in the paper's model).
    pub c: SVector<f64, NX_MAX>,
}

/// Thrust is scaled to this unit inside the QP.
pub const THRUST_UNIT_N: f64 = 100.0;

/// Index of each state.
pub mod ix {
    pub const PO: usize = 0;
    pub const VO: usize = 2;
    pub const XB: usize = 4;
    pub const YB: usize = 5;
    pub const PSI: usize = 6;
    pub const UB: usize = 7;
    pub const VB: usize = 8;
    pub const RB: usize = 9;
    pub const XU: usize = 10;
    pub const UU: usize = 11;
    pub const YU: usize = 12;
    pub const VU: usize = 13;
    pub const ZU: usize = 14;
    pub const WU: usize = 15;
    /// Inputs.
    pub const TP: usize = 0;
    pub const TS: usize = 1;
    pub const AX: usize = 2;
    pub const AY: usize = 3;
    pub const AZ: usize = 4;
}

/// Dimensions of the team's model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dims {
    pub with_uav: bool,
    pub nx: usize,
    pub nu: usize,
}

impl Dims {
    pub fn new(with_uav: bool) -> Self {
        if with_uav {
            Dims {
                with_uav,
                nx: 16,
                nu: 5,
            }
        } else {
            Dims {
                with_uav,
                nx: 10,
                nu: 2,
            }
        }
    }
}

/// Physical parameters the model needs, taken from the configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelParams {
    pub object_inertia_kg: f64,
    pub object_damping_n_s_m: f64,
    pub usv_inertia: [f64; 3],
    pub usv_damping: config::HullDamping,
    pub thruster_separation_m: f64,
    pub uav_a1: f64,
    pub uav_b1: f64,
    /// How much of each robot's acceleration reaches the object, 0..1: 1
    /// with its tether taut (the paper's coupling), 0 with it slack (a slack
    /// line carries nothing). Set every tick from the geometry.
    pub usv_coupling: f64,
    pub uav_coupling: f64,
    /// The taut-tether model's forces, linearised every tick; `None` is the
    /// paper's model (the robots' accelerations carry the object).
    pub tether: Option<TetherTerms>,
}

/// One tether linearised at the tick's geometry, in the tick frame: the
/// horizontal force on the object is `f0 + k (d - d0) + c d'`, where `d` is
/// the tether's far end (the boat's stern, the UAV) relative to the object.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TetherLink {
    pub f0_n: [f64; 2],
    pub d0_m: [f64; 2],
    pub k_n_m: [[f64; 2]; 2],
    pub c_n_s_m: [[f64; 2]; 2],
}

impl TetherLink {
    /// A taut tether pulling with `tension_n` (its horizontal part) towards
    /// `d0_m`: stiff along the tether (`axial_n_m`, `axial_n_s_m`, already
    /// projected on the plane), `tension / distance` across it (a pendulum's
    /// restoring force). `taut` (0..1) scales it all: a slack line carries nothing.
    pub fn taut(
        d0_m: [f64; 2],
        tension_n: f64,
        axial_n_m: f64,
        axial_n_s_m: f64,
        taut: f64,
    ) -> Self {
        let rho = d0_m[0].hypot(d0_m[1]);
        // NaN fails both comparisons: no force.
        let usable = rho > 1e-3 && taut > 0.0 && tension_n.is_finite();
        if !usable {
            return TetherLink {
                d0_m,
                ..TetherLink::default()
            };
        }
        let n = [d0_m[0] / rho, d0_m[1] / rho];
        let across = tension_n.max(0.0) / rho;
        let mut k = [[0.0; 2]; 2];
        let mut c = [[0.0; 2]; 2];
        for i in 0..2 {
            for j in 0..2 {
                let nn = n[i] * n[j];
                let eye = if i == j { 1.0 } else { 0.0 };
                k[i][j] = taut * (axial_n_m * nn + across * (eye - nn));
                c[i][j] = taut * axial_n_s_m * nn;
            }
        }
        TetherLink {
            f0_n: [taut * tension_n * n[0], taut * tension_n * n[1]],
            d0_m,
            k_n_m: k,
            c_n_s_m: c,
        }
    }

    /// The row that keeps the line from being planned slack: the far end's
    /// offset along the line, `n' d`, stays at least `floor`, where the
    /// model's tension falls to `min_tension_n`. `None` for a slack line.
    pub fn stretch_floor(&self, min_tension_n: f64) -> Option<([f64; 2], f64)> {
        let n = {
            let r = self.d0_m[0].hypot(self.d0_m[1]);
            if r.is_nan() || r <= 1e-3 {
                return None;
            }
            [self.d0_m[0] / r, self.d0_m[1] / r]
        };
        let k = &self.k_n_m;
        let along =
            n[0] * (k[0][0] * n[0] + k[0][1] * n[1]) + n[1] * (k[1][0] * n[0] + k[1][1] * n[1]);
        if along.is_nan() || along <= 1e-9 {
            return None;
        }
        let tension = n[0] * self.f0_n[0] + n[1] * self.f0_n[1];
        let floor = n[0] * self.d0_m[0] + n[1] * self.d0_m[1] + (min_tension_n - tension) / along;
        floor.is_finite().then_some((n, floor))
    }
}

/// What the taut-tether model adds to the team's model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TetherTerms {
    pub usv: TetherLink,
    pub uav: TetherLink,
    /// Where the boat's tether is made fast, along its hull, m (negative: astern).
    pub attach_x_m: f64,
    pub uav_mass_kg: f64,
}

impl TetherTerms {
    /// A linearisation with every coupling present (for structural patterns).
    pub fn generic(attach_x_m: f64, uav_mass_kg: f64) -> Self {
        TetherTerms {
            usv: TetherLink::taut([3.0, 1.0], 10.0, 500.0, 100.0, 1.0),
            uav: TetherLink::taut([-3.0, 2.0], 5.0, 300.0, 60.0, 1.0),
            attach_x_m,
            uav_mass_kg,
        }
    }
}

impl ModelParams {
    pub fn from_config(cfg: &Config) -> Self {
        let o = &cfg.object;
        let u = &cfg.usv;
        ModelParams {
            object_inertia_kg: o.inertia_kg(&cfg.physics),
            object_damping_n_s_m: cfg.mpc.object_damping_n_s_m,
            usv_inertia: u.inertia(),
            usv_damping: u.damping_law(),
            thruster_separation_m: u.thruster_separation_m,
            uav_a1: cfg.mpc.uav_a1,
            uav_b1: cfg.mpc.uav_b1,
            usv_coupling: 1.0,
            uav_coupling: 1.0,
            tether: match cfg.mpc.model {
                config::PredictionModel::Paper => None,
                config::PredictionModel::TautTether => {
                    Some(TetherTerms::generic(u.tether_attach_x_m, cfg.uav.mass_kg))
                }
            },
        }
    }
}

/// Continuous-time matrices (A, B) with the USV's damping linearised as the
/// secant at its current body velocity `nu` (exact at that velocity).
pub fn continuous(p: &ModelParams, dims: Dims, nu: [f64; 3]) -> (DMatrix<f64>, DMatrix<f64>) {
    let g = generator(p, dims, nu);
    let a = DMatrix::from_fn(dims.nx, dims.nx, |i, j| g[(i, j)]);
    let b = DMatrix::from_fn(dims.nx, dims.nu, |i, j| g[(i, NX_MAX + j)]);
    (a, b)
}

/// Exact zero-order-hold discretisation: exp([[A, B], [0, 0]] dt).
pub fn discretise(a: &DMatrix<f64>, b: &DMatrix<f64>, dt: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (nx, nu) = (a.nrows(), b.ncols());
    let mut m = DMatrix::zeros(nx + nu, nx + nu);
    m.view_mut((0, 0), (nx, nx)).copy_from(&(a * dt));
    m.view_mut((0, nx), (nx, nu)).copy_from(&(b * dt));
    let e = m.exp();
    (
        e.view((0, 0), (nx, nx)).into_owned(),
        e.view((0, nx), (nx, nu)).into_owned(),
    )
}

/// As [`continuous`] then [`discretise`], on the stack: no heap allocation,
/// so the control tick allocates nothing for its model.
pub fn discrete_fixed(p: &ModelParams, dims: Dims, nu: [f64; 3], dt: f64) -> DiscreteModel {
    split(&(generator(p, dims, nu) * dt).exp())
}

/// The models for two step lengths. When `long` is a whole multiple of
/// `short` (up to 8), its model is a power of the short one: exact for a
/// zero-order hold, and a few products instead of a second exponential.
pub fn discrete_pair(
    p: &ModelParams,
    dims: Dims,
    nu: [f64; 3],
    short: f64,
    long: f64,
) -> (DiscreteModel, DiscreteModel) {
    let g = generator(p, dims, nu);
    let e = (g * short).exp();
    let ratio = long / short;
    let whole = (1..=8_u32).find(|&w| (ratio - f64::from(w)).abs() < 1e-9);
    let long_e = if let Some(w) = whole {
        let mut acc = e;
        for _ in 1..w {
            acc *= e;
        }
        acc
    } else {
        (g * long).exp()
    };
    (split(&e), split(&long_e))
}

/// The generator's columns: states, inputs, the constant 1.
const NG: usize = NX_MAX + NU_MAX + 1;
const AFFINE: usize = NG - 1;

fn split(e: &SMatrix<f64, NG, NG>) -> DiscreteModel {
    DiscreteModel {
        a: e.fixed_view::<NX_MAX, NX_MAX>(0, 0).into_owned(),
        b: e.fixed_view::<NX_MAX, NU_MAX>(0, NX_MAX).into_owned(),
        c: e.fixed_view::<NX_MAX, 1>(0, AFFINE).into_owned(),
    }
}

/// The continuous model with its inputs as extra
/// (constant) states: its exponential times dt is the zero-order hold.
fn generator(p: &ModelParams, dims: Dims, nu: [f64; 3]) -> SMatrix<f64, NG, NG> {
    const N: usize = NG;
    use ix::*;
    let mut m = SMatrix::<f64, N, N>::zeros();
    let d = p.usv_damping.at(nu);
    let inertia = p.usv_inertia;
    let half = 0.5 * p.thruster_separation_m * THRUST_UNIT_N;
    let bcol = |j: usize| NX_MAX + j;
    m[(XB, UB)] = 1.0;
    m[(YB, VB)] = 1.0;
    m[(PSI, RB)] = 1.0;
    m[(UB, UB)] = -d[0] / inertia[0];
    m[(VB, VB)] = -d[1] / inertia[1];
    m[(RB, RB)] = -d[2] / inertia[2];
    m[(UB, bcol(TP))] = THRUST_UNIT_N / inertia[0];
    m[(UB, bcol(TS))] = THRUST_UNIT_N / inertia[0];
    m[(RB, bcol(TP))] = -half / inertia[2];
    m[(RB, bcol(TS))] = half / inertia[2];
    let kd = p.object_damping_n_s_m / p.object_inertia_kg;
    for i in 0..2 {
        m[(PO + i, VO + i)] = 1.0;
        m[(VO + i, VO + i)] = -kd;
    }
    if dims.with_uav {
        for (pos, vel, inp) in [(XU, UU, AX), (YU, VU, AY), (ZU, WU, AZ)] {
            m[(pos, vel)] = p.uav_a1;
            m[(vel, bcol(inp))] = p.uav_b1;
        }
    }
    match &p.tether {
        None => paper_coupling(&mut m, p, dims),
        Some(t) => tether_forces(&mut m, p, dims, nu, t),
    }
    m
}

/// The paper's coupling: the object's acceleration is the boat's planar
/// acceleration plus the UAV's (each scaled by how taut its tether is).
fn paper_coupling(m: &mut SMatrix<f64, NG, NG>, p: &ModelParams, dims: Dims) {
    use ix::*;
    // The boat's planar acceleration is the rows UB, VB of the generator.
    for j in 0..NG {
        m[(VO, j)] += p.usv_coupling * m[(UB, j)];
        m[(VO + 1, j)] += p.usv_coupling * m[(VB, j)];
    }
    if dims.with_uav {
        m[(VO, NX_MAX + AX)] += p.uav_coupling * p.uav_b1;
        m[(VO + 1, NX_MAX + AY)] += p.uav_coupling * p.uav_b1;
    }
}

/// The taut-tether model: each tether's force, linear in the far end's
/// offset from the object and its rate, pulls the object and (reversed) the
/// robot. The boat's stern at small yaw: `(x_b + a, y_b + a psi)`.
fn tether_forces(
    m: &mut SMatrix<f64, NG, NG>,
    p: &ModelParams,
    dims: Dims,
    nu: [f64; 3],
    t: &TetherTerms,
) {
    use ix::*;
    // Heading steers the boat's track (first order in psi about the tick's
    // surge and sway): without it, turning is free in the model and swinging
    // the stern sideways looks like a way to pull the object.
    m[(XB, PSI)] -= nu[1];
    m[(YB, PSI)] += nu[0];
    // The tow's axial pull on a stern swung sideways by psi: a restoring moment.
    m[(RB, PSI)] += t.attach_x_m * t.usv.f0_n[0] / p.usv_inertia[2];
    // Offset d = D x + d_const and its rate d' = V x, as rows over the generator's columns.
    type Rows = [[f64; NG]; 2];
    let force = |m: &mut SMatrix<f64, NG, NG>,
                 link: &TetherLink,
                 dpos: &Rows,
                 dvel: &Rows,
                 dconst: [f64; 2],
                 on: &[(usize, [f64; 2])]| {
        let (k, c) = (link.k_n_m, link.c_n_s_m);
        for i in 0..2 {
            let mut row = [0.0; NG];
            for (j, r) in row.iter_mut().enumerate() {
                *r = k[i][0] * dpos[0][j]
                    + k[i][1] * dpos[1][j]
                    + c[i][0] * dvel[0][j]
                    + c[i][1] * dvel[1][j];
            }
            row[AFFINE] += link.f0_n[i]
                + k[i][0] * (dconst[0] - link.d0_m[0])
                + k[i][1] * (dconst[1] - link.d0_m[1]);
            // `on`: (state, gain per newton of the x and y force).
            for &(s, g) in on {
                for (j, r) in row.iter().enumerate() {
                    m[(s, j)] += g[i] * r;
                }
            }
        }
    };
    let mo = p.object_inertia_kg;
    let object = [(VO, [1.0 / mo, 0.0]), (VO + 1, [0.0, 1.0 / mo])];
    let a = t.attach_x_m;
    let mut dpos = [[0.0; NG]; 2];
    let mut dvel = [[0.0; NG]; 2];
    dpos[0][XB] = 1.0;
    dpos[0][PO] = -1.0;
    dpos[1][YB] = 1.0;
    dpos[1][PSI] = a;
    dpos[1][PO + 1] = -1.0;
    dvel[0][UB] = 1.0;
    dvel[0][VO] = -1.0;
    dvel[1][VB] = 1.0;
    dvel[1][RB] = a;
    dvel[1][VO + 1] = -1.0;
    let inertia = p.usv_inertia;
    let boat = [
        (UB, [-1.0 / inertia[0], 0.0]),
        (VB, [0.0, -1.0 / inertia[1]]),
        (RB, [0.0, -a / inertia[2]]),
    ];
    let on = [object[0], object[1], boat[0], boat[1], boat[2]];
    force(m, &t.usv, &dpos, &dvel, [a, 0.0], &on);
    if dims.with_uav {
        let mut dpos = [[0.0; NG]; 2];
        let mut dvel = [[0.0; NG]; 2];
        for (i, (pos, vel)) in [(XU, UU), (YU, VU)].into_iter().enumerate() {
            dpos[i][pos] = 1.0;
            dpos[i][PO + i] = -1.0;
            dvel[i][vel] = p.uav_a1;
            dvel[i][VO + i] = -1.0;
        }
        let g = -1.0 / (t.uav_mass_kg * p.uav_a1);
        let uav = [(UU, [g, 0.0]), (VU, [0.0, g])];
        let on = [object[0], object[1], uav[0], uav[1]];
        force(m, &t.uav, &dpos, &dvel, [0.0, 0.0], &on);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's model (the hand-derived cases are its).
    fn params() -> ModelParams {
        let mut cfg = Config::default();
        cfg.mpc.model = config::PredictionModel::Paper;
        ModelParams::from_config(&cfg)
    }

    #[test]
    fn equal_thrust_gives_surge_acceleration_2t_over_m() {
        let p = params();
        let dims = Dims::new(true);
        let (a, b) = continuous(&p, dims, [0.0; 3]);
        let t = 1.5; // 150 N each
        let u = nalgebra::DVector::from_vec(vec![t, t, 0.0, 0.0, 0.0]);
        let xdot = &a * nalgebra::DVector::zeros(dims.nx) + &b * u;
        let expect = 2.0 * 150.0 / 180.0;
        assert!((xdot[ix::UB] - expect).abs() < 1e-12);
        assert_eq!(xdot[ix::RB], 0.0);
        // ...and, in the paper's coupling, the object feels the same acceleration.
        assert!((xdot[ix::VO] - expect).abs() < 1e-12);
    }

    #[test]
    fn unequal_thrust_gives_the_yaw_moment() {
        let p = params();
        let (_, b) = continuous(&p, Dims::new(true), [0.0; 3]);
        // 100 N more on starboard: moment d/2 x 100 N, counter-clockwise.
        let r_dot = b[(ix::RB, ix::TS)] - b[(ix::RB, ix::TP)];
        let expect = 2.0 * 0.5 * 2.05427 * 100.0 / 446.0;
        assert!((r_dot - expect).abs() < 1e-6, "{r_dot} vs {expect}");
    }

    #[test]
    fn uav_double_integrator_is_exact() {
        let p = params();
        let dims = Dims::new(true);
        let (a, b) = continuous(&p, dims, [0.0; 3]);
        let dt = 0.1;
        let (ad, bd) = discretise(&a, &b, dt);
        // x+ = x + dt u + dt^2/2 a ; u+ = u + dt a.
        assert!((ad[(ix::XU, ix::UU)] - dt).abs() < 1e-12);
        assert!((ad[(ix::XU, ix::XU)] - 1.0).abs() < 1e-12);
        assert!((bd[(ix::XU, ix::AX)] - dt * dt / 2.0).abs() < 1e-12);
        assert!((bd[(ix::UU, ix::AX)] - dt).abs() < 1e-12);
        assert!((bd[(ix::ZU, ix::AZ)] - dt * dt / 2.0).abs() < 1e-12);
        // Axes do not couple.
        assert_eq!(ad[(ix::XU, ix::YU)], 0.0);
        assert_eq!(bd[(ix::YU, ix::AX)], 0.0);
    }

    #[test]
    fn stack_discretisation_matches_the_dynamic_one() {
        let p = params();
        for with_uav in [true, false] {
            let dims = Dims::new(with_uav);
            let nu = [1.3, -0.2, 0.1];
            let (a, b) = continuous(&p, dims, nu);
            let (ad, bd) = discretise(&a, &b, 0.2);
            let m = discrete_fixed(&p, dims, nu, 0.2);
            let (af, bf) = (m.a, m.b);
            for i in 0..dims.nx {
                for j in 0..dims.nx {
                    assert!((ad[(i, j)] - af[(i, j)]).abs() < 1e-12);
                }
                for j in 0..dims.nu {
                    assert!((bd[(i, j)] - bf[(i, j)]).abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn the_long_step_as_a_power_is_the_exponential() {
        let p = params();
        let dims = Dims::new(true);
        let nu = [1.2, -0.3, 0.15];
        for long in [0.2, 0.3, 0.25] {
            let (short, coarse) = discrete_pair(&p, dims, nu, 0.1, long);
            let s = discrete_fixed(&p, dims, nu, 0.1);
            let l = discrete_fixed(&p, dims, nu, long);
            assert!((short.a - s.a).amax() < 1e-12);
            assert!((coarse.a - l.a).amax() < 1e-10, "{long}");
            assert!((coarse.b - l.b).amax() < 1e-10, "{long}");
        }
    }

    #[test]
    fn zoh_matches_a_fine_euler_integration() {
        let p = params();
        let dims = Dims::new(true);
        let (a, b) = continuous(&p, dims, [1.0, 0.1, 0.05]);
        let (ad, bd) = discretise(&a, &b, 0.1);
        let mut x = nalgebra::DVector::from_fn(dims.nx, |i, _| (i as f64 * 0.37).sin());
        let u = nalgebra::DVector::from_vec(vec![1.2, 0.7, 0.5, -0.3, 0.2]);
        let exact = &ad * &x + &bd * &u;
        let h = 1e-5;
        for _ in 0..10_000 {
            x = &x + (&a * &x + &b * &u) * h;
        }
        assert!((exact - x).amax() < 1e-4);
    }

    #[test]
    fn a_taut_tether_pulls_the_object_and_holds_back_its_robot() {
        use config::PredictionModel;
        let mut cfg = Config::default();
        cfg.mpc.model = PredictionModel::TautTether;
        let mut p = ModelParams::from_config(&cfg);
        p.object_damping_n_s_m = 0.0;
        let (t_b, t_u, k) = (20.0, 8.0, 500.0);
        let mut terms = p.tether.expect("taut-tether terms");
        // Boat's stern 4 m ahead (+x), UAV 4 m astern (-x).
        terms.usv = TetherLink::taut([4.0, 0.0], t_b, k, 0.0, 1.0);
        terms.uav = TetherLink::taut([-4.0, 0.0], t_u, k, 0.0, 1.0);
        p.tether = Some(terms);
        let g = generator(&p, Dims::new(true), [0.0; 3]);
        let mo = p.object_inertia_kg;
        // At the linearisation point (stern 4 m ahead, UAV 4 m astern, at
        // rest): the net pull, and each robot held back by its line.
        let mut z = nalgebra::SVector::<f64, NG>::zeros();
        z[ix::XB] = 4.0 - terms.attach_x_m;
        z[ix::XU] = -4.0;
        z[AFFINE] = 1.0;
        let xdot = g * z;
        assert!((xdot[ix::VO] - (t_b - t_u) / mo).abs() < 1e-12);
        assert!(xdot[ix::VO + 1].abs() < 1e-12);
        assert!((xdot[ix::UB] + t_b / p.usv_inertia[0]).abs() < 1e-12);
        assert!((xdot[ix::UU] - t_u / cfg.uav.mass_kg).abs() < 1e-12);
        // Along the line: stiff; across: the pendulum's tension / length.
        assert!((g[(ix::VO, ix::XB)] - k / mo).abs() < 1e-12);
        assert!((g[(ix::VO + 1, ix::YB)] - t_b / 4.0 / mo).abs() < 1e-12);
        assert!((g[(ix::VO + 1, ix::YU)] - t_u / 4.0 / mo).abs() < 1e-12);
        // The paper's coupling is gone: thrust reaches the object only through the line.
        assert_eq!(g[(ix::VO, NX_MAX + ix::TP)], 0.0);
        assert_eq!(g[(ix::VO, NX_MAX + ix::AX)], 0.0);
        // Heading steers the boat's track; a slack line carries nothing.
        let g2 = generator(&p, Dims::new(true), [1.5, 0.0, 0.0]);
        assert!((g2[(ix::YB, ix::PSI)] - 1.5).abs() < 1e-12);
        let slack = TetherLink::taut([3.0, 0.0], 20.0, k, 10.0, 0.0);
        assert_eq!(slack.k_n_m, [[0.0; 2]; 2]);
        assert_eq!(slack.f0_n, [0.0; 2]);
        assert!(slack.stretch_floor(1.0).is_none());
        // The floor sits where the model's tension falls to the minimum.
        let (n, floor) = terms.usv.stretch_floor(2.0).expect("taut");
        assert_eq!(n, [1.0, 0.0]);
        assert!((floor - (4.0 - 18.0 / k)).abs() < 1e-12);
    }
}
