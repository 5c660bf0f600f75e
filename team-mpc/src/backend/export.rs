//! The split's optimal-control problems written out for a peer solver
//! (`bench mpc`'s HPIPM harness, `scripts/hpipm_peer.c`, reads exactly this).
//!
//! Shape (text, whitespace-separated, once per part): `NX NU N`, the model
//! index of each of the part's `NU` inputs, the slack prices `l1 l2` (a soft
//! row's slack costs `l1 s + l2 s^2 / 2`), then per stage `k = 0..=N` its row
//! count and per row `len soft idx_0 .. idx_{len-1}` (an index below `NX` is a
//! state of `x_k`, `NX + j` input `j` of `u_k`; stage 0 has no state entries).
//!
//! Values (little-endian `f64`, once per part per tick): `x_0`, then per
//! stage `k < N`: `A_k`, `B_k` (column-major), `c_k`, the diagonal and linear
//! cost of `x_{k+1}`, `R_k` (column-major), `r_k`, `S_k` (`NU x NX`,
//! column-major; the cost `u_k' S_k x_k`), then per stage `k = 0..=N` each
//! row's coefficients and bound (`g' [x_k; u_k] <= h`).

use std::fmt::Write;

use crate::ocp::{OcpQp, OcpSettings};

/// One part's problem: its shape and this tick's values.
#[derive(Debug, Clone, Default)]
pub struct OcpExport {
    pub shape: String,
    pub values: Vec<f64>,
}

/// `qp`'s shape; `inputs` are the model's indices of the part's inputs.
pub fn shape<const NX: usize, const NU: usize>(
    qp: &OcpQp<NX, NU>,
    inputs: &[usize],
    settings: &OcpSettings,
) -> String {
    let mut s = format!("{NX} {NU} {}\n", qp.horizon());
    for i in inputs {
        let _ = write!(s, "{i} ");
    }
    let _ = writeln!(s, "\n{:e} {:e}", settings.slack_l1, settings.slack_l2);
    for rows in &qp.rows {
        let _ = writeln!(s, "{}", rows.len());
        for r in rows {
            let len = usize::from(r.len);
            let _ = write!(s, "{len} {}", u8::from(r.soft));
            for &j in &r.idx[..len] {
                let _ = write!(s, " {j}");
            }
            s.push('\n');
        }
    }
    s
}

/// `qp`'s values this tick, appended to `out`.
pub fn values<const NX: usize, const NU: usize>(qp: &OcpQp<NX, NU>, out: &mut Vec<f64>) {
    out.extend_from_slice(qp.x0.as_slice());
    for k in 0..qp.horizon() {
        let (a, b) = &qp.models[qp.model_of[k]];
        out.extend_from_slice(a.as_slice());
        out.extend_from_slice(b.as_slice());
        out.extend_from_slice(qp.c[k].as_slice());
        out.extend_from_slice(qp.q_diag[k].as_slice());
        out.extend_from_slice(qp.q[k].as_slice());
        out.extend_from_slice(qp.r_mat[k].as_slice());
        out.extend_from_slice(qp.r[k].as_slice());
        out.extend_from_slice(qp.s[k].as_slice());
    }
    for r in qp.rows.iter().flatten() {
        out.extend_from_slice(&r.coef[..usize::from(r.len)]);
        out.push(r.h);
    }
}

#[cfg(test)]
mod tests {
    use crate::backend::split::SplitQp;
    use crate::backend::Limits;
    use crate::horizon::Horizon;
    use crate::model::{Dims, ModelParams};
    use crate::qp::for_config;

    /// The readers (`scripts/hpipm_peer.c`, `scripts/ocp_reference.py`) take
    /// as many values per tick as the shape implies, and stage 0's rows are
    /// on inputs only: a drift in either format breaks them.
    #[test]
    fn a_tick_holds_as_many_values_as_its_shape_says() {
        for model in [
            config::PredictionModel::Paper,
            config::PredictionModel::TautTether,
        ] {
            let mut cfg = config::Config::default();
            cfg.mpc.model = model;
            let params = ModelParams::from_config(&cfg);
            let qp = for_config(&cfg, Dims::new(true), &params, &Horizon::new(&cfg.mpc));
            let limits = Limits::from_config(&cfg.mpc);
            let mut split = SplitQp::new(&qp, &limits).expect("the split sets up");
            let parts = split.export(&qp);
            assert_eq!(parts.len(), 2, "{model:?}: the plane and the altitude");
            for part in parts {
                let tok: Vec<&str> = part.shape.split_whitespace().collect();
                let int = |i: usize| -> usize { tok[i].parse().expect("an integer") };
                let (nx, nu, n) = (int(0), int(1), int(2));
                let price: f64 = tok[3 + nu].parse().expect("the slack's price");
                assert!(price > 0.0);
                let mut at = 3 + nu + 2;
                let mut expected = nx + n * (nx * nx + 2 * nx * nu + 3 * nx + nu * nu + nu);
                for k in 0..=n {
                    let rows = int(at);
                    at += 1;
                    for _ in 0..rows {
                        let len = int(at);
                        let on_state = (at + 2..at + 2 + len).any(|e| int(e) < nx);
                        assert!(k > 0 || !on_state, "stage 0 row on a state");
                        expected += len + 1;
                        at += 2 + len;
                    }
                }
                assert_eq!(at, tok.len(), "{model:?}: the shape is read to its end");
                assert_eq!(part.values.len(), expected, "{model:?}");
            }
        }
    }
}
