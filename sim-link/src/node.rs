//! `sim_node` (`rosrun tether_team sim_node`): the simulated world in real
//! time on the vessel's topics (VRX's names), and in team mode its UAV as
//! a PX4 over MAVLink, so the whole field stack runs closed loop on one
//! machine without Gazebo or PX4 SITL.
//!
//! Out: GNSS, IMU, the object's tracker fix (PointStamped in ENU and
//! NavSatFix) and velocity, ground truth under `tether_team/sim/truth/`.
//! In: VRX thrust commands; the commander's object reference, to measure
//! the truth's distance from it. The mission's clock (its disturbances and
//! faults) starts with the commander's first reference. The world's clock
//! is the wall clock (no /clock): stamps are ROS time at start plus
//! simulated time. With `~out DIR`, `truth.json` on exit: the run measured
//! on the world's truth, and what the simulated PX4 saw.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use drivers::ros::convert::{self, Odom};
use drivers::ros::msgs::{geometry_msgs, nav_msgs, sensor_msgs, std_msgs};
use drivers::ros::node::{self, MasterWatch, NodeError, WallClock};
use drivers::ros::topics;
use drivers::ros::usv_node::Rejects;
use geodesy::LocalDatum;
use hal::{Clock as _, EnuPoint, Gnss as _, Imu as _, ObjectTracker as _, Timestamp};
use mission::{Mission, Mode, Reference};
use record::{Sample, Summary, SummaryInfo};
use runner::FaultInjector;
use sim_backend::{Sim, SimGnss, SimImu, SimTracker};

use crate::px4::{SimPx4, VehicleConfig, VehicleReport};

pub fn main() -> Result<(), NodeError> {
    node::run_node("sim_node", run)
}

fn bad(name: &str, why: impl Into<String>) -> NodeError {
    NodeError::Param {
        name: name.into(),
        why: why.into(),
    }
}

#[derive(Debug, Clone)]
struct Params {
    cfg: config::Config,
    mission: Mission,
    mode: Mode,
    seed: u64,
    world_frame: String,
    out: Option<PathBuf>,
    /// Team mode: where the simulated PX4 sends (`~uav_link`), from where
    /// (`~uav_bind`), signed with `~uav_key`; bad input for tests.
    uav_link: String,
    uav_bind: String,
    uav_key: String,
    uav_junk_hz: f64,
    uav_second_vehicle: bool,
    /// The vehicle refuses OFFBOARD (a test of the commander's answer).
    uav_refuse_offboard: bool,
    uav_radio_latency_s: f64,
}

impl Params {
    fn load() -> Result<Params, NodeError> {
        let mode = match node::param_string("~mode", Mode::UsvOnly.name())?.as_str() {
            "usv-only" => Mode::UsvOnly,
            "team" => Mode::Team,
            other => {
                return Err(bad(
                    "~mode",
                    format!("'{other}': expected usv-only or team"),
                ))
            }
        };
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let seed = node::param_f64("~seed", 1.0, 0.0, 1e9)?.round() as u64;
        let out = node::param_string("~out", "")?;
        let sitl_out = format!("udpout:127.0.0.1:{}", crate::px4::SITL_OFFBOARD_PORT);
        Ok(Params {
            cfg: node::load_config()?,
            mission: mission()?,
            mode,
            seed,
            world_frame: node::param_string("~world_frame", "map")?,
            out: (!out.is_empty()).then(|| PathBuf::from(out)),
            uav_link: node::param_string("~uav_link", &sitl_out)?,
            uav_bind: node::param_string("~uav_bind", crate::px4::SITL_VEHICLE_BIND)?,
            uav_key: node::param_string("~uav_key", "")?,
            uav_junk_hz: node::param_f64("~uav_junk_hz", 0.0, 0.0, 1000.0)?,
            uav_second_vehicle: node::param_bool("~uav_second_vehicle", false)?,
            uav_refuse_offboard: node::param_bool("~uav_refuse_offboard", false)?,
            uav_radio_latency_s: node::param_f64("~uav_radio_latency", 0.0, 0.0, 2.0)?,
        })
    }

