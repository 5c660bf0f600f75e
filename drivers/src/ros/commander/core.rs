//! The commander without its transport: the object's fixes, start and
//! stop, the vessel's odometry and the UAV in; the tick's report, its
//! events and the end of the team out. What `commander_node` and `replay`
//! both run.

use config::Config;
use estimation::{ObjectEstimator, ObjectEstimatorConfig};
use hal::{TeamState, Timestamp, Uav, UavState};
use mission::{Commander, CommanderReport, Event, Mode, Reference};
use serde::{Deserialize, Serialize};

use crate::ros::convert::Odom;

/// What start and stop asked for, taken once by the control loop.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub enum Request {
    #[default]
    None,
    Start,
    Stop,
}

impl Request {
    /// Its name in the record; `None` for no request.
    pub fn name(self) -> Option<&'static str> {
        match self {
            Request::None => None,
            Request::Start => Some("start"),
            Request::Stop => Some("stop"),
        }
    }

    pub fn from_name(name: &str) -> Request {
        match name {
            "start" => Request::Start,
            "stop" => Request::Stop,
            _ => Request::None,
        }
    }
}

/// The node's parameters the core runs on (recorded as metadata `core`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoreParams {
    pub mode: String,
    /// The vessel's odometry older than this stops the team, s.
    pub odom_timeout_s: f64,
    /// The object's estimate older than this stops the team, s.
    pub object_timeout_s: f64,
    pub object_accel_noise_m2_s3: f64,
    pub object_accel_noise_with_velocity_m2_s3: f64,
    pub object_default_std_m: f64,
    pub object_latency_s: f64,
}

impl CoreParams {
    pub fn object(&self) -> ObjectEstimatorConfig {
        ObjectEstimatorConfig {
            accel_noise_position_only_m2_s3: self.object_accel_noise_m2_s3,
            accel_noise_with_velocity_m2_s3: self.object_accel_noise_with_velocity_m2_s3,
            default_std_m: self.object_default_std_m,
            latency_s: self.object_latency_s,
        }
    }
}

/// What the core says happened, in order; the node publishes each.
#[derive(Debug, Clone, PartialEq)]
pub enum CoreEvent {
    Started,
    Mission(Event),
    TeamStopped(String),
}

impl CoreEvent {
    /// The text on `tether_team/events` and in the run's record.
    pub fn text(&self) -> String {
        match self {
            CoreEvent::Started => "MissionStarted".into(),
            CoreEvent::Mission(e) => format!("{e:?}"),
            CoreEvent::TeamStopped(why) => format!("TeamStopped({why})"),
        }
    }
}

/// One tick's outcome.
#[derive(Debug, Clone)]
pub struct TickOut {
    pub report: CommanderReport,
    /// The tick ran without a state (`stop_tick`).
    pub stopped: bool,
    /// The UAV's state after the tick, in team mode.
    pub uav: Option<UavState>,
}

/// What one cycle did.
#[derive(Debug, Clone, Default)]
pub struct Step {
    /// (mission time s, event), in order.
    pub events: Vec<(f64, CoreEvent)>,
    pub started: bool,
    pub tick: Option<TickOut>,
    /// The team stopped in this cycle (and why): the node ends.
    pub ended: Option<String>,
}

#[derive(Debug)]
pub struct CommanderCore {
    cfg: Config,
    mode: Mode,
    reference: Reference,
    params: CoreParams,
    object: ObjectEstimator,
    commander: Option<Commander>,
    last_state: TeamState,
    /// A fresh state has been seen: the mission's clock runs.
    had_state: bool,
    waiting_logged: bool,
}

impl CommanderCore {
    pub fn new(cfg: Config, reference: Reference, params: CoreParams) -> Result<Self, String> {
        let mode = Mode::from_name(&params.mode)
            .ok_or_else(|| format!("mode '{}': expected usv-only or team", params.mode))?;
        Ok(CommanderCore {
            object: ObjectEstimator::from_config(&params.object()),
            cfg,
            mode,
            reference,
            params,
            commander: None,
            last_state: TeamState::default(),
            had_state: false,
            waiting_logged: false,
        })
    }

    pub fn fix(&mut self, f: &hal::ObjectFix) {
        self.object.fix(f);
    }

