//! The commander's ROS side: what comes in (the vessel's odometry, the
//! object's fixes and velocity, start and stop) and what goes out.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use geodesy::LocalDatum;
use hal::{Clock, Timestamp};

use super::core::Request;
use super::params::Params;
use crate::ros::convert::{self, Odom};
use crate::ros::inbox::{Inbox, InboxTracker, ObjectSource};
use crate::ros::msgs::{
    geometry_msgs, nav_msgs, std_msgs, std_srvs, trajectory_msgs, visualization_msgs,
};
use crate::ros::node::{self, ros_err, NodeError, WallClock};
use crate::ros::recording::RosRecord;
use crate::ros::topics::{self, Publisher};
use crate::ros::usv_node::Rejects;

/// A velocity pairs with a fix at most this far apart in time.
const VELOCITY_PAIRING: Duration = Duration::from_millis(250);

type LatestVelocity = Arc<Mutex<Option<(Timestamp, hal::EnuVector)>>>;

#[derive(Debug, Default)]
struct Control {
    running: bool,
    request: Request,
}

/// The subscriptions and services, alive as long as this is.
pub struct Inputs {
    inbox: Inbox,
    odom: Arc<Mutex<Option<Odom>>>,
    control: Arc<Mutex<Control>>,
    pub rejects: Arc<Rejects>,
    _subscribers: Vec<rosrust::Subscriber>,
    _services: Vec<rosrust::Service>,
}

impl std::fmt::Debug for Inputs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Inputs").finish_non_exhaustive()
    }
}

/// `f` with the latest velocity when that is close enough in time.
fn with_velocity(mut f: hal::ObjectFix, latest: &LatestVelocity, var_m2_s2: f64) -> hal::ObjectFix {
    if let Some((t, v)) = *node::lock(latest) {
        let apart = if t > f.stamp {
            t.saturating_since(f.stamp)
        } else {
            f.stamp.saturating_since(t)
        };
        if apart <= VELOCITY_PAIRING {
            f.velocity = Some(v);
            f.velocity_variance_m2_s2 = var_m2_s2;
        }
    }
    f
}

impl Inputs {
    /// Each message also recorded into `rec` as it arrives.
    pub fn subscribe(p: &Params, rec: Option<&RosRecord>) -> Result<Inputs, NodeError> {
        let inbox = Inbox::default();
        let rejects = Arc::new(Rejects::default());
        let odom: Arc<Mutex<Option<Odom>>> = Arc::default();
        let control = Arc::new(Mutex::new(Control {
            request: if p.autostart {
                Request::Start
            } else {
                Request::None
            },
            ..Control::default()
        }));
        let latest: LatestVelocity = Arc::default();
        let var = p.object_velocity_std_m_s.powi(2);
        let wf = p.world_frame.clone();
        let subscribers = vec![
            {
                let (odom, rejects, wf) = (odom.clone(), rejects.clone(), wf.clone());
                topics::USV_ODOM.subscribe_recorded(10, rec, move |m: nav_msgs::Odometry| {
                    match convert::odom(&m, &wf, WallClock.now()) {
                        Ok(o) => *node::lock(&odom) = Some(o),
                        Err(e) => rejects.note(topics::USV_ODOM.name, &e),
                    }
                })?
            },
            {
                let (latest, rejects, wf) = (latest.clone(), rejects.clone(), wf.clone());
                topics::OBJECT_VELOCITY.subscribe_recorded(
                    10,
                    rec,
                    move |m: geometry_msgs::TwistStamped| match convert::object_velocity(
                        &m,
                        &wf,
                        WallClock.now(),
                    ) {
                        Ok(v) => *node::lock(&latest) = Some(v),
                        Err(e) => rejects.note(topics::OBJECT_VELOCITY.name, &e),
                    },
                )?
            },
            {
                let (inbox, rejects, latest) = (inbox.clone(), rejects.clone(), latest.clone());
                topics::OBJECT_POSITION.subscribe_recorded(
                    10,
                    rec,
                    move |m: geometry_msgs::PointStamped| match convert::object_fix(
                        &m,
                        &wf,
                        WallClock.now(),
                    ) {
                        Ok(f) => inbox
                            .push_object(ObjectSource::Position, with_velocity(f, &latest, var)),
                        Err(e) => rejects.note(topics::OBJECT_POSITION.name, &e),
                    },
                )?
            },
            object_fix_subscriber(&inbox, &rejects, &latest, var, rec)?,
        ];
        let services = vec![start_service(&control, rec)?, stop_service(&control, rec)?];
        Ok(Inputs {
            inbox,
            odom,
            control,
            rejects,
            _subscribers: subscribers,
            _services: services,
        })
    }

    pub fn tracker(&self) -> InboxTracker {
        self.inbox.tracker()
    }

    pub fn odom(&self) -> Option<Odom> {
        *node::lock(&self.odom)
    }

    pub fn take_request(&self) -> Request {
        std::mem::take(&mut node::lock(&self.control).request)
    }

    pub fn set_running(&self, running: bool) {
        node::lock(&self.control).running = running;
    }
}

