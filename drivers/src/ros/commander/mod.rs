//! `commander_node`: the mission and the MPC at 10 Hz. In: the vessel's
//! odometry and the object's fixes over ROS; in team mode the UAV over
//! MAVLink. Out: the USV's plan, the UAV's setpoints, the object's
//! reference, the UAV's state, events and RViz markers; with `~out`, the
//! run's record. Nothing moves before `tether_team/start` (or
//! `~autostart`); at the mission's end the team stops, the summary is
//! written and the node exits 0.

mod field_log;
mod io;
mod params;
mod uav;

use std::time::Duration;

use estimation::ObjectEstimator;
use hal::{Clock, ObjectTracker as _, Timestamp, Uav as _, UavState};
use hal::{TeamState, UsvState};
use mission::{Commander, CommanderReport, Event, Mode, Reference};

use self::field_log::{FieldRecord, Tick};
use self::io::{Inputs, Outputs, Request};
use self::params::Params;
use super::convert::{self, Odom, TeamPicture};
use super::inbox::InboxTracker;
use super::msgs::geometry_msgs;
use super::node::{self, MasterWatch, NodeError, WallClock};
use super::recording::RosRecord;
use crate::mavlink::MavlinkUav;
use mission::vessel::TrackPose;

pub fn main() -> Result<(), NodeError> {
    node::run_node("commander_node", run)
}

fn run() -> Result<(), NodeError> {
    let p = Params::load()?;
    let watch = MasterWatch::start();
    let rec = match &p.out {
        Some(dir) => Some(RosRecord::create(
            dir,
            RECORD_FILE,
            "commander_node",
            metadata(&p),
        )?),
        None => None,
    };
    let result = (|| {
        let outputs = Outputs::advertise(rec.as_ref())?;
        let inputs = Inputs::subscribe(&p, rec.as_ref())?;
        let uav = match p.mode {
            Mode::Team => Some(uav::connect(&p, rec.as_ref())?),
            Mode::UsvOnly => None,
        };
        CommanderNode::new(p.clone(), inputs, outputs, uav, watch).run()
    })();
    if let Some(r) = rec {
        r.finish();
    }
    result
}

/// Every message the commander heard and said, and the MAVLink link's
/// bytes both ways (`~out`, beside `run.mcap`).
pub const RECORD_FILE: &str = "commander_node.mcap";

fn metadata(p: &Params) -> std::collections::BTreeMap<String, String> {
    std::collections::BTreeMap::from([
        ("config".to_owned(), p.cfg.to_toml()),
        ("mission".to_owned(), p.mission.name.clone()),
        ("mode".to_owned(), p.mode.name().to_owned()),
    ])
}

/// Whether the loop goes on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Flow {
    Go,
    Done,
}

struct CommanderNode {
    p: Params,
    inputs: Inputs,
    out: Outputs,
    tracker: InboxTracker,
    uav: Option<MavlinkUav>,
    origin_source: String,
    object: ObjectEstimator,
    commander: Option<Commander>,
    record: Option<FieldRecord>,
    watch: MasterWatch,
    path_line: Vec<geometry_msgs::Point>,
    last_marker: Timestamp,
    last_state: TeamState,
    /// A fresh state has been seen: the mission's clock runs.
    had_state: bool,
    waiting_logged: bool,
}

impl CommanderNode {
    fn new(
        p: Params,
        inputs: Inputs,
        out: Outputs,
        uav: Option<uav::Connected>,
        watch: MasterWatch,
    ) -> CommanderNode {
        let (uav, origin_source) = match uav {
            Some(c) => (Some(c.uav), c.origin_source),
            None => (None, String::new()),
        };
        CommanderNode {
            tracker: inputs.tracker(),
            object: ObjectEstimator::from_config(&p.object),
            path_line: path_points(&reference(&p)),
            p,
            inputs,
            out,
            uav,
            origin_source,
            commander: None,
            record: None,
            watch,
            last_marker: Timestamp::ZERO,
            last_state: TeamState::default(),
            had_state: false,
            waiting_logged: false,
        }
    }

    fn run(mut self) -> Result<(), NodeError> {
        tracing::info!(
            mission = %self.p.mission.name,
            mode = self.p.mode.name(),
            autostart = self.p.autostart,
            "commander ready; call {} to start",
            super::topics::START_SERVICE
        );
        let mut rate = crate::clock::Ticker::new(std::time::Duration::from_millis(10));
        while node::running() {
            rate.sleep();
            if let Some(why) = self.watch.restarted() {
                self.end(WallClock.now(), "the ROS master restarted");
                return Err(NodeError::MasterRestarted(why));
            }
            if self.cycle(WallClock.now())? == Flow::Done {
                return Ok(());
            }
        }
        self.end(WallClock.now(), "shutting down");
        tracing::info!(
            refused = self.inputs.rejects.count(),
            "commander_node shutting down"
        );
        Ok(())
    }

