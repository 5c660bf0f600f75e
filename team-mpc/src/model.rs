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
use nalgebra::{DMatrix, SMatrix};

/// Largest state and input counts (the team); usv-only uses the leading blocks.
pub const NX_MAX: usize = 16;
pub const NU_MAX: usize = 5;

/// Disturbance accelerations the model can carry (offset-free MPC): the
/// object's (x, y) and the USV's (surge, sway, yaw), in the tick's frame.
pub const ND: usize = 5;

/// Discrete model at full size; rows and columns beyond the mode's are zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscreteModel {
    pub a: SMatrix<f64, NX_MAX, NX_MAX>,
    pub b: SMatrix<f64, NX_MAX, NU_MAX>,
    /// Effect of a constant disturbance acceleration over the step.
    pub e: SMatrix<f64, NX_MAX, ND>,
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
    pub usv_damping_linear: [f64; 3],
    pub usv_damping_quadratic: [f64; 3],
    pub thruster_separation_m: f64,
    pub uav_a1: f64,
    pub uav_b1: f64,
    /// How much of each robot's acceleration reaches the object, 0..1: 1
    /// with its tether taut (the paper's coupling), 0 with it slack (a slack
    /// line carries nothing). Set every tick from the geometry.
    pub usv_coupling: f64,
    pub uav_coupling: f64,
}

impl ModelParams {
    pub fn from_config(cfg: &Config) -> Self {
        let o = &cfg.object;
        let u = &cfg.usv;
        // A floating object displaces its own mass: added mass = coefficient x mass.
        let displaced = o.mass_kg.min(
            cfg.physics.water_density_kg_m3 * 4.0 / 3.0 * std::f64::consts::PI * o.radius_m.powi(3),
        );
        ModelParams {
            object_inertia_kg: o.mass_kg + o.added_mass_coefficient * displaced,
            object_damping_n_s_m: cfg.mpc.object_damping_n_s_m,
            usv_inertia: u.inertia(),
            usv_damping_linear: [
                u.damping_surge_linear,
                u.damping_sway_linear,
                u.damping_yaw_linear,
            ],
            usv_damping_quadratic: [
                u.damping_surge_quadratic,
                u.damping_sway_quadratic,
                u.damping_yaw_quadratic,
            ],
            thruster_separation_m: u.thruster_separation_m,
            uav_a1: cfg.mpc.uav_a1,
            uav_b1: cfg.mpc.uav_b1,
            usv_coupling: 1.0,
            uav_coupling: 1.0,
        }
    }
}

