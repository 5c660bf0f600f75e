//! `commander_node`: the mission and the MPC at 10 Hz. USV odometry and the
//! object's position in; the USV's plan, the object's reference and RViz
//! markers out. Nothing moves before `tether_team/start`.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use estimation::{LocalDatum, ObjectEstimator};
use hal::{Clock, ObjectTracker as _, Timestamp};
use mission::{Commander, Mission, Mode, Reference};
use team_mpc::{TeamState, UsvState};

use super::convert::{self, Odom, TrackPoint};
use super::inbox::Inbox;
use super::msgs::{
    geometry_msgs, nav_msgs, sensor_msgs, std_msgs, std_srvs, trajectory_msgs, visualization_msgs,
};
use super::node::{self, ros_err, NodeError, RosClock};
use super::usv_node::{Rejects, ODOM_TOPIC, REFERENCE_TOPIC, THRUST_PLAN_TOPIC};

pub const OBJECT_POSITION_TOPIC: &str = "tether_team/object/position";
pub const OBJECT_FIX_TOPIC: &str = "tether_team/object/fix";
/// The object's velocity (TwistStamped, world ENU), as a GNSS receiver's
/// Doppler; paired with the fix nearest in time.
pub const OBJECT_VELOCITY_TOPIC: &str = "tether_team/object/velocity";

/// A velocity pairs with a fix at most this far apart in time.
const VELOCITY_PAIRING: Duration = Duration::from_millis(250);

type LatestVelocity = Arc<Mutex<Option<(Timestamp, hal::EnuVector)>>>;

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
pub const OBJECT_REFERENCE_TOPIC: &str = "tether_team/object/reference";
pub const DISTANCE_TOPIC: &str = "tether_team/tracking/distance";
pub const MARKERS_TOPIC: &str = "tether_team/markers";
pub const START_SERVICE: &str = "tether_team/start";
pub const STOP_SERVICE: &str = "tether_team/stop";

/// Inputs older than this stop the mission's commands, s.
const STALE_S: f64 = 0.5;

#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
enum Request {
    #[default]
    None,
    Start,
    Stop,
}

#[derive(Debug, Default)]
struct Control {
    running: bool,
    request: Request,
}

pub fn main() -> Result<(), NodeError> {
    node::run_node("commander_node", run)
}

fn load_mission() -> Result<Mission, NodeError> {
    let p = node::param_string("~mission", "")?;
    if p.is_empty() {
        return Ok(Mission::paper_circle());
    }
    Ok(Mission::load(std::path::Path::new(&p))?)
}