    fn cycle(&mut self, now: Timestamp) -> Result<Flow, NodeError> {
        while let Ok(Some(f)) = self.tracker.poll_fix() {
            self.object.fix(&f);
            if let Some(r) = self.record.as_mut() {
                r.object_fix(&f);
            }
        }
        match self.inputs.take_request() {
            Request::Start if self.commander.is_none() => self.start(now)?,
            Request::Stop if self.commander.is_some() => {
                self.end(now, "stopped by request");
                return Ok(Flow::Done);
            }
            _ => {}
        }
        let Some(c) = self.commander.as_mut() else {
            return Ok(Flow::Go);
        };
        let fresh = team_state(now, self.inputs.odom(), self.object.at(now), &self.p);
        if let (Err(why), false) = (&fresh, self.had_state) {
            // Before the first state the mission has not begun (as in
            // process): its clock starts with the first fresh state.
            if !self.waiting_logged {
                tracing::info!(reason = %why, "waiting for a first state");
                self.waiting_logged = true;
            }
            return Ok(Flow::Go);
        }
        self.had_state = true;
        let report = match &fresh {
            Ok(s) => c.tick(now, s, self.uav.as_mut()),
            Err(why) => c.stop_tick(now, why, self.uav.as_mut()),
        };
        if let Ok(s) = fresh {
            self.last_state = s;
        }
        self.after_tick(now, &report, fresh.is_err());
        if report.done {
            self.end(now, "mission finished");
            return Ok(Flow::Done);
        }
        Ok(Flow::Go)
    }

    fn start(&mut self, now: Timestamp) -> Result<(), NodeError> {
        let c = Commander::new(&self.p.cfg, self.p.mode, reference(&self.p))
            .map_err(|e| NodeError::Other(format!("cannot start the mission: {e}")))?;
        self.commander = Some(c);
        self.inputs.set_running(true);
        if let Some(dir) = &self.p.out {
            self.record = Some(FieldRecord::create(
                dir.clone(),
                &self.p.mission.name,
                self.p.mode,
                self.p.cfg.mpc.dt_s,
                reference(&self.p).duration_s(),
            )?);
        }
        self.event(0.0, now, "MissionStarted".into());
        Ok(())
    }

    fn event(&mut self, t_s: f64, now: Timestamp, text: String) {
        if let Some(r) = self.record.as_mut() {
            r.event(t_s, now, &text);
        }
        self.out.event(text);
    }

    /// Publishes and records what the tick did.
    fn after_tick(&mut self, now: Timestamp, report: &CommanderReport, stopped: bool) {
        for e in &report.events {
            if let Some(r) = self.record.as_mut() {
                match e {
                    Event::DegradedToUsvOnly(_) => r.degraded = true,
                    Event::Stopped(_) => r.stops += 1,
                    _ => {}
                }
            }
            if matches!(e, Event::Stopped(_)) {
                self.out.send_stop(now, &self.p.world_frame);
            }
            self.event(report.mission_time_s, now, format!("{e:?}"));
        }
        let team = self
            .commander
            .as_ref()
            .is_some_and(|c| c.mode() == Mode::Team);
        let uav_state = self
            .uav
            .as_mut()
            .filter(|_| team)
            .and_then(|u| u.state().ok());
        self.publish(now, report, stopped, uav_state.as_ref());
        let plan = self
            .commander
            .as_ref()
            .and_then(|c| c.plan())
            .map(|(_, p)| p);
        if let Some(r) = self.record.as_mut() {
            r.tick(&Tick {
                now,
                report,
                state: &self.last_state,
                stopped,
                plan,
                uav: uav_state.as_ref(),
            });
        }
    }

    fn publish(
        &mut self,
        now: Timestamp,
        report: &CommanderReport,
        stopped: bool,
        uav: Option<&UavState>,
    ) {
        let frame = &self.p.world_frame;
        if report.mpc_ran && !stopped {
            if let Some((at, plan)) = self.commander.as_ref().and_then(|c| c.usv_plan()) {
                publish_plan(&self.out, at, &report.state.usv, plan, frame);
            }
            let r = report.reference;
            let _ = self.out.reference.send(convert::pose_stamped(
                now,
                r.position,
                r.heading_rad,
                frame,
            ));
            let d = report.state.object_position.horizontal_distance(r.position);
            let _ = self.out.distance.send(convert::float64(d));
        }
        if let Some(sp) = report.uav_setpoint {
            let _ = self.out.uav_setpoint.send(convert::pose_stamped(
                now,
                sp.position,
                sp.yaw_rad.unwrap_or(0.0),
                frame,
            ));
            if let Some(u) = uav {
                let _ = self.out.uav_odom.send(convert::uav_odometry(
                    u.stamp, u.position, u.velocity, u.yaw_rad, frame,
                ));
            }
        }
        if now.saturating_since(self.last_marker) >= Duration::from_millis(500) {
            self.last_marker = now;
            let s = &self.last_state;
            let picture = TeamPicture {
                usv: s.usv.position,
                object: s.object_position,
                uav: uav.map(|u| u.position),
            };
            let _ = self
                .out
                .markers
                .send(convert::markers(now, frame, &self.path_line, &picture));
        }
    }

