//! The tethers at this tick's geometry: how taut each is, the taut-tether
//! model's linearisation, and the UAV's band (altitude and radius).

use config::Config;
use hal::TeamState;

use crate::frame::Frame;
use crate::model::{ModelParams, TetherLink};
use crate::output::MpcOutput;

/// 1 with the boat's tether taut, falling to 0 as it goes 0.5 m slack.
pub(crate) fn usv_coupling(cfg: &Config, st: &TeamState) -> f64 {
    let (s, c) = st.usv.yaw_rad.sin_cos();
    let ax = cfg.usv.tether_attach_x_m;
    let d = (st.usv.position.x + c * ax - st.object_position.x)
        .hypot(st.usv.position.y + s * ax - st.object_position.y);
    taut_fraction(d, cfg.tethers.usv.length_m)
}

/// The same for the UAV's tether.
pub(crate) fn uav_coupling(cfg: &Config, st: &TeamState) -> f64 {
    st.uav.map_or(0.0, |u| {
        taut_fraction(
            u.position.distance(st.object_position),
            cfg.tethers.uav.length_m,
        )
    })
}

/// 1 at or beyond taut, 0 at 0.5 m slack, linear between.
fn taut_fraction(distance_m: f64, length_m: f64) -> f64 {
    const RAMP_M: f64 = 0.5;
    ((distance_m - (length_m - RAMP_M)) / RAMP_M).clamp(0.0, 1.0)
}

/// The taut-tether model at this tick's geometry. The tensions are not
/// measured: they are the pair that balances the object's drag at its
/// current velocity (least squares, leaning on a nominal split where the
/// lines are nearly in line and any pair would do). `object_drag`: N/(m/s),
/// plus N/(m/s) per m/s of speed.
pub(crate) fn linearise(
    cfg: &Config,
    object_drag: (f64, f64),
    st: &TeamState,
    f: &Frame,
    params: &mut ModelParams,
) {
    let m = &cfg.mpc;
    let speed = st.object_velocity.horizontal_norm();
    let drag = object_drag.0 + object_drag.1 * speed;
    params.object_damping_n_s_m = drag;
    let vo = f.vec_in(st.object_velocity.x, st.object_velocity.y);
    let need = [drag * vo[0], drag * vo[1]];
    let (s, c) = st.usv.yaw_rad.sin_cos();
    let ax = cfg.usv.tether_attach_x_m;
    let d_b = f.vec_in(
        st.usv.position.x + c * ax - st.object_position.x,
        st.usv.position.y + s * ax - st.object_position.y,
    );
    let taut_b = usv_coupling(cfg, st);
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
            (d, uav_coupling(cfg, st), h)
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
    if let Some(t) = params.tether.as_mut() {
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

/// What the band is linearised about: the last plan and its age in ticks,
/// the stages' end times after now, the ticks' period.
pub(crate) struct BandInputs<'a> {
    pub last: Option<(&'a MpcOutput, usize)>,
    pub times: &'a [f64],
    pub dt: f64,
}

/// Tether band normals and radii per stage, from the last plan (shifted)
/// where there is one, else from the current geometry.
pub(crate) fn linearise_band(
    cfg: &Config,
    st: &TeamState,
    f: &Frame,
    at: &BandInputs,
    normals: &mut [[f64; 2]],
    radii: &mut [f64],
) {
    let Some(uav) = st.uav else { return };
    let n = normals.len();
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
        if let Some((p, age)) = at.last {
            // The last plan's waypoint nearest to this stage's time.
            let t = at.times[k] + (age + 1) as f64 * at.dt;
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
        normals[k] = normal;
        radii[k] = band_radius(cfg, dz);
    }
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
pub(crate) fn band_radius(cfg: &Config, dz: f64) -> f64 {
    let l = cfg.tethers.uav.length_m;
    let dz = dz.clamp(0.0, 0.95 * l);
    (l * l - dz * dz).sqrt()
}
