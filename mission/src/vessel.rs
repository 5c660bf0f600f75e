//! The vessel's side of the split loop: the USV follows a plan that came over
//! a link (ROS) as a stamped track, with a watchdog that stops the thrusters
//! when the plan or the state goes stale.
//!
//! A track carries poses only, not the MPC's thrust; the feedforward is
//! rebuilt from the boat's model (inertia and damping), and the tow load the
//! model does not see is estimated from the IMU's surge acceleration and the
//! thrust applied (a first-order disturbance observer), with a small surge
//! integral for what is left.

use config::{Config, UsvConfig};
use hal::frame::wrap_angle;
use hal::UsvState;
use hal::{EnuPoint, EnuVector, ThrustCommand, ThrustLimits, Timestamp};
use team_mpc::UsvWaypoint;

use crate::usv_control::{allocate, sample_plan, UsvControlGains, UsvController};

/// One pose of a received track: absolute stamp, position, heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPose {
    pub stamp: Timestamp,
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
}

/// Rebuilds a plan (speeds, yaw rates and model feedforward thrust) from a
/// track, times relative to the first pose. Fewer than two poses: empty.
pub fn plan_from_track(
    track: &[TrackPose],
    usv: &UsvConfig,
    limits: ThrustLimits,
) -> Vec<UsvWaypoint> {
    let Some(first) = track.first() else {
        return Vec::new();
    };
    if track.len() < 2 {
        return Vec::new();
    }
    let [m11, _, m33] = usv.inertia();
    let half = 0.5 * usv.thruster_separation_m;
    let mut out = Vec::with_capacity(track.len());
    let mut prev_surge = 0.0;
    let mut prev_r = 0.0;
    for i in 0..track.len() {
        let (a, b) = if i == 0 {
            (&track[0], &track[1])
        } else {
            (&track[i - 1], &track[i])
        };
        let dt = b.stamp.saturating_since(a.stamp).as_secs_f64().max(1e-3);
        let (vx, vy) = ((b.x_m - a.x_m) / dt, (b.y_m - a.y_m) / dt);
        let p = &track[i];
        let (s, c) = p.yaw_rad.sin_cos();
        let surge = c * vx + s * vy;
        let r = wrap_angle(b.yaw_rad - a.yaw_rad) / dt;
        let (du, dr) = if i == 0 {
            (0.0, 0.0)
        } else {
            ((surge - prev_surge) / dt, (r - prev_r) / dt)
        };
        prev_surge = surge;
        prev_r = r;
        let [d_u, _, d_r] = usv.damping([surge, 0.0, r]);
        let x = m11 * du + d_u * surge;
        let n = m33 * dr + d_r * r;
        out.push(UsvWaypoint {
            t_s: p.stamp.saturating_since(first.stamp).as_secs_f64(),
            position: EnuPoint::new(p.x_m, p.y_m, 0.0),
            yaw_rad: p.yaw_rad,
            velocity: EnuVector::new(vx, vy, 0.0),
            surge_m_s: surge,
            yaw_rate_rad_s: r,
            thrust: allocate(x, n, half, limits),
        });
    }
    out
}

/// Why the thrusters are at zero.
#[derive(Debug, Clone, PartialEq)]
pub enum StopReason {
    NoPlan,
    /// The commander sent an empty plan.
    Stopped,
    PlanStale {
        age_s: f64,
    },
    /// The plan ran out (its last pose is in the past).
    PlanEnded,
    /// No usable state (stale or missing sensors), with the estimator's words.
    State(String),
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StopReason::NoPlan => write!(f, "no reference received yet"),
            StopReason::Stopped => write!(f, "the commander sent stop"),
            StopReason::PlanStale { age_s } => write!(f, "reference is {age_s:.2} s old"),
            StopReason::PlanEnded => write!(f, "reference ran out"),
            StopReason::State(s) => write!(f, "no state: {s}"),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VesselSettings {
    /// A plan older than this stops the thrusters, s.
    pub plan_timeout_s: f64,
    /// Surge integral gain, 1/s^2 (on m11 * error).
    pub surge_integral: f64,
    /// Largest integral force, N.
    pub integral_limit_n: f64,
    /// Time constant of the tow-load observer, s (0: off).
    pub tow_observer_s: f64,
}

impl Default for VesselSettings {
    fn default() -> Self {
        VesselSettings {
            plan_timeout_s: 0.5,
            surge_integral: 0.6,
            integral_limit_n: 250.0,
            tow_observer_s: 1.0,
        }
    }
}

/// The USV's controller with its watchdog.
#[derive(Debug, Clone)]
pub struct Vessel {
    usv_cfg: UsvConfig,
    settings: VesselSettings,
    controller: UsvController,
    limits: ThrustLimits,
    /// (time of the first pose, when it was received, plan)
    plan: Option<(Timestamp, Timestamp, Vec<UsvWaypoint>)>,
    stopped_by_commander: bool,
    /// The plan's thrust came from the planner (not rebuilt from the model).
    planner_thrust: bool,
    integral_n: f64,
    /// Estimated external surge force (the tow), N, negative pulling back.
    tow_n: f64,
    /// Surge force of the last command, N.
    last_x_n: f64,
    last_accel: Option<Timestamp>,
    last_step: Option<Timestamp>,
    stop: Option<StopReason>,
}

/// One control step's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct VesselStep {
    pub thrust: ThrustCommand,
    /// `Some` while stopped.
    pub stopped: Option<StopReason>,
    /// Set when the stop reason changed on this step (for the log).
    pub changed: bool,
}