fn run() -> Result<(), NodeError> {
    let cfg = node::load_config()?;
    let mission = load_mission()?;
    let world_frame = node::param_string("~world_frame", "map")?;
    let mode = match node::param_string("~mode", "usv-only")?.as_str() {
        "usv-only" => Mode::UsvOnly,
        "team" => {
            return Err(NodeError::Param {
                name: "~mode".into(),
                why: "team needs the MAVLink UAV driver, which is not built yet; use usv-only"
                    .into(),
            })
        }
        other => {
            return Err(NodeError::Param {
                name: "~mode".into(),
                why: format!("'{other}': expected usv-only or team"),
            })
        }
    };
    let autostart = rosrust::param("~autostart")
        .and_then(|p| p.get::<bool>().ok())
        .unwrap_or(false);
    let reference = Reference {
        path: mission.path.clone(),
        speed_m_s: mission.speed_m_s,
    };
    // Team mode: the UAV over MAVLink (`~uav_link`, `~uav_key`, `~uav_arm`).
    let mut uav = if mode == Mode::Team {
        let url = node::param_string("~uav_link", "")?;
        if url.is_empty() {
            return Err(NodeError::Param {
                name: "~uav_link".into(),
                why: "team mode needs the UAV's MAVLink URL (udpin:0.0.0.0:14540, serial:/dev/ttyUSB0:57600...)".into(),
            });
        }
        let bad = |why: String| NodeError::Param {
            name: "~uav_link".into(),
            why,
        };
        let mut c = crate::mavlink::MavlinkConfig::new(
            url.parse()
                .map_err(|e: crate::mavlink::link::LinkError| bad(e.to_string()))?,
        );
        c.arm = rosrust::param("~uav_arm")
            .and_then(|p| p.get::<bool>().ok())
            .unwrap_or(false);
        let key = node::param_string("~uav_key", "")?;
        if !key.is_empty() {
            let k = crate::mavlink::load_key(std::path::Path::new(&key))
                .map_err(|e| bad(e.to_string()))?;
            c.signing = Some((k, 1, true));
        }
        Some(crate::mavlink::MavlinkUav::connect(c).map_err(|e| bad(e.to_string()))?)
    } else {
        None
    };

    let inbox = Inbox::default();
    let rejects = Arc::new(Rejects::default());
    let odom: Arc<Mutex<Option<Odom>>> = Arc::default();
    let control = Arc::new(Mutex::new(Control {
        request: if autostart {
            Request::Start
        } else {
            Request::None
        },
        ..Control::default()
    }));

    let _odom_sub = {
        let (odom, rejects, wf) = (odom.clone(), rejects.clone(), world_frame.clone());
        rosrust::subscribe(
            ODOM_TOPIC,
            10,
            move |m: nav_msgs::Odometry| match convert::odom(&m, &wf, RosClock.now()) {
                Ok(o) => *node::lock(&odom) = Some(o),
                Err(e) => rejects.note(ODOM_TOPIC, &e),
            },
        )
        .map_err(ros_err)?
    };
    let latest_velocity: LatestVelocity = Arc::new(Mutex::new(None));
    let v_std = node::param_f64(
        "~object_velocity_std",
        cfg.sensors.tracker.velocity_std_m_s.max(0.01),
        1e-3,
        10.0,
    )?;
    let v_var = v_std * v_std;
    let _velocity_sub = {
        let (latest, rejects, wf) = (
            latest_velocity.clone(),
            rejects.clone(),
            world_frame.clone(),
        );
        rosrust::subscribe(
            OBJECT_VELOCITY_TOPIC,
            10,
            move |m: geometry_msgs::TwistStamped| match convert::object_velocity(
                &m,
                &wf,
                RosClock.now(),
            ) {
                Ok(v) => *node::lock(&latest) = Some(v),
                Err(e) => rejects.note(OBJECT_VELOCITY_TOPIC, &e),
            },
        )
        .map_err(ros_err)?
    };
    let _point_sub = {
        let (inbox, rejects, wf) = (inbox.clone(), rejects.clone(), world_frame.clone());
        let latest = latest_velocity.clone();
        rosrust::subscribe(
            OBJECT_POSITION_TOPIC,
            10,
            move |m: geometry_msgs::PointStamped| match convert::object_fix(&m, &wf, RosClock.now())
            {
                Ok(f) => inbox.push_object(with_velocity(f, &latest, v_var)),
                Err(e) => rejects.note(OBJECT_POSITION_TOPIC, &e),
            },
        )
        .map_err(ros_err)?
    };
    // Object fixes in WGS-84 need the shared datum; read it when they come.
    let datum: Arc<Mutex<Option<LocalDatum>>> =
        Arc::new(Mutex::new(node::datum()?.and_then(LocalDatum::new)));
    let _fix_sub = {
        let (inbox, rejects, datum) = (inbox.clone(), rejects.clone(), datum.clone());
        let latest = latest_velocity.clone();
        rosrust::subscribe(OBJECT_FIX_TOPIC, 10, move |m: sensor_msgs::NavSatFix| {
            let f = match convert::gnss_fix(&m, RosClock.now()) {
                Ok(f) => f,
                Err(e) => return rejects.note(OBJECT_FIX_TOPIC, &e),
            };
            let mut d = node::lock(&datum);
            if d.is_none() {
                *d = node::datum().ok().flatten().and_then(LocalDatum::new);
            }
            let Some(d) = *d else {
                return rejects.note(
                    OBJECT_FIX_TOPIC,
                    &"no datum yet (set ~datum or /tether_team/datum)",
                );
            };
            match d.to_enu(&f.position) {
                Some(p) => inbox.push_object(with_velocity(
                    hal::ObjectFix {
                        stamp: f.stamp,
                        position: p,
                        covariance_m2: f.covariance_enu_m2,
                        velocity: None,
                        velocity_variance_m2_s2: 0.0,
                    },
                    &latest,
                    v_var,
                )),
                None => rejects.note(OBJECT_FIX_TOPIC, &"not a valid position"),
            }
        })
        .map_err(ros_err)?
    };
    let _start = {
        let control = control.clone();
        rosrust::service::<std_srvs::Trigger, _>(START_SERVICE, move |_| {
            let mut c = node::lock(&control);
            Ok(if c.running {
                std_srvs::TriggerRes {
                    success: false,
                    message: "already running".into(),
                }
            } else {
                c.request = Request::Start;
                std_srvs::TriggerRes {
                    success: true,
                    message: "mission starting".into(),
                }
            })
        })
        .map_err(ros_err)?
    };
    let _stop = {
        let control = control.clone();
        rosrust::service::<std_srvs::Trigger, _>(STOP_SERVICE, move |_| {
            node::lock(&control).request = Request::Stop;
            Ok(std_srvs::TriggerRes {
                success: true,
                message: "stopping: the USV's thrust goes to 0".into(),
            })
        })
        .map_err(ros_err)?
    };
    let mut plan_pub = rosrust::publish::<nav_msgs::Path>(REFERENCE_TOPIC, 2).map_err(ros_err)?;
    plan_pub.set_latching(false);
    let thrust_pub = rosrust::publish::<trajectory_msgs::JointTrajectory>(THRUST_PLAN_TOPIC, 2)
        .map_err(ros_err)?;
    let ref_pub = rosrust::publish::<geometry_msgs::PoseStamped>(OBJECT_REFERENCE_TOPIC, 10)
        .map_err(ros_err)?;
    let dist_pub = rosrust::publish::<std_msgs::Float64>(DISTANCE_TOPIC, 10).map_err(ros_err)?;
    let marker_pub =
        rosrust::publish::<visualization_msgs::MarkerArray>(MARKERS_TOPIC, 2).map_err(ros_err)?;

    let clock = RosClock;
    let mut tracker = inbox.tracker();
    // Acceleration noise of the towed object, m^2/s^3. Position-only fixes:
    // low, it is heavy and pulled smoothly (measured through ROS, usv-only,
    // line: 0.01 -> 0.008 m, 0.05 -> 0.22 m). With a velocity: higher, so
    // the gate passes the object's real jerks (in-process, team, circle:
    // 0.01 -> 0.56 m, 0.1-1.0 -> 0.28 m).
    let q = node::param_f64("~object_accel_noise", 0.01, 1e-5, 10.0)?;
    let q_v = node::param_f64("~object_accel_noise_with_velocity", 0.3, 1e-5, 10.0)?;
    let mut object = ObjectEstimator::new(q, cfg.sensors.tracker.position_std_m.max(0.01))
        .with_velocity_accel_noise(q_v);
    let mut commander: Option<Commander> = None;
    let mut last_marker = Timestamp::ZERO;
    let path_line = path_points(&reference);
    let mut stale_logged = false;
    let rate = rosrust::rate(100.0);
    tracing::info!(mission = %mission.name, mode = mode.name(), autostart, "commander ready; call {START_SERVICE} to start");

    while rosrust::is_ok() {
        rate.sleep();
        let now = clock.now();
        while let Ok(Some(f)) = tracker.poll_fix() {
            object.fix(&f);
        }
        let request = std::mem::take(&mut node::lock(&control).request);
        match request {
            Request::Start if commander.is_none() => {
                match Commander::new(&cfg, mode, reference.clone()) {
                    Ok(c) => {
                        tracing::info!("mission started");
                        commander = Some(c);
                        node::lock(&control).running = true;
                    }
                    Err(e) => tracing::error!(error = %e, "cannot start the mission"),
                }
            }
            Request::Stop if commander.is_some() => {
                tracing::warn!("mission stopped by request");
                commander = None;
                node::lock(&control).running = false;
                send_stop(&plan_pub, now, &world_frame);
            }
            _ => {}
        }
        let Some(c) = commander.as_mut() else {
            continue;
        };
        let state = team_state(now, *node::lock(&odom), object.at(now));
        let state = match state {
            Ok(s) => {
                if stale_logged {
                    tracing::info!("inputs fresh again: commanding");
                    stale_logged = false;
                }
                s
            }
            Err(why) => {
                if !stale_logged {
                    tracing::warn!(reason = %why, "holding: no plan sent while inputs are stale");
                    stale_logged = true;
                }
                continue;
            }
        };
        let report = c.tick(now, &state, uav.as_mut());
        for e in &report.events {
            tracing::info!(event = ?e, "commander");
        }
        if report.mpc_ran {
            if let Some((at, plan)) = c.usv_plan() {
                let points: Vec<TrackPoint> = std::iter::once(TrackPoint {
                    stamp: at,
                    x_m: state.usv.position.x,
                    y_m: state.usv.position.y,
                    yaw_rad: state.usv.yaw_rad,
                })
                .chain(plan.iter().map(|w| TrackPoint {
                    stamp: at.saturating_add(Duration::from_secs_f64(w.t_s.max(0.0))),
                    x_m: w.position.x,
                    y_m: w.position.y,
                    yaw_rad: w.yaw_rad,
                }))
                .collect();
                // The thrust first: the vessel pairs it with the path by stamp.
                let thrust: Vec<(f64, hal::ThrustCommand)> = std::iter::once((
                    0.0,
                    plan.first().map_or(hal::ThrustCommand::ZERO, |w| w.thrust),
                ))
                .chain(plan.iter().map(|w| (w.t_s.max(0.0), w.thrust)))
                .collect();
                if let Err(e) = thrust_pub.send(convert::thrust_plan_msg(at, &thrust, &world_frame))
                {
                    tracing::warn!(error = %e, "thrust plan not sent");
                }
                if let Err(e) = plan_pub.send(convert::path_msg(at, &points, &world_frame)) {
                    tracing::warn!(error = %e, "plan not sent");
                }
            }
            let r = report.reference;
            let _ = ref_pub.send(convert::pose_stamped(
                now,
                r.position,
                r.heading_rad,
                &world_frame,
            ));
            let _ = dist_pub.send(std_msgs::Float64 {
                data: state.object_position.horizontal_distance(r.position),
            });
        }
        if now.saturating_since(last_marker) >= Duration::from_millis(500) {
            last_marker = now;
            let _ = marker_pub.send(markers(now, &world_frame, &path_line, &state));
        }
        if report.done {
            tracing::info!("mission finished: stopping the USV");
            commander = None;
            node::lock(&control).running = false;
            send_stop(&plan_pub, now, &world_frame);
        }
    }
    if commander.is_some() {
        send_stop(&plan_pub, clock.now(), &world_frame);
    }
    tracing::info!(refused = rejects.count(), "commander_node shutting down");
    Ok(())
}

