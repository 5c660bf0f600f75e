//! A mission's faults put into the simulated world (and the loop's plan
//! link) at their times. The responses are not here: they belong to the
//! estimators and the team loop, which see only what a real boat would.

use hal::EnuVector;
use mission::{Fault, FaultKind, ImuFailure, Side, TeamLoop};
use sim_backend::{ImuFault, SensorId, Thruster, World};

#[derive(Debug)]
pub struct FaultInjector {
    faults: Vec<(Fault, bool)>,
    /// The world has no UAV of ours (a real one in the loop): UAV faults skipped.
    external_uav: bool,
}

/// A fault that began or ended.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultChange {
    pub name: &'static str,
    pub started: bool,
}

impl FaultInjector {
    pub fn new(faults: &[Fault], external_uav: bool) -> Self {
        FaultInjector {
            faults: faults.iter().map(|f| (*f, false)).collect(),
            external_uav,
        }
    }

    /// Applies what is due at sim time `t_s`. `team`: the in-process loop,
    /// whose plan link a `link_delay` slows (over ROS the link is real and
    /// that fault is skipped).
    pub fn apply(
        &mut self,
        t_s: f64,
        w: &mut World,
        mut team: Option<&mut TeamLoop>,
    ) -> Vec<FaultChange> {
        let mut out = Vec::new();
        for (f, on) in &mut self.faults {
            let now = f.active(t_s);
            let uav_fault = matches!(
                f.kind,
                FaultKind::UavLost(_) | FaultKind::UavGnssLost | FaultKind::TetherSlack { .. }
            );
            if uav_fault && self.external_uav {
                if now && !*on {
                    tracing::warn!(fault = f.kind.name(), "needs the simulated UAV: skipped");
                    *on = true;
                }
                continue;
            }
            if now == *on {
                if now {
                    if let FaultKind::TetherSlack { force_n } = f.kind {
                        w.set_uav_push(push_towards_object(w, force_n));
                    }
                }
                continue;
            }
            *on = now;
            out.push(FaultChange {
                name: f.kind.name(),
                started: now,
            });
            match f.kind {
                FaultKind::UavLost(loss) => {
                    let (up, down) = if now { loss.ways_up() } else { (true, true) };
                    w.set_uav_link_ways(up, down);
                }
                FaultKind::UavGnssLost => w.set_uav_gnss(!now),
                FaultKind::GnssDropout => w.set_sensor_enabled(SensorId::Gnss, !now),
                FaultKind::TrackerDropout => w.set_sensor_enabled(SensorId::Tracker, !now),
                FaultKind::ImuInvalid(kind) => w.set_imu_fault(now.then_some(match kind {
                    ImuFailure::NotANumber => ImuFault::NotANumber,
                    ImuFailure::Frozen => ImuFault::Frozen,
                })),
                FaultKind::ThrusterFailure(side) => w.set_thruster_failed(
                    match side {
                        Side::Port => Thruster::Port,
                        Side::Starboard => Thruster::Starboard,
                    },
                    now,
                ),
                FaultKind::LinkDelay { delay_s } => match team.as_deref_mut() {
                    Some(team) => team.set_plan_delay(if now {
                        core::time::Duration::from_secs_f64(delay_s)
                    } else {
                        core::time::Duration::ZERO
                    }),
                    None => tracing::warn!("link_delay needs the in-process plan link: skipped"),
                },
                FaultKind::TetherSlack { force_n } => w.set_uav_push(if now {
                    push_towards_object(w, force_n)
                } else {
                    EnuVector::zero()
                }),
                FaultKind::Gust { wind_m_s } => w.set_gust(if now { wind_m_s } else { [0.0; 2] }),
            }
        }
        out
    }
}

/// Horizontal, from the UAV towards the object: inside the band, tether slack.
fn push_towards_object(w: &World, force_n: f64) -> EnuVector {
    let d = w.object_position() - w.uav_position();
    let n = d.x.hypot(d.y);
    if n < 1e-6 {
        return EnuVector::zero();
    }
    EnuVector::new(force_n * d.x / n, force_n * d.y / n, 0.0)
}