    fn vehicle(
        &self,
        datum: hal::GeodeticPosition,
        cfg: &config::Config,
    ) -> Result<VehicleConfig, NodeError> {
        let url = self
            .uav_link
            .parse()
            .map_err(|e: config::BadLinkUrl| bad("~uav_link", e.to_string()))?;
        let mut v = VehicleConfig::new(url, datum);
        if v.bind.is_some() {
            v.bind = Some(self.uav_bind.clone());
        }
        if !self.uav_key.is_empty() {
            let k = drivers::mavlink::load_key(std::path::Path::new(&self.uav_key))
                .map_err(|e| bad("~uav_key", e.to_string()))?;
            v.signing_key = Some(k);
        }
        v.geoid_height_m = cfg.uav.autopilot.geoid_height_m;
        v.junk_hz = self.uav_junk_hz;
        v.second_vehicle = self.uav_second_vehicle;
        v.refuse_offboard = self.uav_refuse_offboard;
        v.radio_latency_s = self.uav_radio_latency_s;
        Ok(v)
    }
}

fn mission() -> Result<Mission, NodeError> {
    let p = node::param_string("~mission", "")?;
    if p.is_empty() {
        return Ok(Mission::paper_circle());
    }
    Ok(Mission::load(std::path::Path::new(&p))?)
}

fn run() -> Result<(), NodeError> {
    let p = Params::load()?;
    let watch = MasterWatch::start();
    let (cfg, reference, sim) = runner::build_sim(
        &p.cfg,
        &p.mission,
        p.mode,
        p.seed,
        false,
        &runner::WorldKind::Nominal,
    )
    .map_err(|e| NodeError::Other(e.to_string()))?;
    let datum = LocalDatum::from_config(&cfg.sensors.gnss.datum);
    let origin = datum.origin;
    // Everyone else agrees on the simulated world's datum.
    node::publish_shared_datum(&datum.origin);
    let px4 = match p.mode {
        Mode::Team => Some(
            SimPx4::start(p.vehicle(origin, &cfg)?, &sim.world())
                .map_err(|e| bad("~uav_link", format!("{}: {e}", p.uav_link)))?,
        ),
        Mode::UsvOnly => None,
    };
    let io = SimIo::connect()?;
    let mut node = SimNode {
        injector: FaultInjector::new(&p.mission.faults, false),
        gnss: sim.gnss(),
        imu: sim.imu(),
        tracker: sim.tracker(),
        sim,
        datum,
        px4,
        io,
        reference,
        mission_start: None,
        truth: Vec::new(),
        events: Vec::new(),
        t0_ros: WallClock.now(),
        p,
    };
    let result = node.run(&watch);
    node.write_truth();
    result
}

/// The sim's ROS side: thrust commands and the commander's reference in,
/// sensors and truth out.
struct SimIo {
    commands: Arc<Mutex<(Option<f64>, Option<f64>)>>,
    references: Arc<Mutex<Vec<(Timestamp, EnuPoint)>>>,
    rejects: Arc<Rejects>,
    gps: rosrust::Publisher<sensor_msgs::NavSatFix>,
    imu: rosrust::Publisher<sensor_msgs::Imu>,
    object: rosrust::Publisher<geometry_msgs::PointStamped>,
    object_fix: rosrust::Publisher<sensor_msgs::NavSatFix>,
    object_velocity: rosrust::Publisher<geometry_msgs::TwistStamped>,
    truth_object: rosrust::Publisher<geometry_msgs::PointStamped>,
    truth_usv: rosrust::Publisher<nav_msgs::Odometry>,
    truth_uav: rosrust::Publisher<geometry_msgs::PointStamped>,
    _subscribers: Vec<rosrust::Subscriber>,
}

impl SimIo {
    fn connect() -> Result<SimIo, NodeError> {
        let commands: Arc<Mutex<(Option<f64>, Option<f64>)>> = Arc::default();
        let references: Arc<Mutex<Vec<(Timestamp, EnuPoint)>>> = Arc::default();
        let rejects = Arc::new(Rejects::default());
        let (c, r) = (commands.clone(), rejects.clone());
        let left = topics::LEFT_THRUST.subscribe(10, move |m: std_msgs::Float32| {
            match convert::thrust_value(&m) {
                Ok(v) => node::lock(&c).0 = Some(v),
                Err(e) => r.note(topics::LEFT_THRUST.name, &e),
            }
        })?;
        let (c, r) = (commands.clone(), rejects.clone());
        let right = topics::RIGHT_THRUST.subscribe(10, move |m: std_msgs::Float32| {
            match convert::thrust_value(&m) {
                Ok(v) => node::lock(&c).1 = Some(v),
                Err(e) => r.note(topics::RIGHT_THRUST.name, &e),
            }
        })?;
        let (refs, r) = (references.clone(), rejects.clone());
        let reference =
            topics::OBJECT_REFERENCE.subscribe(10, move |m| match convert::pose(&m) {
                Ok((t, p)) => node::lock(&refs).push((t, p)),
                Err(e) => r.note(topics::OBJECT_REFERENCE.name, &e),
            })?;
        Ok(SimIo {
            commands,
            references,
            rejects,
            gps: topics::GPS.publish(10)?,
            imu: topics::IMU.publish(10)?,
            object: topics::OBJECT_POSITION.publish(10)?,
            object_fix: topics::OBJECT_FIX.publish(10)?,
            object_velocity: topics::OBJECT_VELOCITY.publish(10)?,
            truth_object: topics::TRUTH_OBJECT.publish(10)?,
            truth_usv: topics::TRUTH_USV.publish(10)?,
            truth_uav: topics::TRUTH_UAV.publish(10)?,
            _subscribers: vec![left, right, reference],
        })
    }
}