    /// Stops the team (the vessel's thrust to 0, the UAV holding) and
    /// writes the record.
    fn end(&mut self, now: Timestamp, why: &str) {
        if self.commander.take().is_none() {
            return;
        }
        self.inputs.set_running(false);
        self.out.send_stop(now, &self.p.world_frame);
        if let Some(u) = self.uav.as_mut() {
            if let Err(e) = u.hold() {
                tracing::warn!(error = %e, "UAV hold not sent");
            }
        }
        tracing::info!(reason = why, "the team stops: USV thrust 0, UAV holding");
        self.event(0.0, now, format!("TeamStopped({why})"));
        let link = self
            .uav
            .as_ref()
            .map(|u| link_summary(u, &self.origin_source));
        if let Some(r) = self.record.take() {
            if let Err(e) = r.finish(link) {
                tracing::error!(error = %e, "the run's record is incomplete");
            }
        }
    }
}

fn reference(p: &Params) -> Reference {
    Reference {
        path: p.mission.path.clone(),
        speed_m_s: p.mission.speed_m_s,
    }
}

/// The boat's plan: its thrust first (the vessel pairs it with the path by
/// stamp), then the path from where the boat is now.
fn publish_plan(
    out: &Outputs,
    at: Timestamp,
    usv: &UsvState,
    plan: &[team_mpc::UsvWaypoint],
    frame: &str,
) {
    let points: Vec<TrackPose> = std::iter::once(TrackPose {
        stamp: at,
        x_m: usv.position.x,
        y_m: usv.position.y,
        yaw_rad: usv.yaw_rad,
    })
    .chain(plan.iter().map(|w| TrackPose {
        stamp: at.saturating_add(Duration::from_secs_f64(w.t_s.max(0.0))),
        x_m: w.position.x,
        y_m: w.position.y,
        yaw_rad: w.yaw_rad,
    }))
    .collect();
    let first = plan.first().map_or(hal::ThrustCommand::ZERO, |w| w.thrust);
    let thrust: Vec<(f64, hal::ThrustCommand)> = std::iter::once((0.0, first))
        .chain(plan.iter().map(|w| (w.t_s.max(0.0), w.thrust)))
        .collect();
    if let Err(e) = out
        .thrust
        .send(convert::thrust_plan_msg(at, &thrust, frame))
    {
        tracing::warn!(error = %e, "thrust plan not sent");
    }
    if let Err(e) = out.plan.send(convert::path_msg(at, &points, frame)) {
        tracing::warn!(error = %e, "plan not sent");
    }
}

fn link_summary(u: &MavlinkUav, origin: &str) -> record::UavLinkSummary {
    let s = u.stats();
    record::UavLinkSummary {
        url: u.url().to_string(),
        setpoints_sent: s.setpoints_sent,
        heartbeats_heard: s.heartbeats,
        commands_acknowledged: s.commands_acknowledged,
        commands_refused: s.commands_refused,
        commands_unanswered: s.commands_failed,
        signing_rejects: s.rx.unsigned_rejected + s.rx.bad_signature,
        garbage: s.rx.garbage,
        foreign: s.stray_datagrams + s.foreign_messages,
        offboard_s: s.offboard_s,
        origin: origin.to_owned(),
        bytes_sent: s.bytes_sent,
        bytes_received: s.bytes_received,
        round_trip_s: s.round_trip_s,
        positions_on_arrival: s.positions_on_arrival,
        reboots: s.reboots,
        origin_changes: s.origin_changes,
    }
}

/// The team's state from the vessel's odometry and the object's estimate,
/// or why there is none (inputs missing or stale).
fn team_state(
    now: Timestamp,
    odom: Option<Odom>,
    object: Option<(hal::EnuPoint, hal::EnuVector, f64)>,
    p: &Params,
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

/// The path as a polyline for RViz: sampled once, it does not change.
fn path_points(reference: &Reference) -> Vec<geometry_msgs::Point> {
    let n = 200;
    let dur = reference.duration_s();
    (0..=n)
        .map(|i| convert::ros_point(reference.at(dur * f64::from(i) / f64::from(n)).position))
        .collect()
}