/// An empty plan: the vessel stops its thrusters at once.
fn send_stop(p: &rosrust::Publisher<nav_msgs::Path>, now: Timestamp, frame: &str) {
    if let Err(e) = p.send(convert::path_msg(now, &[], frame)) {
        tracing::warn!(error = %e, "stop not sent (the vessel's watchdog stops it within its timeout)");
    }
}

fn team_state(
    now: Timestamp,
    odom: Option<Odom>,
    object: Option<(hal::EnuPoint, hal::EnuVector, f64)>,
) -> Result<TeamState, String> {
    let o = odom.ok_or("no USV odometry yet")?;
    let age = now.saturating_since(o.stamp).as_secs_f64();
    if age > STALE_S {
        return Err(format!("USV odometry {age:.2} s old"));
    }
    let (p, v, age) = object.ok_or("no object position yet")?;
    if age > 2.0 * STALE_S {
        return Err(format!("object position {age:.2} s old"));
    }
    Ok(TeamState {
        object_position: p,
        object_velocity: v,
        usv: UsvState {
            position: o.position,
            yaw_rad: o.yaw_rad,
            surge_m_s: o.surge_m_s,
            sway_m_s: o.sway_m_s,
            yaw_rate_rad_s: o.yaw_rate_rad_s,
        },
        uav: None,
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

fn markers(
    now: Timestamp,
    frame: &str,
    path: &[geometry_msgs::Point],
    s: &TeamState,
) -> visualization_msgs::MarkerArray {
    use visualization_msgs::Marker;
    let marker =
        |id: i32, kind: u8, scale: f64, rgb: [f32; 3], points: Vec<geometry_msgs::Point>| Marker {
            header: convert::header(now, frame),
            ns: "tether_team".into(),
            id,
            type_: i32::from(kind),
            action: Marker::ADD as i32,
            pose: geometry_msgs::Pose {
                orientation: convert::yaw_quaternion(0.0),
                ..Default::default()
            },
            scale: geometry_msgs::Vector3 {
                x: scale,
                y: scale,
                z: scale,
            },
            color: std_msgs::ColorRGBA {
                r: rgb[0],
                g: rgb[1],
                b: rgb[2],
                a: 1.0,
            },
            points,
            ..Default::default()
        };
    let pair = || {
        vec![
            convert::ros_point(s.usv.position),
            convert::ros_point(s.object_position),
        ]
    };
    visualization_msgs::MarkerArray {
        markers: vec![
            marker(0, Marker::LINE_STRIP, 0.2, [0.2, 0.6, 1.0], path.to_vec()),
            marker(1, Marker::LINE_LIST, 0.05, [0.9, 0.9, 0.2], pair()),
            marker(2, Marker::SPHERE_LIST, 1.0, [1.0, 0.3, 0.2], pair()),
        ],
    }
}