    pub fn commander(&self) -> Option<&Commander> {
        self.commander.as_ref()
    }

    pub fn running(&self) -> bool {
        self.commander.is_some()
    }

    pub fn last_state(&self) -> &TeamState {
        &self.last_state
    }

    /// One cycle at `now` on what the node read.
    pub fn cycle<U: Uav>(
        &mut self,
        now: Timestamp,
        request: Request,
        odom: Option<Odom>,
        mut uav: Option<&mut U>,
    ) -> Result<Step, String> {
        let mut step = Step::default();
        match request {
            Request::Start if self.commander.is_none() => self.start(&mut step)?,
            Request::Stop if self.commander.is_some() => {
                self.end_into(&mut step, "stopped by request", uav);
                return Ok(step);
            }
            _ => {}
        }
        let Some(c) = self.commander.as_mut() else {
            return Ok(step);
        };
        let fresh = team_state(now, odom, self.object.at(now), &self.params);
        if let (Err(why), false) = (&fresh, self.had_state) {
            // Before the first state the mission has not begun (as in
            // process): its clock starts with the first fresh state.
            if !self.waiting_logged {
                tracing::info!(reason = %why, "waiting for a first state");
                self.waiting_logged = true;
            }
            return Ok(step);
        }
        self.had_state = true;
        let report = match &fresh {
            Ok(s) => c.tick(now, s, uav.as_deref_mut()),
            Err(why) => c.stop_tick(now, why, uav.as_deref_mut()),
        };
        if let Ok(s) = fresh {
            self.last_state = s;
        }
        let t = report.mission_time_s;
        step.events.extend(
            report
                .events
                .iter()
                .map(|e| (t, CoreEvent::Mission(e.clone()))),
        );
        let state = match (c.mode(), uav.as_deref_mut()) {
            (Mode::Team, Some(u)) => u.state().ok(),
            _ => None,
        };
        let done = report.done;
        step.tick = Some(TickOut {
            report,
            stopped: fresh.is_err(),
            uav: state,
        });
        if done {
            self.end_into(&mut step, "mission finished", uav);
        }
        Ok(step)
    }

    fn start(&mut self, step: &mut Step) -> Result<(), String> {
        let c = Commander::new(&self.cfg, self.mode, self.reference.clone())
            .map_err(|e| format!("cannot start the mission: {e}"))?;
        self.commander = Some(c);
        step.started = true;
        step.events.push((0.0, CoreEvent::Started));
        Ok(())
    }

    /// Stops the team (the UAV told to hold; the node stops the vessel):
    /// the stop's events, or none when the team was not running.
    pub fn end<U: Uav>(&mut self, why: &str, uav: Option<&mut U>) -> Option<Step> {
        let mut step = Step::default();
        self.end_into(&mut step, why, uav);
        step.ended.is_some().then_some(step)
    }

    fn end_into<U: Uav>(&mut self, step: &mut Step, why: &str, uav: Option<&mut U>) {
        if self.commander.take().is_none() {
            return;
        }
        if let Some(u) = uav {
            if let Err(e) = u.hold() {
                tracing::warn!(error = %e, "UAV hold not sent");
            }
        }
        tracing::info!(reason = why, "the team stops: USV thrust 0, UAV holding");
        step.events
            .push((0.0, CoreEvent::TeamStopped(why.to_owned())));
        step.ended = Some(why.to_owned());
    }
}

/// The team's state from the vessel's odometry and the object's estimate,
/// or why there is none (inputs missing or stale).
fn team_state(
    now: Timestamp,
    odom: Option<Odom>,
    object: Option<(hal::EnuPoint, hal::EnuVector, f64)>,
    p: &CoreParams,
) -> Result<TeamState, String> {
    let o = odom.ok_or("no USV odometry yet")?;
    let age = now.saturating_since(o.stamp).as_secs_f64();
    if age > p.odom_timeout_s {
        return Err(format!(
            "USV odometry {age:.2} s old (is usv_node running?)"
        ));
    }
    let (position, velocity, age) = object.ok_or("no object position yet")?;
    if age > p.object_timeout_s {
        return Err(format!("object position {age:.2} s old"));
    }
    Ok(TeamState {
        object_position: position,
        object_velocity: velocity,
        usv: o.usv,
        uav: None,
        uav_line_m: None,
    })
}
