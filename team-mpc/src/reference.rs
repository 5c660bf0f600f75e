//! The QP's reference for each stage, from the object's path: where the
//! object, the boat (a tether length ahead, heading down the path by line of
//! sight) and the UAV (behind, mid-band) should be.

use config::Config;
use hal::frame::wrap_angle;
use hal::{EnuPoint, EnuVector, TeamState};

use crate::frame::Frame;
use crate::model::{ix, Dims};
use crate::output::ReferencePoint;
use crate::tethers::band_radius;

/// What shapes the reference besides the path.
pub(crate) struct Shaping<'a> {
    pub cfg: &'a Config,
    pub dims: Dims,
    /// The stages' lengths, s.
    pub steps: &'a [f64],
    pub alt_band: (f64, f64),
    pub uav_a1: f64,
}

/// Writes x_{k+1}'s reference for every stage into `out` (`nx` per stage).
pub(crate) fn fill(
    at: &Shaping,
    st: &TeamState,
    reference: &[ReferencePoint],
    f: &Frame,
    out: &mut [f64],
) {
    let cfg = at.cfg;
    let nx = at.dims.nx;
    let l_usv = cfg.tethers.usv.length_m - cfg.usv.tether_attach_x_m;
    let z_mid = st.object_position.z + 0.5 * (at.alt_band.0 + at.alt_band.1);
    let r_uav = band_radius(cfg, z_mid - st.object_position.z);
    // Where the reference stands still, keep the boat's heading (the
    // direction from the object to the boat flips as the boat moves past).
    let mut tangent = [f.c, f.s];
    // Line of sight: the boat heads for a point `los_lookahead_m` down its
    // path from its sideways offset (pure pursuit), and the UAV's station
    // turns with the object's own offset. In the paper's model the boat
    // cannot pull sideways within a horizon, so without this a lateral
    // error never closes.
    let la = cfg.mpc.los_lookahead_m;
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
    // The heading error, continuous along the horizon from the first
    // stage's: wrapped stage by stage it could jump by 2 pi between two
    // stages near +-pi, a turn the linear model would take literally.
    let mut psi = 0.0;
    for k in 0..at.steps.len() {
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
        let yaw_rate = prev_heading.map_or(0.0, |h| wrap_angle(heading - h) / at.steps[k]);
        psi = match prev_heading {
            None => wrap_angle(heading - f.yaw),
            Some(h) => psi + wrap_angle(heading - h),
        };
        prev_heading = Some(heading);
        let base = k * nx;
        let x = &mut out[base..base + nx];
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
        x[ix::PSI] = psi;
        x[ix::UB] = speed;
        x[ix::VB] = 0.0;
        x[ix::RB] = if k == 0 { 0.0 } else { yaw_rate };
        if at.dims.with_uav {
            let pu = f.point_in(EnuPoint::new(
                r.position.x - r_uav * tangent[0],
                r.position.y - r_uav * tangent[1],
                0.0,
            ));
            x[ix::XU] = pu[0];
            x[ix::UU] = vo[0] / at.uav_a1;
            x[ix::YU] = pu[1];
            x[ix::VU] = vo[1] / at.uav_a1;
            x[ix::ZU] = z_mid;
            x[ix::WU] = 0.0;
        }
    }
    // The first step's yaw-rate reference copies the second's.
    if at.steps.len() > 1 {
        out[ix::RB] = out[nx + ix::RB];
    }
}
