//! `usv_node`, the vessel: GNSS + IMU + the commander's plan in, thrust
//! commands and odometry out, with a watchdog.
//!
//! Timing: the control cycle runs on each IMU sample when the IMU streams at
//! 80 Hz or more (lowest latency from sensor to thrust), else on a 100 Hz
//! timer; with a streaming IMU the timer is only a 15 ms fallback.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use config::Config;
use estimation::{UsvEstimator, UsvEstimatorConfig};
use geodesy::LocalDatum;
use hal::{Clock, Gnss as _, Imu as _, Timestamp, UsvThrusters as _};
use mission::vessel::{TrackPose, Vessel, VesselSettings};

use super::convert::{self, Odom};
use super::inbox::{Inbox, InboxGnss, InboxImu};
use super::msgs::nav_msgs;
use super::node::{self, MasterWatch, NodeError, WallClock};
use super::thrusters::RosThrusters;
use super::topics;

/// Counts refused messages and logs the 1st, 2nd, 4th, 8th... of each kind.
#[derive(Debug, Default)]
pub struct Rejects(AtomicU64);

impl Rejects {
    pub fn note(&self, topic: &str, why: &dyn std::fmt::Display) {
        let n = self.0.fetch_add(1, Ordering::Relaxed) + 1;
        if n.is_power_of_two() {
            tracing::warn!(topic, refused = n, "message refused: {why}");
        }
    }
    pub fn count(&self) -> u64 {
        self.0.load(Ordering::Relaxed)
    }
}

type Shared<T> = Arc<Mutex<T>>;
/// A received track: poses, the message's stamp, when it came.
type Track = (Vec<TrackPose>, Timestamp, Timestamp);
type ThrustPlan = (Timestamp, Vec<hal::ThrustCommand>);

pub fn main() -> Result<(), NodeError> {
    node::run_node("usv_node", run)
}

fn run() -> Result<(), NodeError> {
    let s = Settings::load()?;
    let watch = MasterWatch::start();
    let io = VesselIo::subscribe(&s.world_frame)?;
    let left = topics::LEFT_THRUST.publish(10)?;
    let right = topics::RIGHT_THRUST.publish(10)?;
    let thrusters = RosThrusters::new(left, right, s.cfg.usv.thrust_curve);
    UsvNode::new(s, io, thrusters, watch)?.run()
}

/// The node's parameters, defaults from the libraries' own.
#[derive(Debug, Clone)]
struct Settings {
    cfg: Config,
    world_frame: String,
    body_frame: String,
    vessel: VesselSettings,
    estimator: UsvEstimatorConfig,
    rate_hz: f64,
}

impl Settings {
    fn load() -> Result<Settings, NodeError> {
        let cfg = node::load_config()?;
        let v = VesselSettings::default();
        let e = UsvEstimatorConfig::default();
        let vessel = VesselSettings {
            plan_timeout_s: node::param_f64("~reference_timeout", v.plan_timeout_s, 0.05, 10.0)?,
            surge_integral: node::param_f64("~surge_integral", v.surge_integral, 0.0, 20.0)?,
            tow_observer_s: node::param_f64("~tow_observer_s", v.tow_observer_s, 0.0, 30.0)?,
            ..v
        };
        let frozen = node::param_f64("~imu_frozen_after", f64::from(e.imu_frozen_after), 0.0, 1e4)?;
        let estimator = UsvEstimatorConfig {
            gnss_timeout_s: node::param_f64("~gnss_timeout", e.gnss_timeout_s, 0.1, 10.0)?,
            dead_reckoning_s: node::param_f64("~dead_reckoning", e.dead_reckoning_s, 0.0, 60.0)?,
            imu_accel_noise_m2_s3: node::param_f64(
                "~imu_accel_noise",
                e.imu_accel_noise_m2_s3,
                0.0,
                10.0,
            )?,
            // Bounded to [0, 10000] and rounded: the conversion is exact.
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            imu_frozen_after: frozen.round() as u32,
            imu_timeout_s: node::param_f64("~imu_timeout", e.imu_timeout_s, 0.02, 10.0)?,
            default_gnss_std_m: cfg.sensors.gnss.horizontal_std_m,
            antenna_m: cfg.sensors.gnss.antenna_m,
            gnss_latency_s: cfg.estimation.gnss_latency_s,
            ..e
        };
        Ok(Settings {
            world_frame: node::param_string("~world_frame", "map")?,
            body_frame: node::param_string("~body_frame", "wamv/base_link")?,
            rate_hz: node::param_f64("~rate", 100.0, 10.0, 1000.0)?,
            vessel,
            estimator,
            cfg,
        })
    }
}

