//! The horizon's stages: how long each is, when it ends, which model it
//! uses, what its cost weighs, whether it carries the velocity bounds, and
//! where its warm start comes from.

use config::MpcConfig;

#[derive(Debug, Clone)]
pub(crate) struct Horizon {
    /// The control period (the first stage's length), s.
    pub dt: f64,
    /// Each stage's length, s, and the time at its end after the tick.
    pub steps: Vec<f64>,
    pub times: Vec<f64>,
    /// Per stage: 0 fine, 1 coarse.
    pub model_of: Vec<usize>,
    pub stage_weight: Vec<f64>,
    /// Per stage: whether x_{k+1} carries the velocity bounds.
    pub bounded: Vec<bool>,
    pub warm_source: Vec<usize>,
}

impl Horizon {
    pub fn new(m: &MpcConfig) -> Self {
        let n = m.horizon;
        let dt = m.dt_s;
        let steps: Vec<f64> = (0..n)
            .map(|k| if k < m.fine_steps { dt } else { m.coarse_dt_s })
            .collect();
        let times = steps
            .iter()
            .scan(0.0, |t, h| {
                *t += h;
                Some(*t)
            })
            .collect();
        let every = m.state_bounds_every.max(1);
        Horizon {
            dt,
            times,
            model_of: (0..n).map(|k| usize::from(k >= m.fine_steps)).collect(),
            stage_weight: (0..n).map(|k| stage_weight(m, &steps, k)).collect(),
            bounded: (0..n)
                .map(|k| k % every == every - 1 || k + 1 == n)
                .collect(),
            warm_source: warm_sources(&steps, dt),
            steps,
        }
    }

    pub fn len(&self) -> usize {
        self.steps.len()
    }
}

/// Stage cost weight: proportional to the time the stage covers, times the
/// terminal factor at the end.
fn stage_weight(m: &MpcConfig, steps: &[f64], k: usize) -> f64 {
    let t = steps[k] / m.dt_s;
    if k + 1 == steps.len() {
        t * m.terminal_factor
    } else {
        t
    }
}

/// For each stage, the previous tick's stage that covers its start one
/// tick later (ticks are `dt` apart): the warm start's source.
fn warm_sources(steps: &[f64], dt: f64) -> Vec<usize> {
    let starts: Vec<f64> = steps
        .iter()
        .scan(0.0, |t, h| {
            let s = *t;
            *t += h;
            Some(s)
        })
        .collect();
    let last = steps.len().saturating_sub(1);
    starts
        .iter()
        .map(|&s| {
            starts
                .iter()
                .rposition(|&j| j <= s + dt + 1e-9)
                .unwrap_or(last)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::warm_sources;

    /// 10 x 0.1 s then 0.2 s stages, ticks 0.1 s apart: a fine stage starts
    /// from the next one, a coarse stage from itself (half of it is left).
    #[test]
    fn warm_sources_follow_the_stage_lengths() {
        let steps: Vec<f64> = (0..14).map(|k| if k < 10 { 0.1 } else { 0.2 }).collect();
        let want: Vec<usize> = (0..14).map(|k| if k < 10 { k + 1 } else { k }).collect();
        assert_eq!(warm_sources(&steps, 0.1), want);
        // Uniform: one on, the last repeated.
        let src = warm_sources(&[0.1; 5], 0.1);
        assert_eq!(src, vec![1, 2, 3, 4, 4]);
    }
}