impl Vessel {
    pub fn new(cfg: &Config, settings: VesselSettings, limits: ThrustLimits) -> Self {
        Vessel {
            usv_cfg: cfg.usv.clone(),
            settings,
            controller: UsvController::new(&cfg.usv, UsvControlGains::default()),
            limits,
            plan: None,
            stopped_by_commander: false,
            planner_thrust: false,
            integral_n: 0.0,
            tow_n: 0.0,
            last_x_n: 0.0,
            last_accel: None,
            last_step: None,
            stop: Some(StopReason::NoPlan),
        }
    }

    /// A new track from the commander, received at `now`. Empty: stop.
    /// `thrust`: the planner's thrust per pose, when it sent one; it replaces
    /// the model feedforward (and the tow observer, which it already covers).
    pub fn set_track(
        &mut self,
        now: Timestamp,
        track: &[TrackPose],
        thrust: Option<&[ThrustCommand]>,
    ) {
        if track.is_empty() {
            self.plan = None;
            self.stopped_by_commander = true;
            return;
        }
        self.stopped_by_commander = false;
        let mut plan = plan_from_track(track, &self.usv_cfg, self.limits);
        self.planner_thrust = false;
        if let Some(th) = thrust.filter(|t| t.len() == plan.len()) {
            for (w, t) in plan.iter_mut().zip(th) {
                w.thrust = ThrustCommand {
                    port_n: self.limits.clamp(t.port_n),
                    starboard_n: self.limits.clamp(t.starboard_n),
                };
            }
            self.planner_thrust = true;
        }
        if plan.is_empty() {
            tracing::warn!(
                poses = track.len(),
                "reference too short to follow; ignored"
            );
            return;
        }
        self.plan = Some((track[0].stamp, now, plan));
    }

    /// Attaches the planner's thrust to the current plan when `stamp` is its
    /// first pose's stamp (the thrust may arrive after the track). `true`
    /// when attached.
    pub fn attach_thrust(&mut self, stamp: Timestamp, thrust: &[ThrustCommand]) -> bool {
        let Some((t0, _, plan)) = self.plan.as_mut() else {
            return false;
        };
        if *t0 != stamp || plan.len() != thrust.len() || self.planner_thrust {
            return false;
        }
        for (w, t) in plan.iter_mut().zip(thrust) {
            w.thrust = ThrustCommand {
                port_n: self.limits.clamp(t.port_n),
                starboard_n: self.limits.clamp(t.starboard_n),
            };
        }
        self.planner_thrust = true;
        true
    }

    /// The tow-load estimate, N (negative: pulling the boat back).
    pub fn tow_estimate_n(&self) -> f64 {
        self.tow_n
    }

    /// A measured surge acceleration (the IMU's body-x specific force), m/s^2,
    /// at surge speed `surge_m_s`: updates the tow-load observer.
    pub fn measure_surge_accel(&mut self, stamp: Timestamp, accel_m_s2: f64, surge_m_s: f64) {
        if !(accel_m_s2.is_finite() && surge_m_s.is_finite()) || self.settings.tow_observer_s <= 0.0
        {
            return;
        }
        let dt = self
            .last_accel
            .map_or(0.0, |t| stamp.saturating_since(t).as_secs_f64().min(0.5));
        self.last_accel = Some(stamp);
        let u = &self.usv_cfg;
        let drag = u.damping([surge_m_s, 0.0, 0.0])[0] * surge_m_s;
        let sample = self.controller.m11() * accel_m_s2 - self.last_x_n + drag;
        let k = (dt / self.settings.tow_observer_s).min(1.0);
        let lim = 2.0 * self.limits.max_forward_n;
        self.tow_n = (self.tow_n + k * (sample - self.tow_n)).clamp(-lim, lim);
    }

    /// One step at `now` on the state (or why there is none).
    pub fn step(&mut self, now: Timestamp, state: Result<UsvState, String>) -> VesselStep {
        let dt = self
            .last_step
            .map_or(0.0, |t| now.saturating_since(t).as_secs_f64().min(0.1));
        self.last_step = Some(now);
        let (thrust, reason) = match self.command(now, dt, state) {
            Ok(t) => (t, None),
            Err(r) => {
                self.integral_n = 0.0;
                (ThrustCommand::ZERO, Some(r))
            }
        };
        self.last_x_n = thrust.port_n + thrust.starboard_n;
        let changed = reason != self.stop
            && !matches!(
                (&reason, &self.stop),
                (
                    Some(StopReason::PlanStale { .. }),
                    Some(StopReason::PlanStale { .. })
                )
            )
            && !matches!(
                (&reason, &self.stop),
                (Some(StopReason::State(_)), Some(StopReason::State(_)))
            );
        self.stop.clone_from(&reason);
        VesselStep {
            thrust,
            stopped: reason,
            changed,
        }
    }

