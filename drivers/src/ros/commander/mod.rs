//! `commander_node`: the mission and the MPC at 10 Hz. In: the vessel's
//! odometry and the object's fixes over ROS; in team mode the UAV over
//! MAVLink. Out: the USV's plan, the UAV's setpoints, the object's
//! reference, the UAV's state, events and RViz markers; with `~out`, the
//! run's record. Nothing moves before `tether_team/start` (or
//! `~autostart`); at the mission's end the team stops, the summary is
//! written and the node exits 0.

pub mod core;
pub mod field_log;
mod io;
pub mod params;
pub mod record;
pub mod recorded_uav;
mod uav;

use std::time::Duration;

use hal::{Clock, ObjectTracker as _, Timestamp, UavState, UsvState};
use mission::{CommanderReport, Event, Mode, Reference};

use self::core::{CommanderCore, CoreEvent, Step};
use self::field_log::FieldRecord;
use self::io::{Inputs, Outputs};
use self::params::Params;
use self::record::{CoreItem, CoreLog};
use self::recorded_uav::RecordedUav;
use super::convert::{self, Odom, TeamPicture};
use super::inbox::InboxTracker;
use super::msgs::{geometry_msgs, nav_msgs, trajectory_msgs};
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
            record::NODE,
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
        CommanderNode::new(p.clone(), inputs, outputs, uav, (watch, rec.as_ref()))?.run()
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
        ("world_frame".to_owned(), p.world_frame.clone()),
        (
            "core".to_owned(),
            serde_json::to_string(&p.core).unwrap_or_default(),
        ),
        (
            "mission_toml".to_owned(),
            p.mission_toml.clone().unwrap_or_default(),
        ),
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
    core: CommanderCore,
    log: CoreLog,
    /// The odometry last recorded into `log`.
    logged_odom: Option<Odom>,
    record: Option<FieldRecord>,
    watch: MasterWatch,
    path_line: Vec<geometry_msgs::Point>,
    last_marker: Timestamp,
}