struct SimNode {
    p: Params,
    sim: Sim,
    gnss: SimGnss,
    imu: SimImu,
    tracker: SimTracker,
    datum: LocalDatum,
    px4: Option<SimPx4>,
    injector: FaultInjector,
    io: SimIo,
    reference: Reference,
    /// World time at the commander's first reference, s.
    mission_start: Option<f64>,
    truth: Vec<Sample>,
    events: Vec<(f64, String)>,
    t0_ros: Timestamp,
}

/// The physics and the endpoint are served every 5 ms.
const STEP: Duration = Duration::from_millis(5);

impl SimNode {
    fn run(&mut self, watch: &MasterWatch) -> Result<(), NodeError> {
        tracing::info!(mission = %self.p.mission.name, mode = self.p.mode.name(), seed = self.p.seed, "sim_node running in real time");
        let t0 = Instant::now();
        let mut next = t0 + STEP;
        let mut last_truth = Timestamp::ZERO;
        while node::running() {
            if let Some(why) = watch.restarted() {
                return Err(NodeError::MasterRestarted(why));
            }
            self.apply_commands();
            let elapsed = Instant::now().saturating_duration_since(t0);
            let now = Timestamp::from_nanos(u64::try_from(elapsed.as_nanos()).unwrap_or(u64::MAX));
            self.sim.world().advance_to(now);
            self.mission_clock();
            if let Some(px4) = self.px4.as_mut() {
                px4.service(&mut self.sim.world());
            }
            self.publish_sensors();
            if now.saturating_since(last_truth) >= Duration::from_millis(50) {
                last_truth = now;
                self.publish_truth();
            }
            let now_i = Instant::now();
            if next > now_i {
                std::thread::sleep(next - now_i);
                next += STEP;
            } else {
                next = now_i + STEP;
            }
        }
        tracing::info!(refused = self.io.rejects.count(), "sim_node shutting down");
        Ok(())
    }

    fn apply_commands(&mut self) {
        let (l, r) = std::mem::take(&mut *node::lock(&self.io.commands));
        if l.is_some() || r.is_some() {
            let mut w = self.sim.world();
            let (pl, pr) = w.thruster_commands();
            w.set_thruster_commands(l.unwrap_or(pl), r.unwrap_or(pr));
        }
    }

    /// The mission's clock starts with the commander's first reference:
    /// its disturbances and faults then run on it, and each reference is
    /// measured against the truth.
    fn mission_clock(&mut self) {
        let refs = std::mem::take(&mut *node::lock(&self.io.references));
        if refs.is_empty() && self.mission_start.is_none() {
            return;
        }
        let t_world = self.sim.world().time().as_secs_f64();
        let start = *self.mission_start.get_or_insert_with(|| {
            tracing::info!(t_world, "the commander's mission started");
            runner::schedule_disturbances(
                &mut self.sim.world(),
                &self.p.mission,
                &self.reference,
                t_world,
            );
            t_world
        });
        let t = t_world - start;
        for c in self.injector.apply(t, &mut self.sim.world(), None) {
            let verb = if c.started { "started" } else { "ended" };
            tracing::warn!(fault = c.name, t, "fault {verb}");
            self.events.push((
                t,
                format!(
                    "Fault{}({})",
                    if c.started { "Started" } else { "Ended" },
                    c.name
                ),
            ));
        }
        let w = self.sim.world();
        for (_, r) in refs {
            self.truth.push(runner::truth_sample(&w, t, r));
        }
    }