/// Object fixes in WGS-84 need the shared datum; it is read when they come.
fn object_fix_subscriber(
    inbox: &Inbox,
    rejects: &Arc<Rejects>,
    latest: &LatestVelocity,
    var: f64,
    rec: Option<&RosRecord>,
) -> Result<rosrust::Subscriber, NodeError> {
    let datum: Mutex<Option<LocalDatum>> = Mutex::new(node::datum()?.and_then(LocalDatum::new));
    let (inbox, rejects, latest) = (inbox.clone(), rejects.clone(), latest.clone());
    let name = topics::OBJECT_FIX.name;
    topics::OBJECT_FIX.subscribe_recorded(10, rec, move |m| {
        let f = match convert::gnss_fix(&m, WallClock.now()) {
            Ok(f) => f,
            Err(e) => return rejects.note(name, &e),
        };
        let mut d = node::lock(&datum);
        if d.is_none() {
            *d = node::datum().ok().flatten().and_then(LocalDatum::new);
        }
        let Some(d) = *d else {
            return rejects.note(name, &"no datum yet (set ~datum or /tether_team/datum)");
        };
        match d.to_enu(&f.position) {
            Some(p) => inbox.push_object(
                ObjectSource::Fix,
                with_velocity(
                    hal::ObjectFix {
                        stamp: f.stamp,
                        position: p,
                        covariance_m2: f.covariance_enu_m2,
                        velocity: None,
                        velocity_variance_m2_s2: 0.0,
                    },
                    &latest,
                    var,
                ),
            ),
            None => rejects.note(name, &"not a valid position"),
        }
    })
}

/// A service call, recorded as its name on [`REQUESTS`].
fn record_request(rec: Option<&RosRecord>, name: &str) {
    if let Some(r) = rec {
        r.message(REQUESTS, WallClock.now(), &convert::text(name.to_owned()));
    }
}

/// The record's channel of the start and stop calls.
pub const REQUESTS: &str = "tether_team/commander_node/requests";

fn start_service(
    control: &Arc<Mutex<Control>>,
    rec: Option<&RosRecord>,
) -> Result<rosrust::Service, NodeError> {
    let (control, rec) = (control.clone(), rec.cloned());
    rosrust::service::<std_srvs::Trigger, _>(topics::START_SERVICE, move |_| {
        record_request(rec.as_ref(), topics::START_SERVICE);
        let mut c = node::lock(&control);
        Ok(if c.running {
            convert::trigger_response(false, "already running")
        } else {
            c.request = Request::Start;
            convert::trigger_response(true, "mission starting")
        })
    })
    .map_err(ros_err)
}

fn stop_service(
    control: &Arc<Mutex<Control>>,
    rec: Option<&RosRecord>,
) -> Result<rosrust::Service, NodeError> {
    let (control, rec) = (control.clone(), rec.cloned());
    rosrust::service::<std_srvs::Trigger, _>(topics::STOP_SERVICE, move |_| {
        record_request(rec.as_ref(), topics::STOP_SERVICE);
        node::lock(&control).request = Request::Stop;
        Ok(convert::trigger_response(
            true,
            "stopping: the USV's thrust goes to 0, the UAV holds",
        ))
    })
    .map_err(ros_err)
}

/// The publishers, each message recorded when the node records.
pub struct Outputs {
    pub plan: Publisher<nav_msgs::Path>,
    pub thrust: Publisher<trajectory_msgs::JointTrajectory>,
    pub reference: Publisher<geometry_msgs::PoseStamped>,
    pub distance: Publisher<std_msgs::Float64>,
    pub markers: Publisher<visualization_msgs::MarkerArray>,
    pub events: Publisher<std_msgs::String>,
    pub uav_odom: Publisher<nav_msgs::Odometry>,
    pub uav_setpoint: Publisher<geometry_msgs::PoseStamped>,
}

impl std::fmt::Debug for Outputs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Outputs").finish_non_exhaustive()
    }
}

impl Outputs {
    pub fn advertise(rec: Option<&RosRecord>) -> Result<Outputs, NodeError> {
        let mut plan = topics::USV_REFERENCE.publish_recorded(2, rec)?;
        plan.set_latching(false);
        let mut events = topics::EVENTS.publish_recorded(50, rec)?;
        events.set_latching(true);
        Ok(Outputs {
            plan,
            thrust: topics::USV_THRUST_PLAN.publish_recorded(2, rec)?,
            reference: topics::OBJECT_REFERENCE.publish_recorded(10, rec)?,
            distance: topics::DISTANCE.publish_recorded(10, rec)?,
            markers: topics::MARKERS.publish_recorded(2, rec)?,
            events,
            uav_odom: topics::UAV_ODOM.publish_recorded(10, rec)?,
            uav_setpoint: topics::UAV_SETPOINT.publish_recorded(10, rec)?,
        })
    }

    /// An empty plan: the vessel stops its thrusters at once.
    pub fn send_stop(&self, now: Timestamp, frame: &str) {
        if let Err(e) = self.plan.send(convert::path_msg(now, &[], frame)) {
            tracing::warn!(error = %e, "stop not sent (the vessel's watchdog stops it within its timeout)");
        }
    }

    /// An event on `tether_team/events` (and, through tracing, /rosout).
    pub fn event(&self, text: String) {
        tracing::info!(event = %text, "commander");
        if let Err(e) = self.events.send(convert::text(text)) {
            tracing::warn!(error = %e, "event not published");
        }
    }
}