impl CommanderNode {
    fn new(
        p: Params,
        inputs: Inputs,
        out: Outputs,
        uav: Option<uav::Connected>,
        (watch, rec): (MasterWatch, Option<&RosRecord>),
    ) -> Result<CommanderNode, NodeError> {
        let (uav, origin_source) = match uav {
            Some(c) => (Some(c.uav), c.origin_source),
            None => (None, String::new()),
        };
        Ok(CommanderNode {
            tracker: inputs.tracker(),
            core: CommanderCore::new(p.cfg.clone(), reference(&p), p.core.clone())
                .map_err(NodeError::Other)?,
            log: CoreLog::new(rec),
            logged_odom: None,
            path_line: path_points(&reference(&p)),
            p,
            inputs,
            out,
            uav,
            origin_source,
            record: None,
            watch,
            last_marker: Timestamp::ZERO,
        })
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

    /// Reads the inputs (each recorded as the core takes it) and runs the
    /// core's cycle on them.
    fn cycle(&mut self, now: Timestamp) -> Result<Flow, NodeError> {
        let log = &self.log;
        log.item(
            now,
            &CoreItem::Cycle {
                now_ns: now.as_nanos(),
            },
        );
        while let Ok(Some(f)) = self.tracker.poll_fix() {
            log.item(now, &CoreItem::Fix { fix: (&f).into() });
            self.core.fix(&f);
            if let Some(r) = self.record.as_mut() {
                r.object_fix(&f);
            }
        }
        let request = self.inputs.take_request();
        if let Some(name) = request.name() {
            let request = name.to_owned();
            log.item(now, &CoreItem::Request { request });
        }
        let odom = self.inputs.odom();
        if let (Some(o), true) = (&odom, odom != self.logged_odom) {
            log.item(now, &CoreItem::Odom { odom: o.into() });
            self.logged_odom = odom;
        }
        let mut uav = self.uav.as_mut().map(|uav| RecordedUav { uav, log, now });
        let step = self
            .core
            .cycle(now, request, odom, uav.as_mut())
            .map_err(NodeError::Other)?;
        self.after_step(now, step)
    }

    /// Ends the team from outside a cycle.
    fn end(&mut self, now: Timestamp, why: &str) {
        let log = &self.log;
        if self.core.running() {
            let item = CoreItem::End {
                now_ns: now.as_nanos(),
                why: why.to_owned(),
            };
            log.item(now, &item);
        }
        let mut uav = self.uav.as_mut().map(|uav| RecordedUav { uav, log, now });
        if let Some(step) = self.core.end(why, uav.as_mut()) {
            if let Err(e) = self.after_step(now, step) {
                tracing::error!(error = %e, "the team's stop not recorded");
            }
        }
    }

    /// Publishes and records what a step of the core did.
    fn after_step(&mut self, now: Timestamp, step: Step) -> Result<Flow, NodeError> {
        if step.started {
            self.inputs.set_running(true);
            self.open_record()?;
        }
        if let Some(r) = self.record.as_mut() {
            r.step(now, &step, &self.core);
        }
        for (_, e) in &step.events {
            if matches!(e, CoreEvent::Mission(Event::Stopped(_))) {
                self.out.send_stop(now, &self.p.world_frame);
            }
            self.out.event(e.text());
        }
        if let Some(tick) = &step.tick {
            self.publish(now, &tick.report, tick.stopped, tick.uav.as_ref());
        }
        Ok(match step.ended {
            Some(_) => {
                self.stopped(now);
                Flow::Done
            }
            None => Flow::Go,
        })
    }

    fn open_record(&mut self) -> Result<(), NodeError> {
        if let Some(dir) = &self.p.out {
            self.record = Some(FieldRecord::create(
                dir.clone(),
                &self.p.mission.name,
                self.p.mode,
                self.p.cfg.mpc.dt_s,
                reference(&self.p).duration_s(),
            )?);
        }
        Ok(())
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
            if let Some((at, plan)) = self.core.commander().and_then(|c| c.usv_plan()) {
                publish_plan(&self.out, plan_messages(at, &report.state.usv, plan, frame));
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
            let s = self.core.last_state();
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

    /// After the core stopped the team: the vessel's thrust to 0 and the
    /// record written.
    fn stopped(&mut self, now: Timestamp) {
        self.inputs.set_running(false);
        self.out.send_stop(now, &self.p.world_frame);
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

/// The boat's plan as the node publishes it: its thrust (the vessel pairs
/// it with the path by stamp) and the path from where the boat is now.
pub fn plan_messages(
    at: Timestamp,
    usv: &UsvState,
    plan: &[team_mpc::UsvWaypoint],
    frame: &str,
) -> (trajectory_msgs::JointTrajectory, nav_msgs::Path) {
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
    (
        convert::thrust_plan_msg(at, &thrust, frame),
        convert::path_msg(at, &points, frame),
    )
}

/// The thrust first, then the path.
fn publish_plan(out: &Outputs, (thrust, path): (trajectory_msgs::JointTrajectory, nav_msgs::Path)) {
    if let Err(e) = out.thrust.send(thrust) {
        tracing::warn!(error = %e, "thrust plan not sent");
    }
    if let Err(e) = out.plan.send(path) {
        tracing::warn!(error = %e, "plan not sent");
    }
}

fn link_summary(u: &MavlinkUav, origin: &str) -> ::record::UavLinkSummary {
    let s = u.stats();
    ::record::UavLinkSummary {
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

/// The path as a polyline for RViz: sampled once, it does not change.
fn path_points(reference: &Reference) -> Vec<geometry_msgs::Point> {
    let n = 200;
    let dur = reference.duration_s();
    (0..=n)
        .map(|i| convert::ros_point(reference.at(dur * f64::from(i) / f64::from(n)).position))
        .collect()
}