    fn command(
        &mut self,
        now: Timestamp,
        dt: f64,
        state: Result<UsvState, String>,
    ) -> Result<ThrustCommand, StopReason> {
        let st = state.map_err(StopReason::State)?;
        if self.stopped_by_commander {
            return Err(StopReason::Stopped);
        }
        let Some((t0, received, plan)) = &self.plan else {
            return Err(StopReason::NoPlan);
        };
        let age = now.saturating_since(*received).as_secs_f64();
        if age > self.settings.plan_timeout_s {
            return Err(StopReason::PlanStale { age_s: age });
        }
        let t = now.saturating_since(*t0).as_secs_f64();
        if plan
            .last()
            .is_some_and(|l| t > l.t_s + self.settings.plan_timeout_s)
        {
            return Err(StopReason::PlanEnded);
        }
        let Some(sp) = sample_plan(plan, t) else {
            return Err(StopReason::NoPlan);
        };
        let lim = if self.planner_thrust {
            0.0
        } else {
            self.settings.integral_limit_n
        };
        self.integral_n = (self.integral_n
            + self.controller.m11()
                * self.settings.surge_integral
                * (sp.surge_m_s - st.surge_m_s)
                * dt)
            .clamp(-lim, lim);
        let mut sp = sp;
        let tow = if self.planner_thrust { 0.0 } else { self.tow_n };
        let extra = 0.5 * (self.integral_n - tow);
        sp.thrust.port_n += extra;
        sp.thrust.starboard_n += extra;
        Ok(self.controller.command(&sp, &st, self.limits))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> ThrustLimits {
        ThrustLimits {
            max_forward_n: 250.0,
            max_reverse_n: -100.0,
        }
    }

    fn straight_track(t0: f64, n: usize, speed: f64) -> Vec<TrackPose> {
        (0..n)
            .map(|i| {
                let t = t0 + 0.1 * i as f64;
                TrackPose {
                    stamp: Timestamp::from_secs_f64(t),
                    x_m: speed * (t - t0) + 5.0,
                    y_m: 0.0,
                    yaw_rad: 0.0,
                }
            })
            .collect()
    }

    fn state(x: f64, u: f64) -> UsvState {
        UsvState {
            position: EnuPoint::new(x, 0.0, 0.0),
            yaw_rad: 0.0,
            surge_m_s: u,
            sway_m_s: 0.0,
            yaw_rate_rad_s: 0.0,
        }
    }

    #[test]
    fn plan_from_track_recovers_speed_and_forward_thrust() {
        let cfg = Config::default();
        let plan = plan_from_track(&straight_track(100.0, 10, 1.0), &cfg.usv, limits());
        assert_eq!(plan.len(), 10);
        assert!((plan[5].surge_m_s - 1.0).abs() < 1e-9);
        assert!(plan[5].yaw_rate_rad_s.abs() < 1e-12);
        assert!(
            plan[5].thrust.port_n > 0.0
                && (plan[5].thrust.port_n - plan[5].thrust.starboard_n).abs() < 1e-9
        );
        assert!((plan[9].t_s - 0.9).abs() < 1e-9);
    }

    #[test]
    fn watchdog_stops_on_stale_plan_and_empty_track() {
        let cfg = Config::default();
        let mut v = Vessel::new(&cfg, VesselSettings::default(), limits());
        let now = Timestamp::from_secs_f64(100.0);
        let s = v.step(now, Ok(state(5.0, 0.0)));
        assert_eq!(s.stopped, Some(StopReason::NoPlan));
        v.set_track(now, &straight_track(100.0, 30, 1.0), None);
        let s = v.step(Timestamp::from_secs_f64(100.05), Ok(state(5.0, 0.0)));
        assert!(s.stopped.is_none() && s.changed);
        assert!(s.thrust.port_n > 0.0 && s.thrust.starboard_n > 0.0, "{s:?}");
        let s = v.step(Timestamp::from_secs_f64(100.6), Ok(state(5.5, 1.0)));
        assert!(matches!(s.stopped, Some(StopReason::PlanStale { .. })));
        assert_eq!(s.thrust, ThrustCommand::ZERO);
        v.set_track(Timestamp::from_secs_f64(100.7), &[], None);
        let s = v.step(Timestamp::from_secs_f64(100.71), Ok(state(5.5, 1.0)));
        assert_eq!(s.stopped, Some(StopReason::Stopped));
        let s = v.step(Timestamp::from_secs_f64(100.72), Err("IMU stale".into()));
        assert!(matches!(s.stopped, Some(StopReason::State(_))));
    }
}
