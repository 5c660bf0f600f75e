//! Offset-free MPC for the boat: a constant acceleration (surge, sway,
//! yaw; body axes) that the model lacks — the wind's push, the waves'
//! drift, the current's drag, a thruster weaker than its curve — learnt
//! from what the last plan predicted for now against what is measured, and
//! carried by every stage's affine term. The object's own is left out: its
//! prediction error is mostly the coupling's, and learning it destabilised
//! the team when tried.

use config::MpcConfig;
use hal::TeamState;

use crate::model::{ix, DiscreteModel};

#[derive(Debug, Clone)]
pub(crate) struct BoatDisturbance {
    /// m/s^2 (surge, sway) and rad/s^2 (yaw).
    accel: [f64; 3],
    /// What the last plan said the boat's velocities would be now.
    predicted: Option<[f64; 3]>,
    /// Fraction of the prediction error taken per tick (dt / time constant).
    gain: f64,
    max: [f64; 3],
    dt: f64,
}

impl BoatDisturbance {
    pub fn new(m: &MpcConfig) -> Self {
        let tau = m.disturbance_time_constant_s;
        BoatDisturbance {
            accel: [0.0; 3],
            predicted: None,
            gain: if tau > 0.0 {
                (m.dt_s / tau).min(1.0)
            } else {
                0.0
            },
            max: [
                m.disturbance_max_m_s2,
                m.disturbance_max_m_s2,
                m.disturbance_max_yaw_rad_s2,
            ],
            dt: m.dt_s,
        }
    }

    /// Learns from this tick's measured velocities.
    pub fn update(&mut self, st: &TeamState) {
        let Some(pred) = self.predicted.take() else {
            return;
        };
        if self.gain <= 0.0 {
            return;
        }
        let u = &st.usv;
        let meas = [u.surge_m_s, u.sway_m_s, u.yaw_rate_rad_s];
        for i in 0..3 {
            let a = self.accel[i] + self.gain * (meas[i] - pred[i]) / self.dt;
            self.accel[i] = if a.is_finite() {
                a.clamp(-self.max[i], self.max[i])
            } else {
                tracing::warn!("MPC: non-finite boat disturbance, reset");
                0.0
            };
        }
    }

    /// Adds the disturbance to a stage model of length `dt` (its effect on
    /// the velocities; on the positions it is second order in dt).
    pub fn apply(&self, model: &mut DiscreteModel, dt: f64) {
        model.c[ix::UB] += self.accel[0] * dt;
        model.c[ix::VB] += self.accel[1] * dt;
        model.c[ix::RB] += self.accel[2] * dt;
    }

    /// The plan's state at the end of its first stage (the next tick's now).
    pub fn remember(&mut self, x1: &[f64]) {
        self.predicted = Some([x1[ix::UB], x1[ix::VB], x1[ix::RB]]);
    }

    /// No plan to learn from (a fallback tick).
    pub fn forget(&mut self) {
        self.predicted = None;
    }

    pub fn accel(&self) -> [f64; 3] {
        self.accel
    }
}