    fn at(&self, t: Timestamp) -> Timestamp {
        self.t0_ros
            .saturating_add(Duration::from_nanos(t.as_nanos()))
    }

    fn publish_sensors(&mut self) {
        let wf = &self.p.world_frame;
        while let Ok(Some(mut f)) = self.gnss.poll_fix() {
            f.stamp = self.at(f.stamp);
            let _ = self
                .io
                .gps
                .send(convert::navsatfix(&f, "wamv/gps_wamv_link"));
        }
        while let Ok(Some(mut s)) = self.imu.poll_sample() {
            s.stamp = self.at(s.stamp);
            let _ = self.io.imu.send(convert::imu_msg(&s, "wamv/imu_wamv_link"));
        }
        while let Ok(Some(f)) = self.tracker.poll_fix() {
            let stamp = self.at(f.stamp);
            // The velocity first: the commander pairs it with the next fix.
            if let Some(v) = f.velocity {
                let _ = self
                    .io
                    .object_velocity
                    .send(convert::twist_stamped(stamp, v, wf));
            }
            let _ = self
                .io
                .object
                .send(convert::point_stamped(stamp, f.position, wf));
            let g = hal::GnssFix {
                stamp,
                position: self.datum.to_geodetic(f.position),
                covariance_enu_m2: f.covariance_m2,
                status: hal::GnssStatus::Fix,
            };
            let _ = self
                .io
                .object_fix
                .send(convert::navsatfix(&g, "object_gps_link"));
        }
    }

    fn publish_truth(&self) {
        let w = self.sim.world();
        let stamp = self.at(w.time());
        let wf = &self.p.world_frame;
        let _ = self
            .io
            .truth_object
            .send(convert::point_stamped(stamp, w.object_position(), wf));
        let o = Odom {
            stamp,
            usv: runner::team_state(&w).usv,
            position_variance_m2: 0.0,
        };
        let _ = self
            .io
            .truth_usv
            .send(convert::odometry_msg(&o, wf, "wamv/base_link"));
        if w.presence().uav {
            let _ = self
                .io
                .truth_uav
                .send(convert::point_stamped(stamp, w.uav_position(), wf));
        }
    }

    /// `truth.json` in `~out`: the run on the world's truth, and the vehicle.
    fn write_truth(&self) {
        let Some(dir) = &self.p.out else {
            return;
        };
        // One borrow of the world at a time.
        let failure = self.sim.world().crash();
        let wall_s = self.sim.world().time().as_secs_f64();
        let info = SummaryInfo {
            mission: self.p.mission.name.clone(),
            mode: self.p.mode.name().into(),
            seed: self.p.seed,
            state: "truth".into(),
            world: "nominal".into(),
            faults_injected: self
                .events
                .iter()
                .filter(|(_, e)| e.starts_with("FaultStarted"))
                .count() as u64,
            wall_s,
            failure: failure.map(|(c, t)| runner::failure_of(c, t.as_secs_f64())),
            ..SummaryInfo::default()
        };
        let summary = Summary::from_samples(&self.truth, info);
        let vehicle: Option<VehicleReport> = self.px4.as_ref().map(SimPx4::report);
        let n = self.truth.len().max(1) as f64;
        let mean = |f: fn(&Sample) -> f64| self.truth.iter().map(f).sum::<f64>() / n;
        let taut =
            |f: fn(&Sample) -> f64| self.truth.iter().filter(|s| f(s) > 0.0).count() as f64 / n;
        let doc = serde_json::json!({
            "summary": summary,
            "tethers": {
                "usv_mean_n": mean(|s| s.usv_tension_n),
                "uav_mean_n": mean(|s| s.uav_tension_n),
                "usv_taut_fraction": taut(|s| s.usv_tension_n),
                "uav_taut_fraction": taut(|s| s.uav_tension_n),
            },
            "vehicle": vehicle,
            "events": self.events,
        });
        let path = dir.join("truth.json");
        let written = std::fs::create_dir_all(dir).and_then(|()| {
            std::fs::write(
                &path,
                serde_json::to_string_pretty(&doc).unwrap_or_default(),
            )
        });
        match written {
            Ok(()) => {
                tracing::info!(file = %path.display(), mean_distance_m = summary.mean_distance_m, "truth written")
            }
            Err(e) => tracing::error!(file = %path.display(), error = %e, "truth not written"),
        }
    }
}