/// Continuous-time matrices (A, B) with the USV's damping linearised as the
/// secant at its current body velocity `nu` (exact at that velocity).
pub fn continuous(p: &ModelParams, dims: Dims, nu: [f64; 3]) -> (DMatrix<f64>, DMatrix<f64>) {
    use ix::*;
    let mut a = DMatrix::zeros(dims.nx, dims.nx);
    let mut b = DMatrix::zeros(dims.nx, dims.nu);
    let d = [
        p.usv_damping_linear[0] + p.usv_damping_quadratic[0] * nu[0].abs(),
        p.usv_damping_linear[1] + p.usv_damping_quadratic[1] * nu[1].abs(),
        p.usv_damping_linear[2] + p.usv_damping_quadratic[2] * nu[2].abs(),
    ];
    let m = p.usv_inertia;
    let half = 0.5 * p.thruster_separation_m * THRUST_UNIT_N;
    // USV: eta' = nu; nu' = M^-1 (B_b u - D nu). FLU: starboard thrust turns left.
    a[(XB, UB)] = 1.0;
    a[(YB, VB)] = 1.0;
    a[(PSI, RB)] = 1.0;
    a[(UB, UB)] = -d[0] / m[0];
    a[(VB, VB)] = -d[1] / m[1];
    a[(RB, RB)] = -d[2] / m[2];
    b[(UB, TP)] = THRUST_UNIT_N / m[0];
    b[(UB, TS)] = THRUST_UNIT_N / m[0];
    b[(RB, TP)] = -half / m[2];
    b[(RB, TS)] = half / m[2];
    // Object: p' = v; v' = -D_o/M_o v + (USV planar acceleration) + (UAV acceleration).
    let kd = p.object_damping_n_s_m / p.object_inertia_kg;
    for i in 0..2 {
        a[(PO + i, VO + i)] = 1.0;
        a[(VO + i, VO + i)] = -kd;
    }
    // USV planar acceleration is the rows UB, VB of (A x + B u).
    for j in 0..dims.nx {
        a[(VO, j)] += p.usv_coupling * a[(UB, j)];
        a[(VO + 1, j)] += p.usv_coupling * a[(VB, j)];
    }
    for j in 0..2 {
        b[(VO, j)] += p.usv_coupling * b[(UB, j)];
        b[(VO + 1, j)] += p.usv_coupling * b[(VB, j)];
    }
    if dims.with_uav {
        for (pos, vel, inp) in [(XU, UU, AX), (YU, VU, AY), (ZU, WU, AZ)] {
            a[(pos, vel)] = p.uav_a1;
            b[(vel, inp)] = p.uav_b1;
        }
        b[(VO, AX)] += p.uav_coupling * p.uav_b1;
        b[(VO + 1, AY)] += p.uav_coupling * p.uav_b1;
    }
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

const NG: usize = NX_MAX + NU_MAX + ND;

fn split(e: &SMatrix<f64, NG, NG>) -> DiscreteModel {
    DiscreteModel {
        a: e.fixed_view::<NX_MAX, NX_MAX>(0, 0).into_owned(),
        b: e.fixed_view::<NX_MAX, NU_MAX>(0, NX_MAX).into_owned(),
        e: e.fixed_view::<NX_MAX, ND>(0, NX_MAX + NU_MAX).into_owned(),
    }
}

/// The continuous model with its inputs and disturbances as extra
/// (constant) states: its exponential times dt is the zero-order hold.
fn generator(p: &ModelParams, dims: Dims, nu: [f64; 3]) -> SMatrix<f64, NG, NG> {
    const N: usize = NG;
    use ix::*;
    let mut m = SMatrix::<f64, N, N>::zeros();
    let d = [
        p.usv_damping_linear[0] + p.usv_damping_quadratic[0] * nu[0].abs(),
        p.usv_damping_linear[1] + p.usv_damping_quadratic[1] * nu[1].abs(),
        p.usv_damping_linear[2] + p.usv_damping_quadratic[2] * nu[2].abs(),
    ];
    let inertia = p.usv_inertia;
    let half = 0.5 * p.thruster_separation_m * THRUST_UNIT_N;
    let bcol = |j: usize| NX_MAX + j;
    // Same entries as `continuous` (kept side by side; a test checks they agree).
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
    for j in 0..N {
        m[(VO, j)] += p.usv_coupling * m[(UB, j)];
        m[(VO + 1, j)] += p.usv_coupling * m[(VB, j)];
    }
    if dims.with_uav {
        for (pos, vel, inp) in [(XU, UU, AX), (YU, VU, AY), (ZU, WU, AZ)] {
            m[(pos, vel)] = p.uav_a1;
            m[(vel, bcol(inp))] = p.uav_b1;
        }
        m[(VO, bcol(AX))] += p.uav_coupling * p.uav_b1;
        m[(VO + 1, bcol(AY))] += p.uav_coupling * p.uav_b1;
    }
    let dcol = |j: usize| NX_MAX + NU_MAX + j;
    m[(VO, dcol(0))] = 1.0;
    m[(VO + 1, dcol(1))] = 1.0;
    m[(UB, dcol(2))] = 1.0;
    m[(VB, dcol(3))] = 1.0;
    m[(RB, dcol(4))] = 1.0;
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> ModelParams {
        ModelParams::from_config(&Config::default())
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
            assert!((coarse.e - l.e).amax() < 1e-10, "{long}");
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
}