/// The subscriptions (alive as long as this is) and the odometry out.
struct VesselIo {
    inbox: Inbox,
    rejects: Arc<Rejects>,
    track: Shared<Option<Track>>,
    thrust_plan: Shared<Option<ThrustPlan>>,
    odom: rosrust::Publisher<nav_msgs::Odometry>,
    _subscribers: Vec<rosrust::Subscriber>,
}

impl VesselIo {
    fn subscribe(world_frame: &str) -> Result<VesselIo, NodeError> {
        let inbox = Inbox::default();
        let rejects = Arc::new(Rejects::default());
        let track: Shared<Option<Track>> = Arc::default();
        let thrust_plan: Shared<Option<ThrustPlan>> = Arc::default();
        let (i, r) = (inbox.clone(), rejects.clone());
        let gps =
            topics::GPS.subscribe(10, move |m| match convert::gnss_fix(&m, WallClock.now()) {
                Ok(f) => i.push_gnss(f),
                Err(e) => r.note(topics::GPS.name, &e),
            })?;
        let (i, r) = (inbox.clone(), rejects.clone());
        let imu = topics::IMU.subscribe(10, move |m| {
            match convert::imu_sample(&m, WallClock.now()) {
                Ok(s) => i.push_imu(s),
                Err(e) => r.note(topics::IMU.name, &e),
            }
        })?;
        let (i, r, t, wf) = (
            inbox.clone(),
            rejects.clone(),
            track.clone(),
            world_frame.to_owned(),
        );
        let reference =
            topics::USV_REFERENCE.subscribe(2, move |m| match convert::track(&m, &wf) {
                Ok(points) => {
                    let poses = points
                        .iter()
                        .map(|p| TrackPose {
                            stamp: p.stamp,
                            x_m: p.x_m,
                            y_m: p.y_m,
                            yaw_rad: p.yaw_rad,
                        })
                        .collect();
                    *node::lock(&t) =
                        Some((poses, convert::stamp(m.header.stamp), WallClock.now()));
                    i.wake();
                }
                Err(e) => r.note(topics::USV_REFERENCE.name, &e),
            })?;
        let (r, tp) = (rejects.clone(), thrust_plan.clone());
        let thrust =
            topics::USV_THRUST_PLAN.subscribe(2, move |m| match convert::thrust_plan(&m) {
                Ok(p) => *node::lock(&tp) = Some(p),
                Err(e) => r.note(topics::USV_THRUST_PLAN.name, &e),
            })?;
        Ok(VesselIo {
            inbox,
            rejects,
            track,
            thrust_plan,
            odom: topics::USV_ODOM.publish(10)?,
            _subscribers: vec![gps, imu, reference, thrust],
        })
    }
}

/// When the next cycle runs: on each IMU sample when the IMU streams at
/// 80 Hz or more, else every period.
#[derive(Debug)]
struct Cadence {
    period: Duration,
    last_cycle: Instant,
    deadline: Instant,
    imu_interval_s: f64,
    last_imu: Option<Timestamp>,
}

impl Cadence {
    fn new(rate_hz: f64) -> Self {
        let period = Duration::from_secs_f64(1.0 / rate_hz);
        let now = Instant::now();
        Cadence {
            period,
            last_cycle: now,
            deadline: now + period,
            imu_interval_s: f64::INFINITY,
            last_imu: None,
        }
    }

    fn streaming(&self) -> bool {
        self.imu_interval_s <= 1.0 / 80.0
    }

    /// Whether to run a cycle after a wake-up (`woken`: by a reading).
    fn due(&self, woken: bool, now: Instant) -> bool {
        let spaced = now.duration_since(self.last_cycle) >= self.period.mul_f64(0.5);
        !woken || (self.streaming() && spaced) || now >= self.deadline
    }

    fn note_imu(&mut self, stamp: Timestamp) {
        if let Some(prev) = self.last_imu {
            let dt = stamp.saturating_since(prev).as_secs_f64();
            if dt > 0.0 {
                self.imu_interval_s = if self.imu_interval_s.is_finite() {
                    0.8 * self.imu_interval_s + 0.2 * dt
                } else {
                    dt
                };
            }
        }
        self.last_imu = Some(stamp);
    }

    fn ran(&mut self, now: Instant) {
        self.last_cycle = now;
        self.deadline = if self.streaming() {
            now + self.period.mul_f64(1.5)
        } else if self.deadline + self.period > now {
            self.deadline + self.period
        } else {
            // Fell behind by more than a period: resynchronise, don't burst.
            now + self.period
        };
    }
}

struct UsvNode {
    s: Settings,
    io: VesselIo,
    thrusters: RosThrusters,
    estimator: UsvEstimator,
    vessel: Vessel,
    gnss: InboxGnss,
    imu: InboxImu,
    cadence: Cadence,
    datum_shared: bool,
    watch: MasterWatch,
}

