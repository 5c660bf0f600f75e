//! What the MPC commands when its solver gives nothing usable: the last
//! plan shifted by the ticks since it was made, or with none left, thrust
//! zero and the UAV holding where it is.

use hal::{EnuVector, TeamState, ThrustCommand};

use crate::output::{FallbackKind, MpcOutput, MpcStatus, UavWaypoint, UsvWaypoint};

/// The last usable plan and how many ticks old it is.
#[derive(Debug, Clone, Default)]
pub(crate) struct PlanMemory {
    prev: Option<MpcOutput>,
    age: usize,
}

impl PlanMemory {
    /// A fresh plan: remembered without allocating once one has been.
    pub fn remember(&mut self, out: &MpcOutput) {
        match &mut self.prev {
            Some(p) => p.clone_from(out),
            None => self.prev = Some(out.clone()),
        }
        self.age = 0;
    }

    /// The last plan and the ticks since (for linearising about it).
    pub fn last(&self) -> Option<(&MpcOutput, usize)> {
        self.prev.as_ref().map(|p| (p, self.age))
    }

    /// One more tick without a plan: the last one, with what is now past
    /// dropped and the rest re-timed from now; `None` once it has run out.
    pub fn shifted(&mut self, dt: f64) -> Option<MpcOutput> {
        self.age += 1;
        let elapsed = self.age as f64 * dt;
        let p = self.prev.as_ref()?;
        if !p.usv_trajectory.iter().any(|w| w.t_s > elapsed + 1e-9) {
            return None;
        }
        let mut o = p.clone();
        let gone = o
            .usv_trajectory
            .iter()
            .take_while(|w| w.t_s <= elapsed + 1e-9)
            .count();
        o.usv_trajectory.drain(..gone);
        o.uav_trajectory.drain(..gone.min(o.uav_trajectory.len()));
        o.object_prediction
            .drain(..gone.min(o.object_prediction.len()));
        for w in &mut o.usv_trajectory {
            w.t_s -= elapsed;
        }
        for w in &mut o.uav_trajectory {
            w.t_s -= elapsed;
        }
        o.thrust = o
            .usv_trajectory
            .first()
            .map_or(ThrustCommand::ZERO, |w| w.thrust);
        o.uav_acceleration = o
            .uav_trajectory
            .first()
            .map_or(EnuVector::zero(), |w| w.acceleration);
        o.status = MpcStatus::Fallback(FallbackKind::ShiftedPlan);
        Some(o)
    }

    pub fn age(&self) -> usize {
        self.age
    }
}

pub(crate) fn empty_output(n: usize, with_uav: bool) -> MpcOutput {
    MpcOutput {
        thrust: ThrustCommand::ZERO,
        uav_acceleration: EnuVector::zero(),
        usv_trajectory: Vec::with_capacity(n),
        uav_trajectory: Vec::with_capacity(if with_uav { n } else { 0 }),
        object_prediction: Vec::with_capacity(n),
        status: MpcStatus::Fallback(FallbackKind::Safe),
        solver_status: "Unsolved",
        iterations: 0,
        solve_time_us: 0.0,
        max_slack: 0.0,
    }
}

/// Thrust zero; the USV and the UAV "trajectories" stay where they are.
pub(crate) fn safe_output(st: &TeamState, n: usize, dt: f64) -> MpcOutput {
    let mut o = empty_output(n, st.uav.is_some());
    for k in 0..n {
        let t_s = (k + 1) as f64 * dt;
        o.usv_trajectory.push(UsvWaypoint {
            t_s,
            position: st.usv.position,
            yaw_rad: st.usv.yaw_rad,
            velocity: EnuVector::zero(),
            surge_m_s: 0.0,
            yaw_rate_rad_s: 0.0,
            thrust: ThrustCommand::ZERO,
        });
        o.object_prediction.push(st.object_position);
        if let Some(u) = st.uav {
            o.uav_trajectory.push(UavWaypoint {
                t_s,
                position: u.position,
                velocity: EnuVector::zero(),
                acceleration: EnuVector::zero(),
            });
        }
    }
    o.status = MpcStatus::Fallback(FallbackKind::Safe);
    o.solver_status = "None";
    o
}