impl UsvNode {
    fn new(
        s: Settings,
        io: VesselIo,
        thrusters: RosThrusters,
        watch: MasterWatch,
    ) -> Result<UsvNode, NodeError> {
        let datum = node::datum()?.and_then(LocalDatum::new);
        if let Some(d) = &datum {
            node::publish_shared_datum(&d.origin);
        }
        Ok(UsvNode {
            estimator: UsvEstimator::new(s.estimator, datum),
            vessel: Vessel::new(&s.cfg, s.vessel, thrusters.limits()),
            gnss: io.inbox.gnss(),
            imu: io.inbox.imu(),
            cadence: Cadence::new(s.rate_hz),
            datum_shared: datum.is_some(),
            s,
            io,
            thrusters,
            watch,
        })
    }

    fn run(mut self) -> Result<(), NodeError> {
        tracing::info!(rate_hz = self.s.rate_hz, world_frame = %self.s.world_frame, "usv_node running; thrust 0 until a reference arrives");
        let mut result = Ok(());
        while node::running() {
            if let Some(why) = self.watch.restarted() {
                result = Err(NodeError::MasterRestarted(why));
                break;
            }
            let woken = self.io.inbox.wait_until(self.cadence.deadline);
            let now_i = Instant::now();
            if self.cadence.due(woken, now_i) {
                self.cycle(WallClock.now());
                self.cadence.ran(now_i);
            }
        }
        tracing::info!(
            refused = self.io.rejects.count(),
            dropped = self.io.inbox.dropped(),
            estimator_refused = self.estimator.refused,
            "usv_node shutting down: thrust 0"
        );
        // Leave the engines stopped.
        let _ = self.thrusters.set_thrust(hal::ThrustCommand::ZERO);
        result
    }

    fn read_sensors(&mut self) {
        while let Ok(Some(f)) = self.gnss.poll_fix() {
            if self.estimator.datum().is_none() {
                self.adopt_shared_datum();
            }
            self.estimator.gnss(&f);
        }
        while let Ok(Some(s)) = self.imu.poll_sample() {
            self.cadence.note_imu(s.stamp);
            if self.estimator.imu(&s) {
                if let Ok(st) = self.estimator.state(s.stamp) {
                    let ax = s.linear_acceleration_m_s2[0];
                    self.vessel.measure_surge_accel(s.stamp, ax, st.surge_m_s);
                }
            }
        }
        if !self.datum_shared {
            if let Some(d) = self.estimator.datum() {
                node::publish_shared_datum(&d.origin);
                self.datum_shared = true;
            }
        }
    }

    /// Before the first fix becomes the datum, another node's (the world's
    /// in simulation, a previous vessel's) is taken if it has appeared.
    fn adopt_shared_datum(&mut self) {
        match node::datum() {
            Ok(Some(p)) => {
                if let Some(d) = LocalDatum::new(p) {
                    self.estimator.adopt_datum(d);
                    self.datum_shared = true;
                    tracing::info!(
                        latitude = p.latitude_deg,
                        longitude = p.longitude_deg,
                        "local ENU datum from {}",
                        node::SHARED_DATUM
                    );
                }
            }
            Ok(None) => {}
            Err(e) => tracing::warn!(error = %e, "datum parameter unreadable"),
        }
    }

    fn take_plan(&mut self) {
        if let Some((poses, stamp, received)) = node::lock(&self.io.track).take() {
            let th = node::lock(&self.io.thrust_plan);
            let ff = th
                .as_ref()
                .filter(|(t, _)| *t == stamp)
                .map(|(_, v)| v.as_slice());
            self.vessel.set_track(received, &poses, ff);
        }
        if let Some((t, th)) = node::lock(&self.io.thrust_plan).as_ref() {
            self.vessel.attach_thrust(*t, th);
        }
    }

    fn cycle(&mut self, now: Timestamp) {
        self.read_sensors();
        self.take_plan();
        let state = self.estimator.state(now);
        let step = self
            .vessel
            .step(now, state.clone().map_err(|e| e.to_string()));
        if step.changed {
            match &step.stopped {
                Some(r) => tracing::warn!(reason = %r, "thrusters stopped"),
                None => tracing::info!("reference fresh and state good: thrusters running"),
            }
        }
        if let Err(e) = self.thrusters.set_thrust(step.thrust) {
            tracing::error!(error = %e, "thrust command not sent");
        }
        let Ok(s) = state else {
            return;
        };
        let o = Odom {
            stamp: now,
            usv: s,
            position_variance_m2: self.estimator.position_variance(now).unwrap_or(0.0),
        };
        let m = convert::odometry_msg(&o, &self.s.world_frame, &self.s.body_frame);
        if let Err(e) = self.io.odom.send(m) {
            tracing::warn!(error = %e, "odometry not sent");
        }
    }
}
